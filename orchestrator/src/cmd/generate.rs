//! `orchestrator generate`: paper instances as files.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use uav_model::DistanceModel;
use uav_model::generator::{Formation, GeneratorConfig, PMode, generate};
use uav_model::io::write_instance;

#[derive(clap::Args)]
pub struct Args {
    /// Number of UAVs M (types I:II:III as 2M/5 : 2M/5 : M/5).
    #[arg(long)]
    uavs: usize,
    /// Number of targets: 3, 6 or 10 for the paper's formations F3, F6, F10; any other
    /// number needs `--uniform-targets`.
    #[arg(long)]
    targets: usize,
    /// Seed of the first instance; instance k gets seed + k.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// How many instances.
    #[arg(long, default_value_t = 1)]
    count: u64,
    /// Output folder (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Damage probabilities: per pair (the paper), per UAV, or constant.
    #[arg(long, default_value = "pair")]
    p_mode: PMode,
    /// Flight distance model.
    #[arg(long, default_value = "sequential")]
    distance_model: DistanceModel,
    /// Time limit T, hours.
    #[arg(long, default_value_t = 0.1)]
    time_limit: f64,
    /// Place the targets uniformly at random instead of in a paper formation.
    #[arg(long)]
    uniform_targets: bool,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let formation = if args.uniform_targets {
        Formation::Uniform {
            count: args.targets,
        }
    } else {
        match Formation::paper(args.targets) {
            Some(f) => f,
            None => bail!(
                "--targets {}: the paper's formations have 3, 6 or 10 targets; add --uniform-targets for a random layout",
                args.targets
            ),
        }
    };
    if !(args.time_limit.is_finite() && args.time_limit >= 0.0) {
        bail!(
            "--time-limit {}: must be a non-negative number of hours",
            args.time_limit
        );
    }
    let cfg = GeneratorConfig {
        n_uavs: args.uavs,
        formation,
        p_mode: args.p_mode,
        time_limit_h: args.time_limit,
        distance_model: args.distance_model,
        ..GeneratorConfig::default()
    };
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    for k in 0..args.count {
        let seed = args.seed + k;
        let scenario = generate(&cfg, seed);
        let path = args.out.join(format!("{}.json", scenario.name));
        write_instance(&path, &scenario)?;
        println!("{}", path.display());
    }
    Ok(ExitCode::SUCCESS)
}
