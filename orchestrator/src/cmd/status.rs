//! `orchestrator status RUN`: what a run folder holds (the named policies, training and
//! solve jobs done, any job recorded twice) and, for a run submitted to Slurm, each
//! submission's tasks as `squeue` has them, and every shard with jobs missing, with its
//! Slurm id and log.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;

use crate::experiment::{Experiment, Override};
use crate::jobs::{Done, used_policies};
use crate::slurm::{self, SlurmRun};

#[derive(clap::Args)]
pub struct Args {
    /// The run folder, e.g. results/quick/20261217-101500.
    dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let dir = &std::path::absolute(&args.dir)?;
    let slurm_run = SlurmRun::read(dir)?;
    if let Some(run) = &slurm_run {
        // The experiment file's paths start where the run was submitted.
        std::env::set_current_dir(&run.cwd)
            .with_context(|| format!("entering {}", run.cwd.display()))?;
    }
    let manifest = crate::manifest::read(dir).ok();
    let exp = match (&slurm_run, &manifest) {
        (Some(run), _) => {
            let sets = run
                .sets
                .iter()
                .map(|s| s.parse::<Override>().map_err(anyhow::Error::msg))
                .collect::<anyhow::Result<Vec<_>>>()?;
            Experiment::read_with(&run.config, &sets)?
        }
        (None, Some(m)) => {
            let file = m.config_file.as_ref().with_context(|| {
                format!("{}: the manifest names no experiment file", dir.display())
            })?;
            Experiment::read_with(file, &m.overrides)?
        }
        (None, None) => anyhow::bail!(
            "{}: not a run folder (no manifest.json, no slurm/slurm.json)",
            dir.display()
        ),
    };
    let done = Done::read(dir)?;
    let (train, solve) = done.missing(&exp);
    println!("{}: {}", exp.name, dir.display());
    if let Some(m) = &manifest {
        println!(
            "  reports drawn: {}",
            if m.finished { "yes" } else { "not yet" }
        );
    }
    let used = used_policies(&exp);
    if !used.is_empty() {
        let missing = done.missing_policies(&exp);
        println!(
            "  named policies: {} of {} ready{}",
            used.len() - missing.len(),
            used.len(),
            if missing.is_empty() {
                String::new()
            } else {
                format!(" (not yet: {})", missing.join(", "))
            }
        );
    }
    println!(
        "  training jobs: {} of {} done",
        exp.train.len() - train,
        exp.train.len()
    );
    println!(
        "  solve jobs: {} of {} done",
        exp.solve.len() - solve,
        exp.solve.len()
    );
    let mut twice: Vec<&String> = done
        .records
        .iter()
        .filter(|(_, n)| **n > 1)
        .map(|(id, _)| id)
        .collect();
    twice.sort();
    if !twice.is_empty() {
        println!(
            "  recorded more than once ({}): {}",
            twice.len(),
            twice
                .iter()
                .take(5)
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    if let Some(run) = &slurm_run {
        println!("  Slurm: {} shards", run.shards);
        for line in slurm::queue_lines(run)? {
            println!("  {line}");
        }
        for line in slurm::unfinished(&exp, dir, run)? {
            println!("  {line}");
        }
    }
    Ok(ExitCode::SUCCESS)
}
