//! `orchestrator train`: Algorithm 1 in one process, from a TOML file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use serde::Deserialize;
use uav_policy::{NetworkConfig, Policy, TrainConfig, TrainState, train};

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
    /// cpu or cuda (default: cuda when available).
    #[arg(long, default_value = "auto")]
    device: Choice,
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
    let device = args.device.resolve()?;
    let out = args.out.unwrap_or(file.out);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let checkpoint = out.join("policy.safetensors");
    let curve_path = out.join("curve.csv");
    let resume_from = args
        .resume_from
        .clone()
        .or(args.resume.then(|| checkpoint.clone()));
    let (mut policy, mut state) = match &resume_from {
        Some(path) => {
            let policy = Policy::load(path, device)?;
            let state = TrainState::resume(&policy, &config, path)?;
            (policy, state)
        }
        None => {
            let policy = Policy::seeded(
                NetworkConfig {
                    hidden: n.hidden,
                    stacks: n.stacks,
                    heads: n.heads,
                    ff: n.ff,
                },
                device,
                config.seed,
            );
            let state = TrainState::new(&policy, &config);
            (policy, state)
        }
    };
    let mut curve = open_curve(&curve_path, state.episode)?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    // Trains in chunks and saves the checkpoint with its state after each, so a crash
    // loses at most one chunk and Ctrl-C none.
    let per_update = config.episodes_per_update;
    let chunk = config.validate_every.max(per_update).div_ceil(per_update) * per_update;
    let target = state.episode + config.episodes;
    let started = std::time::Instant::now();
    let mut done = 0;
    let mut last = None;
    while state.episode < target && !stop.load(Ordering::Relaxed) {
        let part = TrainConfig {
            episodes: chunk.min(target - state.episode),
            ..config.clone()
        };
        let rows = train(&mut policy, &part, &mut state, &mut curve, &stop)?;
        done += rows.len();
        last = rows.iter().rev().find_map(|r| r.validation_greedy).or(last);
        state.save(&policy, &checkpoint)?;
    }
    curve.flush()?;
    let secs = started.elapsed().as_secs_f64();
    if stop.load(Ordering::Relaxed) {
        println!(
            "stopped at episode {}; the checkpoint and curve so far are in {} (continue with --resume)",
            state.episode,
            out.display()
        );
        return Ok(ExitCode::from(130));
    }
    if let Some(path) = &file.checkpoint {
        copy_to(&checkpoint, path)?;
    }
    println!(
        "{} episodes in {:.1} s ({:.1} episodes/s) on {:?}; last validation greedy E {}; wrote {} and {}",
        done,
        secs,
        done as f64 / secs,
        device,
        last.map_or("-".into(), |v| format!("{v:.3}")),
        curve_path.display(),
        checkpoint.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// The curve file, ready to append to: a fresh one with its header, or (resuming at
/// `episode` > 0) the existing one cut back to the rows up to `episode`, so a curve that ran
/// ahead of its last checkpoint never holds an episode twice.
fn open_curve(path: &Path, episode: usize) -> anyhow::Result<std::io::BufWriter<std::fs::File>> {
    let mut text = format!("{}\n", uav_policy::train::CURVE_HEADER);
    if episode > 0 {
        let old = std::fs::read_to_string(path)
            .with_context(|| format!("reading {} to continue it", path.display()))?;
        for line in old.lines().skip(1) {
            let n: usize = line
                .split(',')
                .next()
                .and_then(|e| e.parse().ok())
                .with_context(|| format!("{}: a row without an episode number", path.display()))?;
            if n <= episode {
                text.push_str(line);
                text.push('\n');
            }
        }
    }
    std::fs::write(path, &text).with_context(|| format!("writing {}", path.display()))?;
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .with_context(|| format!("opening {}", path.display()))?;
    Ok(std::io::BufWriter::new(file))
}

fn copy_to(from: &Path, to: &Path) -> anyhow::Result<()> {
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::copy(from, to).with_context(|| format!("copying to {}", to.display()))?;
    Ok(())
}
