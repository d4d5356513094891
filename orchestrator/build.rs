// Binaries and tests linking libtorch find it through an rpath to the project's venv; the
// libtorch version goes into run manifests.
fn main() {
    println!("cargo:rerun-if-env-changed=LIBTORCH");
    let mut version = "unknown".to_string();
    if let Ok(lt) = std::env::var("LIBTORCH") {
        println!("cargo:rustc-link-arg=-Wl,-rpath,{lt}/lib");
        // The PyPI layout has version.py; a libtorch archive has build-version.
        let root = std::path::Path::new(&lt);
        if let Ok(text) = std::fs::read_to_string(root.join("version.py")) {
            if let Some(v) = text
                .lines()
                .find(|l| l.starts_with("__version__"))
                .and_then(|l| l.split(['\'', '"']).nth(1))
            {
                version = v.to_string();
            }
        } else if let Ok(text) = std::fs::read_to_string(root.join("build-version")) {
            version = text.trim().to_string();
        }
    }
    println!("cargo:rustc-env=UAV_TORCH_VERSION={version}");
}
