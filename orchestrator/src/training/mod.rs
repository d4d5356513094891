//! Training files and one training run (on the fleet or in this process): what
//! `orchestrator train` and the training stages of `orchestrator run` share.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, bail};
use uav_plan::{
    FleetPlan, NetworkConfig, RunFolder, TrainConfig, TrainPrecision, episodes_per_update,
    open_curve,
};
use uav_policy::TrainState;
use uav_policy::state::episodes_done;
use uav_policy::train::{PlayHere, train_checkpointed};

use crate::device::Choice;
use crate::fleet::run_fleet;
use crate::progress::Progress;
pub use crate::remote_workers::RemoteWorkers;
use crate::remote_workers::remote_plan;

mod file;
pub use file::{OWN_KEYS, TrainFile, over_base, read_table};

/// How a training run is carried out.
#[derive(Debug, Clone)]
pub struct Runner {
    /// Rollout worker processes; 0 trains in this process.
    pub workers: usize,
    pub max_policy_lag: usize,
    /// libtorch threads of the trainer or the learner.
    pub threads: usize,
    pub hang_timeout: Duration,
    pub device: Choice,
    /// Slots for workers on other hosts, over Zenoh (`--listen`).
    pub remote: Option<RemoteWorkers>,
}

impl Runner {
    /// The default: the file's `[fleet]` section, else, lag 0, the cores minus one
    /// workers, or training in this process on fewer than 4 cores: there the fleet's one
    /// worker and its learner share two cores and take turns (lag 0), and one process with
    /// both cores trains about twice as fast (about 25 against 13 episodes/s at 10x3 here).
    /// On one core (a Slurm task of one CPU) it trains in this process whatever the file
    /// says ([`workers_for`]).
    pub fn for_file(file: &TrainFile) -> Runner {
        let cores = cores();
        let workers = workers_for(file.fleet.workers, cores);
        Runner {
            workers,
            max_policy_lag: file.fleet.max_policy_lag.unwrap_or(0),
            threads: if workers == 0 {
                cores
            } else {
                cores.saturating_sub(workers).max(1)
            },
            hang_timeout: Duration::from_secs(30),
            device: Choice::Auto,
            remote: None,
        }
    }
}

/// The rollout workers of a run with `cores` cores and the training file's `fleet.workers`:
/// the file's count, else the cores minus one on 4 cores or more, else none (training in
/// this process). On one core, none whatever the file says: a worker would have no core
/// beside the learner's, and would only add its process start and the transport to the
/// same work; the curve is the one the fleet gives at lag 0.
fn workers_for(file: Option<usize>, cores: usize) -> usize {
    match file {
        Some(_) if cores < 2 => 0,
        Some(n) => n,
        None if cores >= 4 => cores - 1,
        None => 0,
    }
}

/// The cores this process may use: a Slurm task's `SLURM_CPUS_PER_TASK`, else the machine's.
pub fn cores() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .and_then(|n| n.parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
}

/// How a training run ended, with the run's episodes in all (a resumed run's included).
#[derive(Debug, Clone, PartialEq)]
pub enum Ended {
    Finished {
        episodes: usize,
    },
    /// Ctrl-C: the checkpoint and the curve so far are in the output folder.
    Stopped {
        episodes: usize,
    },
}

/// Trains `config.episodes` more into `out` (`curve.csv`, `policy.safetensors` with the
/// training state), continuing from `resume_from` (holding `done` episodes) when given.
fn train(
    config: &TrainConfig,
    network: NetworkConfig,
    runner: &Runner,
    out: &Path,
    (resume_from, done): (Option<&Path>, usize),
    stop: &AtomicBool,
) -> anyhow::Result<Ended> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let folder = RunFolder::new(out);
    let checkpoint = folder.checkpoint();
    if config.precision == TrainPrecision::Bf16 {
        crate::device::warn_if_bf16_is_emulated(runner.device.resolve()?, "training");
    }
    if runner.workers == 0 && runner.remote.is_none() {
        tch::set_num_threads(runner.threads.max(1) as i32);
        let device = runner.device.resolve()?;
        let (mut policy, mut state) = TrainState::start(config, network, device, resume_from)?;
        let mut curve = open_curve(&folder.curve(), state.episode)?;
        let progress = Progress::new("train", "episodes", config.episodes as u64);
        let per_update = episodes_per_update(config) as u64;
        // The update the run starts at (after a resume, not 0).
        let first = state.episode as u64 / per_update;
        let mut play = PlayHere::new(config)
            .each_update(|updates| progress.set((updates - first.min(updates)) * per_update));
        train_checkpointed(
            &mut policy,
            config,
            &mut state,
            &mut curve,
            stop,
            &mut play,
            &checkpoint,
        )?;
        drop(play);
        progress.finish();
        curve.flush()?;
        let episodes = state.episode;
        return Ok(if stop.load(Ordering::Relaxed) {
            Ended::Stopped { episodes }
        } else {
            Ended::Finished { episodes }
        });
    }
    let remote = runner
        .remote
        .as_ref()
        .map(|r| remote_plan(r, &folder))
        .transpose()?;
    let plan = FleetPlan {
        remote,
        run_id: format!(
            "{}-{}",
            std::process::id(),
            chrono::Utc::now().timestamp_millis()
        ),
        train: config.clone(),
        network,
        workers: runner.workers + runner.remote.as_ref().map_or(0, |r| r.slots),
        max_policy_lag: runner.max_policy_lag,
        out: out.to_path_buf(),
        resume_from: resume_from.map(Path::to_path_buf),
        learner_threads: runner.threads,
    };
    let outcome = run_fleet(&plan, runner.hang_timeout, stop, config.episodes as u64)?;
    // The learner counts this run's episodes; `Ended` counts the run's total.
    let episodes = done + outcome.last.episodes as usize;
    if outcome.stopped {
        return Ok(Ended::Stopped { episodes });
    }
    if !outcome.learner.success() {
        bail!(
            "the learner failed ({}); see {}",
            outcome.learner,
            folder.fleet_log().display()
        );
    }
    println!(
        "fleet: {} workers{}, {} restarts, {} episodes dropped as stale, {} as repeats",
        runner.workers,
        runner
            .remote
            .as_ref()
            .map_or(String::new(), |r| format!(" and {} remote slots", r.slots)),
        outcome.restarts,
        outcome.last.dropped_stale,
        outcome.last.dropped_repeat
    );
    Ok(Ended::Finished { episodes })
}

/// Trains up to `config.episodes` in all into `out`, from scratch or from `resume_from` (a
/// checkpoint with its state); also returns how many episodes that checkpoint held.
pub fn train_up_to(
    config: &TrainConfig,
    network: NetworkConfig,
    runner: &Runner,
    out: &Path,
    resume_from: Option<&Path>,
    stop: &AtomicBool,
) -> anyhow::Result<(Ended, usize)> {
    let done = match resume_from {
        Some(path) => episodes_done(path)
            .with_context(|| format!("reading the episode count of {}", path.display()))?,
        None => 0,
    };
    if done >= config.episodes {
        return Ok((Ended::Finished { episodes: done }, done));
    }
    let rest = TrainConfig {
        episodes: config.episodes - done,
        ..config.clone()
    };
    let ended = train(&rest, network, runner, out, (resume_from, done), stop)?;
    Ok((ended, done))
}

/// [`train_up_to`] into `out`, continuing the run there when `out` holds its checkpoint.
pub fn train_to_total(
    config: &TrainConfig,
    network: NetworkConfig,
    runner: &Runner,
    out: &Path,
    stop: &AtomicBool,
) -> anyhow::Result<Ended> {
    let checkpoint = RunFolder::new(out).checkpoint();
    let resume_from = checkpoint.exists().then_some(checkpoint.as_path());
    Ok(train_up_to(config, network, runner, out, resume_from, stop)?.0)
}

#[cfg(test)]
mod tests {
    use super::workers_for;

    #[test]
    fn the_worker_count_follows_the_file_and_the_cores() {
        // The file's count where a worker has a core beside the learner's.
        assert_eq!(workers_for(Some(1), 2), 1);
        assert_eq!(workers_for(Some(3), 16), 3);
        assert_eq!(workers_for(Some(0), 16), 0);
        // On one core, in this process whatever the file says.
        assert_eq!(workers_for(Some(1), 1), 0);
        assert_eq!(workers_for(Some(4), 1), 0);
        // Without a count: the cores minus one on 4 or more, else in this process.
        assert_eq!(workers_for(None, 16), 15);
        assert_eq!(workers_for(None, 4), 3);
        assert_eq!(workers_for(None, 3), 0);
        assert_eq!(workers_for(None, 1), 0);
    }
}
