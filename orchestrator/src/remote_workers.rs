//! `orchestrator train --listen`: slots for rollout workers on other hosts, over Zenoh,
//! and the run's secret they must hold.

use std::path::PathBuf;

use uav_plan::{RemotePlan, RunFolder};
use uav_remote::Secret;

/// `orchestrator train --listen`: where the learner listens, for how many remote workers,
/// with which secret (None: one generated into the run folder).
#[derive(Debug, Clone)]
pub struct RemoteWorkers {
    pub listen: String,
    pub slots: usize,
    pub secret_file: Option<PathBuf>,
    /// Command prefixes that start a remote worker each (`--remote-launch`).
    pub launch: Vec<String>,
}

/// The remote slots' plan: the secret given, or a fresh one in the run folder (mode 600).
pub fn remote_plan(r: &RemoteWorkers, folder: &RunFolder) -> anyhow::Result<RemotePlan> {
    let secret_file = match &r.secret_file {
        Some(path) => {
            Secret::read(path)?;
            path.clone()
        }
        None => {
            let path = folder.remote_secret();
            Secret::generate()?.write(&path)?;
            path
        }
    };
    eprintln!(
        "listening on {} for {} remote worker(s): on each host, `worker --connect {} \
         --secret-file FILE` with a copy of {}",
        r.listen,
        r.slots,
        r.listen,
        secret_file.display()
    );
    Ok(RemotePlan {
        listen: r.listen.clone(),
        secret_file: std::path::absolute(secret_file)?,
        slots: r.slots,
        launch: r.launch.clone(),
    })
}
