//! `orchestrator calibrate`: a copy of a policy with batch-norm statistics of its own for
//! each scale ([`uav_policy::statistics`]), which the RL decoders then use at those scales.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, bail};
use tch::Device;
use uav_model::generator::Layout;
use uav_policy::calibrate::{Calibration, calibrate};
use uav_policy::{Policy, Precision};

#[derive(clap::Args)]
pub struct Args {
    /// The policy to calibrate.
    checkpoint: PathBuf,
    /// Where the calibrated copy goes (never the checkpoint itself, and not over an
    /// existing file without --force).
    #[arg(long)]
    out: PathBuf,
    /// The scales (UAVsxTARGETS) to estimate statistics for; others keep the running ones.
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "10x3,20x3,30x3,10x6,20x6,50x6,10x10,20x10,50x10"
    )]
    scales: Vec<String>,
    /// Generated instances per scale (p modes and distance models in turn).
    #[arg(long, default_value_t = Calibration::default().instances)]
    instances: u64,
    /// Sampled rollouts of each instance.
    #[arg(long, default_value_t = Calibration::default().rollouts)]
    rollouts: usize,
    /// The instances' seed: instance k is the scenario seed seed * 1000003 + k (pick one
    /// whose instances are not the ones you evaluate on).
    #[arg(long, default_value_t = Calibration::default().seed)]
    seed: u64,
    /// The most (state, pair) rows of one recording pass, as of a learning chunk: the
    /// played states go through in passes of this size and the statistics are their mean.
    #[arg(long, default_value_t = Calibration::default().max_pairs)]
    max_pairs: usize,
    /// The precision the policy plays the instances in.
    #[arg(long, default_value = "auto")]
    precision: Precision,
    /// Replace an existing file at --out.
    #[arg(long)]
    force: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let scales = args
        .scales
        .iter()
        .map(|s| {
            Layout::Uniform
                .parse_scale(s)
                .with_context(|| format!("--scales: `{s}` is not a scale (UAVsxTARGETS)"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut seen = std::collections::BTreeSet::new();
    if let Some(s) = scales.iter().find(|&&s| !seen.insert(s)) {
        bail!("--scales: {}x{} is named twice", s.0, s.1);
    }
    if args.out.exists() {
        let same = std::fs::canonicalize(&args.out)? == std::fs::canonicalize(&args.checkpoint)?;
        if same {
            bail!(
                "--out {} is the checkpoint being calibrated; write the copy elsewhere",
                args.out.display()
            );
        }
        if !args.force {
            bail!("{} exists; pass --force to replace it", args.out.display());
        }
    }
    let mut policy = Policy::load(&args.checkpoint, Device::Cpu)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    policy.set_precision(args.precision)?;
    let calibration = Calibration {
        instances: args.instances,
        rollouts: args.rollouts,
        seed: args.seed,
        max_pairs: args.max_pairs,
    };
    // A scale plays with its own statistics only, so each is estimated from the
    // checkpoint's, whatever the scales before it.
    for &(u, v) in &scales {
        let started = Instant::now();
        let stats = calibrate(&policy, (u, v), &calibration);
        policy.scale_statistics.insert((u, v), stats);
        println!("{u}x{v}: {:.1} s", started.elapsed().as_secs_f64());
    }
    if let Some(dir) = args.out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    }
    policy
        .save(&args.out)
        .with_context(|| format!("writing {}", args.out.display()))?;
    println!(
        "{}: {} with statistics for {} scales ({} instances x {} rollouts each, seed {})",
        args.out.display(),
        args.checkpoint.display(),
        scales.len(),
        calibration.instances,
        calibration.rollouts,
        calibration.seed
    );
    Ok(ExitCode::SUCCESS)
}
