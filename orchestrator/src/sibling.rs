//! The workspace's other programs, found next to this one: the fleet's `learner` and
//! `worker`, and `uav-solve-alone` for the solves that run in a process of their own.

use std::path::PathBuf;

use anyhow::{Context, bail};

/// The program `name` of package `package`, built into the same folder as this one.
pub fn binary(name: &str, package: &str) -> anyhow::Result<PathBuf> {
    let exe = std::env::current_exe().context("locating the orchestrator binary")?;
    let path = exe.with_file_name(name);
    if !path.exists() {
        bail!(
            "the `{name}` binary is not next to the orchestrator ({}): build it with `cargo build -p {package}` (same profile)",
            path.display()
        );
    }
    Ok(path)
}
