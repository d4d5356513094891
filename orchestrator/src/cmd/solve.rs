//! `orchestrator solve`: solution files for instance files.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use uav_model::io::{SolutionFile, read_instance, write_solution};
use uav_model::swarm_cost;
use uav_solvers::{GaConfig, SolverOptions, by_name, solve_timed};

#[derive(clap::Args)]
pub struct Args {
    /// Method(s): rsa, greedy, ga. Repeat the flag or separate with commas.
    #[arg(long = "method", required = true, value_delimiter = ',')]
    methods: Vec<String>,
    /// Output folder for `{stem}.{method}.json` (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the randomized methods.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// GA: number of generations.
    #[arg(long, default_value_t = GaConfig::default().generations)]
    ga_generations: usize,
    /// GA: population size.
    #[arg(long, default_value_t = GaConfig::default().population)]
    ga_population: usize,
    /// Instance files.
    #[arg(required = true)]
    instances: Vec<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let options = SolverOptions {
        ga: GaConfig {
            generations: args.ga_generations,
            population: args.ga_population,
            ..GaConfig::default()
        },
    };
    let solvers = args
        .methods
        .iter()
        .map(|m| by_name(m, &options))
        .collect::<Result<Vec<_>, _>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

    let mut failures = 0;
    for path in &args.instances {
        let scenario = match read_instance(path) {
            Ok(s) => s,
            Err(e) => {
                eprintln!("error: {e}");
                failures += 1;
                continue;
            }
        };
        let stem = stem(path);
        for solver in &solvers {
            let name = solver.name();
            let solved = match solve_timed(solver.as_ref(), &scenario, args.seed) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {}: {e}", path.display());
                    failures += 1;
                    continue;
                }
            };
            let out = args.out.join(format!("{stem}.{name}.json"));
            let file = SolutionFile::new(
                &scenario.name,
                &name,
                &solved.solution,
                solved.effectiveness,
                solved.seconds,
            );
            write_solution(&out, &file)?;
            println!(
                "{stem:<24} {name:<8} E = {:>10.4}  B = {:>10.4}  {:>8} tasks  {:>12.6} s  -> {}",
                solved.effectiveness,
                solved.effectiveness - swarm_cost(&scenario),
                solved.solution.n_tasks(),
                solved.seconds,
                out.display()
            );
        }
    }
    Ok(if failures == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// The instance file's name without `.json`.
fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "instance".into())
}
