//! `orchestrator train`: Algorithm 1 in one process, from a TOML file.

use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::{Context, bail};
use serde::Deserialize;
use uav_policy::{NetworkConfig, Policy, TrainConfig, train};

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
    /// Resume from this checkpoint (the episode count continues from --start-episode).
    #[arg(long)]
    resume: Option<PathBuf>,
    /// First episode number when resuming.
    #[arg(long, default_value_t = 0)]
    start_episode: usize,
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
    let mut policy = match &args.resume {
        Some(path) => Policy::load(path, device)?,
        None => Policy::seeded(
            NetworkConfig {
                hidden: n.hidden,
                stacks: n.stacks,
                heads: n.heads,
                ff: n.ff,
            },
            device,
            config.seed,
        ),
    };
    let out = args.out.unwrap_or(file.out);
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let curve_path = out.join("curve.csv");
    let mut curve = std::fs::File::create(&curve_path)
        .with_context(|| format!("creating {}", curve_path.display()))?;
    writeln!(curve, "{}", uav_policy::train::CURVE_HEADER)?;
    let started = std::time::Instant::now();
    let rows = train(&mut policy, &config, args.start_episode, &mut curve)?;
    let secs = started.elapsed().as_secs_f64();
    let checkpoint = out.join("policy.safetensors");
    policy.save(&checkpoint)?;
    if let Some(path) = &file.checkpoint {
        copy_to(&checkpoint, path)?;
    }
    let last = rows.iter().rev().find_map(|r| r.validation_greedy);
    println!(
        "{} episodes in {:.1} s ({:.1} episodes/s) on {:?}; last validation greedy E {}; wrote {} and {}",
        rows.len(),
        secs,
        rows.len() as f64 / secs,
        device,
        last.map_or("-".into(), |v| format!("{v:.3}")),
        curve_path.display(),
        checkpoint.display()
    );
    Ok(ExitCode::SUCCESS)
}

fn copy_to(from: &Path, to: &Path) -> anyhow::Result<()> {
    if let Some(dir) = to.parent() {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    std::fs::copy(from, to).with_context(|| format!("copying to {}", to.display()))?;
    Ok(())
}
