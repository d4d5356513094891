//! The fleet's binaries and a tiny training file, for the tests that train.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::Once;
use std::time::{Duration, Instant};

use super::p;

pub fn bin_dir() -> PathBuf {
    Path::new(env!("CARGO_BIN_EXE_orchestrator"))
        .parent()
        .unwrap()
        .to_path_buf()
}

/// The worker and learner binaries sit next to the orchestrator's; `cargo test -p
/// orchestrator` alone does not build them, so build them once if they are missing.
pub fn fleet_binaries() {
    static BUILD: Once = Once::new();
    BUILD.call_once(|| {
        let dir = bin_dir();
        if dir.join("worker").exists() && dir.join("learner").exists() {
            return;
        }
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.args(["build", "-p", "worker", "-p", "learner"]);
        if dir.ends_with("release") {
            cmd.arg("--release");
        }
        assert!(
            cmd.status().unwrap().success(),
            "building worker and learner"
        );
    });
}

pub fn orchestrator() -> Command {
    fleet_binaries();
    Command::new(env!("CARGO_BIN_EXE_orchestrator"))
}

/// A tiny network on two scales, so runs take a second or two; each update's 8 tasks are
/// played in chunks of 3, 3 and 2 (split between workers).
pub fn config(dir: &Path, episodes: usize) -> PathBuf {
    let path = dir.join("tiny.toml");
    std::fs::write(
        &path,
        format!(
            "episodes = {episodes}\nepisodes_per_update = 8\nplay_chunk = 3\nseed = 3\ngamma = 0.98\nlr_policy = 1e-3\n\
             lr_critic = 1e-3\nbaseline = \"critic\"\nscales = [\"10x3\", \"5x6\"]\n\
             validation_instances = 2\nvalidate_every = 16\nout = \"unused\"\n\
             [network]\nhidden = 16\nstacks = 1\nheads = 2\nff = 32\n"
        ),
    )
    .unwrap();
    path
}

pub fn train(config: &Path, out: &Path, extra: &[&str]) -> Output {
    orchestrator()
        .args(["train", p(config), "--out", p(out), "--device", "cpu"])
        .args(extra)
        .output()
        .unwrap()
}

pub fn json(path: &Path) -> serde_json::Value {
    serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
}

pub fn curve_rows(out: &Path) -> usize {
    std::fs::read_to_string(out.join("curve.csv"))
        .map(|t| t.lines().count().saturating_sub(1))
        .unwrap_or(0)
}

pub fn wait_until(what: &str, limit: Duration, mut ready: impl FnMut() -> bool) {
    let start = Instant::now();
    while !ready() {
        assert!(start.elapsed() < limit, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(20));
    }
}
