//! `orchestrator report DIR`: redraws every table and figure of a run folder from its
//! stored frames (`results.parquet`, `curves.parquet`) and `manifest.json`, without
//! recomputing anything.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::{Context, bail};
use uav_report::{RunReport, write_reports};

#[derive(clap::Args)]
pub struct Args {
    /// A run folder, e.g. results/table5/20261214-071255.
    dir: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let manifest = crate::manifest::read(&args.dir)?;
    if !manifest.finished {
        bail!(
            "{}: the run did not finish; continue it with `orchestrator run FILE --resume` first",
            args.dir.display()
        );
    }
    let report = RunReport {
        dir: args.dir.clone(),
        name: manifest.experiment,
        source: manifest.source,
        kinds: manifest.reports,
    };
    let written =
        write_reports(&report).with_context(|| format!("redrawing {}", args.dir.display()))?;
    for f in &written.files {
        println!("{}", f.display());
    }
    Ok(ExitCode::SUCCESS)
}
