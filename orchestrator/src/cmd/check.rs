//! `orchestrator check`: is a solution feasible, and what is its E(S)?

use std::path::PathBuf;
use std::process::ExitCode;

use uav_model::io::{read_instance, read_solution};
use uav_model::{benefit, check, effectiveness};

#[derive(clap::Args)]
pub struct Args {
    /// The instance file.
    instance: PathBuf,
    /// The solution file.
    solution: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let scenario = read_instance(&args.instance)?;
    let file = read_solution(&args.solution, &scenario)?;
    if file.instance != scenario.name {
        eprintln!(
            "warning: {} is for instance `{}`, {} is `{}`",
            args.solution.display(),
            file.instance,
            args.instance.display(),
            scenario.name
        );
    }
    let solution = file.solution();
    let flight = match check(&scenario, &solution) {
        Ok(f) => f,
        Err(v) => {
            println!("infeasible: {v}");
            return Ok(ExitCode::FAILURE);
        }
    };
    let e = effectiveness(&scenario, &solution);
    let longest = flight.distance_km.iter().cloned().fold(0.0, f64::max);
    println!(
        "feasible: E = {e:.6}, B = {:.6}, {} tasks, longest flight {longest:.3} km ({} by {})",
        benefit(&scenario, &solution),
        solution.n_tasks(),
        file.method,
        args.solution.display()
    );
    if (e - file.effectiveness).abs() > 1e-6 * e.abs().max(1.0) {
        println!(
            "mismatch: the file states effectiveness {}, the plans give {e:.6}",
            file.effectiveness
        );
        return Ok(ExitCode::FAILURE);
    }
    Ok(ExitCode::SUCCESS)
}
