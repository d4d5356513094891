//! `orchestrator import-wta`: public weapon-target assignment files as instance files.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use uav_model::io::{read_wta, write_instance};

#[derive(clap::Args)]
pub struct Args {
    /// WTA files: `m n mu`, n target values, then `i j p_ij` lines (Andersen, Pavlikov and
    /// Toffolo, 2022).
    #[arg(required = true)]
    files: Vec<PathBuf>,
    /// Output folder for `{file stem}.json` (created if missing).
    #[arg(long)]
    out: PathBuf,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let mut failures = 0;
    for file in &args.files {
        match read_wta(file) {
            Ok(scenario) => {
                let path = args.out.join(format!("{}.json", scenario.name));
                write_instance(&path, &scenario)?;
                println!(
                    "{}: {} weapons x {} targets, {} shots each -> {}",
                    file.display(),
                    scenario.n_uavs(),
                    scenario.n_targets(),
                    scenario.uavs.first().map_or(0, |u| u.attacks),
                    path.display()
                );
            }
            Err(e) => {
                eprintln!("error: {e}");
                failures += 1;
            }
        }
    }
    Ok(if failures == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}
