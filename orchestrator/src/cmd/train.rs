//! `orchestrator train`: Algorithm 1 from a TOML file, on a fleet of worker processes and a
//! learner (`--workers N`; by default the cores minus one on 4 cores or more) or in this
//! one process (`--workers 0`, the default on fewer cores).

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

use crate::device::Choice;
use crate::training::{Ended, Runner, TrainFile, cores, export_to, train};

#[derive(clap::Args)]
pub struct Args {
    /// The training file, e.g. experiments/train-10x3.toml.
    config: PathBuf,
    /// Override the number of training episodes.
    #[arg(long)]
    episodes: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the output folder (curve.csv and policy.safetensors go there).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Resume the run in OUT from its checkpoint `OUT/policy.safetensors`: the episode
    /// count, the optimizers' moments and the curve continue from it.
    #[arg(long)]
    resume: bool,
    /// Resume from this checkpoint instead (one saved by `train`, with its state).
    #[arg(long, value_name = "CHECKPOINT")]
    resume_from: Option<PathBuf>,
    /// cpu or cuda (default: cuda when available). The fleet trains on CPU.
    #[arg(long, default_value = "auto")]
    device: Choice,
    /// Rollout worker processes; 0 trains in this process (default: the file's
    /// `fleet.workers`, else the available cores minus one for the learner on 4 cores or
    /// more, else 0: on 2 cores one process trains about twice as fast as the fleet).
    #[arg(long)]
    workers: Option<usize>,
    /// Updates an episode's weights may lag the learner's (default: the file's
    /// `fleet.max_policy_lag`, else 0). 0 is synchronous: every update learns from episodes
    /// of its own weights, and the curve is the single-process one whatever the number of
    /// workers. 1 or more lets workers play ahead while the learner updates (faster, but the
    /// curve then depends on timing).
    #[arg(long)]
    max_policy_lag: Option<usize>,
    /// libtorch threads of the trainer (with --workers 0) or of the learner (default: the
    /// available cores, minus the workers').
    #[arg(long)]
    threads: Option<usize>,
    /// A worker silent for this long, s, is killed and restarted.
    #[arg(long, default_value_t = 30.0)]
    hang_timeout: f64,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let file = TrainFile::read(&args.config)?;
    let (mut config, network) = file.config().expect("checked by read");
    if let Some(episodes) = args.episodes {
        config.episodes = episodes;
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    let mut runner = Runner::for_file(&file);
    if let Some(workers) = args.workers {
        runner.workers = workers;
        runner.threads = cores().saturating_sub(workers).max(1);
    }
    if let Some(lag) = args.max_policy_lag {
        runner.max_policy_lag = lag;
    }
    if runner.workers == 0 {
        runner.threads = cores();
    }
    if let Some(threads) = args.threads {
        runner.threads = threads;
    }
    runner.hang_timeout = std::time::Duration::from_secs_f64(args.hang_timeout);
    runner.device = args.device;
    let out = args.out.clone().or(file.out.clone()).with_context(|| {
        format!(
            "{}: no `out` folder: set it in the file or pass --out",
            args.config.display()
        )
    })?;
    let checkpoint = out.join("policy.safetensors");
    let resume_from = args
        .resume_from
        .clone()
        .or(args.resume.then(|| checkpoint.clone()));
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let started = std::time::Instant::now();
    let episodes = match train(
        &config,
        network,
        &runner,
        &out,
        resume_from.as_deref(),
        &stop,
    )? {
        Ended::Stopped { episodes } => {
            println!(
                "stopped after {episodes} episodes; the checkpoint and curve so far are in {} (continue with --resume)",
                out.display()
            );
            return Ok(ExitCode::from(130));
        }
        Ended::Finished { episodes } => episodes,
    };
    let secs = started.elapsed().as_secs_f64();
    if let Some(path) = &file.checkpoint {
        export_to(&checkpoint, path)?;
    }
    let last = last_validation(&out.join("curve.csv"));
    println!(
        "{} episodes in {:.1} s ({:.1} episodes/s); last validation greedy E {}; wrote {} and {}",
        episodes,
        secs,
        episodes as f64 / secs,
        last.map_or("-".into(), |v| format!("{v:.3}")),
        out.join("curve.csv").display(),
        checkpoint.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The last validation value in a curve file.
fn last_validation(curve: &Path) -> Option<f64> {
    let text = std::fs::read_to_string(curve).ok()?;
    text.lines()
        .rev()
        .filter_map(|l| l.rsplit(',').next())
        .find_map(|v| v.parse().ok())
}
