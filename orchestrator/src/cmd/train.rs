//! `orchestrator train`: Algorithm 1 from a TOML file, on a fleet of worker processes and a
//! learner (`--workers N`, default: the cores minus one) or in this one process
//! (`--workers 0`).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use serde::Deserialize;
use uav_policy::plan::FleetPlan;
use uav_policy::train::{PlayHere, open_curve, train_checkpointed};
use uav_policy::{NetworkConfig, Policy, TrainConfig, TrainState};

use crate::fleet::run_fleet;

use crate::device::Choice;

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
    /// `fleet.workers`, else the available cores minus one for the learner).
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

/// The `[fleet]` section of a training file.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct FleetSection {
    workers: Option<usize>,
    max_policy_lag: Option<usize>,
}

/// The training file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrainFile {
    episodes: usize,
    episodes_per_update: usize,
    seed: u64,
    gamma: f64,
    lr_policy: f64,
    lr_critic: f64,
    /// none, critic or shared.
    baseline: String,
    #[serde(default = "one")]
    samples_per_instance: usize,
    #[serde(default)]
    entropy: f64,
    scales: Vec<String>,
    validation_instances: usize,
    validate_every: usize,
    /// Output folder for the curve and the checkpoint.
    out: PathBuf,
    /// Where the final checkpoint is also written (where `solve` looks by default).
    checkpoint: Option<PathBuf>,
    #[serde(default)]
    network: NetworkSection,
    #[serde(default)]
    fleet: FleetSection,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct NetworkSection {
    hidden: i64,
    stacks: i64,
    heads: i64,
    ff: i64,
}

impl Default for NetworkSection {
    fn default() -> Self {
        let c = NetworkConfig::default();
        NetworkSection {
            hidden: c.hidden,
            stacks: c.stacks,
            heads: c.heads,
            ff: c.ff,
        }
    }
}

fn one() -> usize {
    1
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let text = std::fs::read_to_string(&args.config)
        .with_context(|| format!("reading {}", args.config.display()))?;
    let file: TrainFile =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let scales = file
        .scales
        .iter()
        .map(|s| {
            uav_model::generator::parse_scale(s).with_context(|| {
                format!(
                    "{}: key `scales`: `{s}` is not a scale like \"10x3\" (targets 3, 6 or 10)",
                    args.config.display()
                )
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let n = &file.network;
    if scales.is_empty() || file.episodes_per_update == 0 || n.heads <= 0 || n.hidden % n.heads != 0
    {
        bail!(
            "{}: needs at least one scale, episodes_per_update >= 1 and network.hidden a multiple of network.heads",
            args.config.display()
        );
    }
    let config = TrainConfig {
        episodes: args.episodes.unwrap_or(file.episodes),
        episodes_per_update: file.episodes_per_update,
        lr_policy: file.lr_policy,
        lr_critic: file.lr_critic,
        gamma: file.gamma,
        baseline: file
            .baseline
            .parse()
            .map_err(|e| anyhow::anyhow!("{}: key `baseline`: {e}", args.config.display()))?,
        samples_per_instance: file.samples_per_instance,
        entropy: file.entropy,
        seed: args.seed.unwrap_or(file.seed),
        scales,
        validation_instances: file.validation_instances,
        validate_every: file.validate_every,
    };
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    let workers = args
        .workers
        .or(file.fleet.workers)
        .unwrap_or(cores.saturating_sub(1).max(1));
    let network = NetworkConfig {
        hidden: n.hidden,
        stacks: n.stacks,
        heads: n.heads,
        ff: n.ff,
    };
    let out = args.out.clone().unwrap_or(file.out.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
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
    let (episodes, last) = if workers == 0 {
        tch::set_num_threads(args.threads.unwrap_or(cores).max(1) as i32);
        let device = args.device.resolve()?;
        let (mut policy, mut state) =
            TrainState::start(&config, network, device, resume_from.as_deref())?;
        let mut curve = open_curve(&out.join("curve.csv"), state.episode)?;
        let rows = train_checkpointed(
            &mut policy,
            &config,
            &mut state,
            &mut curve,
            &stop,
            &mut PlayHere(&config),
            &checkpoint,
        )?;
        curve.flush()?;
        if stop.load(Ordering::Relaxed) {
            println!(
                "stopped at episode {}; the checkpoint and curve so far are in {} (continue with --resume)",
                state.episode,
                out.display()
            );
            return Ok(ExitCode::from(130));
        }
        (
            rows.len(),
            rows.iter().rev().find_map(|r| r.validation_greedy),
        )
    } else {
        let plan = FleetPlan {
            run_id: format!(
                "{}-{}",
                std::process::id(),
                chrono::Utc::now().timestamp_millis()
            ),
            train: config.clone(),
            network,
            workers,
            max_policy_lag: args
                .max_policy_lag
                .or(file.fleet.max_policy_lag)
                .unwrap_or(0),
            out: out.clone(),
            resume_from: resume_from.clone(),
            learner_threads: args.threads.unwrap_or(cores.saturating_sub(workers).max(1)),
        };
        let outcome = run_fleet(
            &plan,
            std::time::Duration::from_secs_f64(args.hang_timeout),
            &stop,
            config.episodes as u64,
        )?;
        if outcome.stopped {
            println!(
                "stopped after {} episodes; the checkpoint and curve so far are in {} (continue with --resume)",
                outcome.last.episodes,
                out.display()
            );
            return Ok(ExitCode::from(130));
        }
        if !outcome.learner.success() {
            bail!(
                "the learner failed ({}); see {}",
                outcome.learner,
                out.join("fleet.log").display()
            );
        }
        println!(
            "fleet: {} workers, {} restarts, {} episodes dropped as stale, {} as repeats",
            workers, outcome.restarts, outcome.last.dropped_stale, outcome.last.dropped_repeat
        );
        (
            outcome.last.episodes as usize,
            last_validation(&out.join("curve.csv")),
        )
    };
    let secs = started.elapsed().as_secs_f64();
    if let Some(path) = &file.checkpoint {
        export_to(&checkpoint, path)?;
    }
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

/// Writes the policy and critic of the run's checkpoint to `to`, without the training
/// state (a third of the size): the file `solve` loads.
fn export_to(from: &Path, to: &Path) -> anyhow::Result<()> {
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    Policy::load(from, tch::Device::Cpu)?
        .save(to)
        .with_context(|| format!("writing {}", to.display()))
}
