//! `orchestrator`: the platform's command line.
//!
//! A thin shell over the library crates: each subcommand parses its arguments, calls the
//! model and the solvers, and reports. See `orchestrator --help`.

mod cmd;
mod device;
mod experiment;
mod export;
mod fleet;
mod jobs;
mod manifest;
mod progress;
mod remote_workers;
mod shard;
mod sibling;
mod slurm;
mod training;

use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "orchestrator",
    version,
    about = "Task assignment for heterogeneous UAV swarms: instances, solvers, experiments",
    after_help = "The model, the generator, the MDP, the methods and every file format: docs/model.md. \
                  Adding a solver, a grid parameter or a report: CONTRIBUTING.md."
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Generate paper instances (docs/model.md §2) as instance files.
    Generate(cmd::generate::Args),
    /// Solve instance files with one or more methods and write solution files.
    Solve(cmd::solve::Args),
    /// Validate a solution against its instance and recompute E(S).
    Check(cmd::check::Args),
    /// Convert public weapon-target assignment files into instance files.
    ImportWta(cmd::import_wta::Args),
    /// Run an experiment file (a TOML grid) and write its results and report.
    Run(cmd::run::Args),
    /// What a run folder holds and, for a Slurm run, what its jobs are doing.
    Status(cmd::status::Args),
    /// Redraw the tables and figures of a run folder from its stored frames.
    Report(cmd::report::Args),
    /// Train the attention policy (REINFORCE, with or without the critic) from a TOML file.
    Train(cmd::train::Args),
    /// A copy of a policy with batch-norm statistics of its own for each scale.
    Calibrate(cmd::calibrate::Args),
    /// Benchmarks of the fleet: transport (iceoryx2 against a socket), training throughput.
    Bench(cmd::bench::Args),
}

fn main() -> ExitCode {
    uav_policy::allocator::keep_freed_memory();
    uav_policy::denormal::flush_denormals();
    // HiGHS warns whenever a solve stops at its time limit, which the exact solver asks for
    // and reads from the solve's status itself.
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "warn,zenoh=error,highs=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let result = match Cli::parse().command {
        Command::Generate(args) => cmd::generate::run(args),
        Command::Solve(args) => cmd::solve::run(args),
        Command::Check(args) => cmd::check::run(args),
        Command::ImportWta(args) => cmd::import_wta::run(args),
        Command::Run(args) => cmd::run::run(args),
        Command::Status(args) => cmd::status::run(args),
        Command::Report(args) => cmd::report::run(args),
        Command::Train(args) => cmd::train::run(args),
        Command::Bench(args) => cmd::bench::run(args),
        Command::Calibrate(args) => cmd::calibrate::run(args),
    };
    match result {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
