//! `orchestrator run`: an experiment file, end to end.
//!
//! Three stages, each resumable (`stages.rs`): the named policies, the training jobs and
//! the solve jobs. Every finished job is appended to the process's jobs file in the run
//! folder (`{out}/{name}/{timestamp}/`, or `--dir`) as it finishes (`jobs.rs`); Ctrl-C
//! lets the jobs in progress finish, keeps them and stops; `--resume` continues the newest
//! run folder of the experiment and runs only what the jobs files do not hold. When every
//! job is done, the rows become Polars frames (`results.parquet`, `curves.parquet`) and the
//! reports are drawn from them (`orchestrator report` redraws them).
//!
//! The executors: `local` (the default) runs everything in this process; `slurm` submits
//! the jobs as a Slurm job array of `--shard K/N` processes (`slurm/`), waits for them and
//! draws the reports.

mod alone;
mod dry_run;
mod item;
mod stages;

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use uav_report::frames::{curve_frame, solve_frame, write_parquet};
use uav_report::{CURVES, RESULTS, RunReport, write_reports};

use crate::experiment::{Experiment, Override};
use crate::jobs::{self, Done, JobLog};
use crate::shard::Shard;
use crate::slurm::{self, SlurmArgs, Waited};
use stages::{Interrupted, Stages, gather};

/// Where the jobs of a run are carried out.
#[derive(clap::ValueEnum, Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum Executor {
    /// In this process.
    #[default]
    Local,
    /// As a Slurm job array (sbatch), from this process's machine.
    Slurm,
}

#[derive(clap::Args)]
pub struct Args {
    /// The experiment file, e.g. experiments/table5.toml.
    config: PathBuf,
    /// Results root: the run goes to OUT/{name}/{timestamp}/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// The run folder itself, instead of OUT/{name}/{timestamp}/; one that exists is
    /// continued, as with --resume.
    #[arg(long, value_name = "RUN")]
    dir: Option<PathBuf>,
    /// Continue the newest run folder of this experiment under OUT: finished jobs are
    /// kept, the others are run.
    #[arg(long)]
    resume: bool,
    /// Replace or add a key before the file is checked: `solve.KEY=VALUE` or
    /// `solve.grid.KEY=[...]` (also `train.`), e.g. `--set train.grid.scale='["10x10"]'`.
    /// Repeatable; the manifest records it.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<String>,
    /// RL methods: decode up to N instances of one grid point (its repeats) as one batch;
    /// 0 (the default): all of them; 1: one by one. A row's `seconds` is then the batch's
    /// wall time divided by its instances, and its `batch` says how many.
    #[arg(long, default_value_t = 0)]
    batch: usize,
    /// Where the jobs run.
    #[arg(long, value_enum, default_value_t = Executor::Local)]
    executor: Executor,
    /// Run only shard K of N of the training and solve jobs (needs --dir; what the Slurm
    /// executor's array tasks run): the finished jobs go to a jobs file of the shard's own,
    /// and no report is drawn.
    #[arg(
        long,
        value_name = "K/N",
        requires = "dir",
        conflicts_with = "policies_only"
    )]
    shard: Option<Shard>,
    /// Train only the named policies that are missing, then stop (what the Slurm executor
    /// runs ahead of its shards).
    #[arg(long)]
    policies_only: bool,
    /// Check the file and print what the run would do (its jobs, where each policy comes
    /// from, missing instance files); run nothing and write nothing.
    #[arg(long, conflicts_with_all = ["resume", "dir", "shard", "policies_only"])]
    dry_run: bool,
    #[command(flatten)]
    slurm: SlurmArgs,
}

/// The newest run folder of experiment `name` under `out`.
fn newest_run(out: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let root = out.join(name);
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .with_context(|| format!("--resume: no runs of `{name}` under {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| !jobs::files(p).is_empty() || p.join("manifest.json").exists())
        .collect();
    dirs.sort();
    dirs.pop().with_context(|| {
        format!(
            "--resume: no run folder with a jobs file under {}",
            root.display()
        )
    })
}

/// The Slurm options given without `--executor slurm`.
fn slurm_options_given(a: &SlurmArgs) -> Option<&'static str> {
    [
        (a.partition.is_some(), "--partition"),
        (a.time.is_some(), "--time"),
        (a.cpus_per_task != 1, "--cpus-per-task"),
        (!a.sbatch_args.is_empty(), "--sbatch-arg"),
        (a.shards.is_some(), "--shards"),
        (a.detach, "--detach"),
    ]
    .into_iter()
    .find_map(|(given, name)| given.then_some(name))
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if args.executor == Executor::Local
        && let Some(flag) = slurm_options_given(&args.slurm)
    {
        bail!("{flag} is an option of --executor slurm");
    }
    if args.executor == Executor::Slurm && (args.shard.is_some() || args.policies_only) {
        bail!("--shard and --policies-only run in this process: drop --executor slurm");
    }
    // Everything is checked before anything is written.
    let overrides = args
        .set
        .iter()
        .map(|s| {
            s.parse::<Override>()
                .map_err(|e| anyhow::anyhow!("--set {e}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let exp = Experiment::read_with(&args.config, &overrides)?;
    if args.dry_run {
        print!("{}", dry_run::describe(&exp));
        return Ok(ExitCode::SUCCESS);
    }
    let dir = match (&args.dir, args.resume) {
        (Some(dir), _) => dir.clone(),
        (None, true) => newest_run(&args.out, &exp.name)?,
        (None, false) => args
            .out
            .join(&exp.name)
            .join(chrono::Utc::now().format("%Y%m%d-%H%M%S").to_string()),
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    // A Slurm task's threads follow its allocation.
    if std::env::var_os("SLURM_CPUS_PER_TASK").is_some() {
        let _ = rayon::ThreadPoolBuilder::new()
            .num_threads(crate::training::cores())
            .build_global();
    }
    let started = std::time::Instant::now();
    let earlier_wall = crate::manifest::read_wall(&dir);
    let is_part = args.shard.is_some() || args.policies_only;
    if args.executor == Executor::Slurm {
        crate::manifest::write(&exp, &dir, earlier_wall, false)?;
        let plan = slurm::Plan {
            exp: &exp,
            dir: &dir,
            sets: args.set.clone(),
            batch: args.batch,
        };
        match slurm::submit_and_wait(&plan, &args.slurm, &stop)? {
            Waited::Complete => {}
            Waited::Detached => return Ok(ExitCode::SUCCESS),
            Waited::Stopped => return Ok(ExitCode::from(130)),
            Waited::Incomplete => {
                crate::manifest::write(
                    &exp,
                    &dir,
                    earlier_wall + started.elapsed().as_secs_f64(),
                    false,
                )?;
                eprintln!(
                    "the run is incomplete; `orchestrator run {} --executor slurm --dir {}` \
                     submits what is missing",
                    args.config.display(),
                    dir.display()
                );
                return Ok(ExitCode::FAILURE);
            }
        }
    } else {
        let file = match args.shard {
            Some(s) => jobs::shard_file(s.index, s.count),
            None if args.policies_only => jobs::POLICIES.to_string(),
            None => jobs::LOCAL.to_string(),
        };
        let done = Done::read(&dir)?;
        let log = JobLog::open(dir.join(file))?;
        eprintln!(
            "{}{}: {} training jobs, {} solve jobs; results in {}",
            exp.name,
            args.shard
                .map_or(String::new(), |s| format!(" (shard {s})")),
            exp.train.len(),
            exp.solve.len(),
            dir.display()
        );
        let stages = Stages {
            exp: &exp,
            dir: &dir,
            done: &done,
            log: &log,
            stop: &stop,
            shard: args.shard,
            batch: args.batch,
        };
        let ran = (|| -> anyhow::Result<Result<(), Interrupted>> {
            let checkpoints = match stages.policies()? {
                Ok(c) => c,
                Err(i) => return Ok(Err(i)),
            };
            if args.policies_only {
                return Ok(Ok(()));
            }
            if let Err(i) = stages.train_jobs()? {
                return Ok(Err(i));
            }
            stages.solve_jobs(&checkpoints)
        })()?;
        if ran.is_err() {
            if !is_part {
                let wall = earlier_wall + started.elapsed().as_secs_f64();
                crate::manifest::write(&exp, &dir, wall, false)?;
            }
            eprintln!(
                "interrupted: the finished jobs are in {}; continue with `orchestrator run {} --dir {}{}`",
                log.path().display(),
                args.config.display(),
                dir.display(),
                args.shard
                    .map_or(String::new(), |s| format!(" --shard {s}"))
            );
            return Ok(ExitCode::from(130));
        }
        if is_part {
            eprintln!(
                "{}{}: done in {:.1} s",
                exp.name,
                args.shard
                    .map_or(" (named policies)".to_string(), |s| format!(" (shard {s})")),
                started.elapsed().as_secs_f64()
            );
            return Ok(ExitCode::SUCCESS);
        }
    }
    report(&exp, &dir, earlier_wall + started.elapsed().as_secs_f64())
}

/// Every job is done: the frames, the manifest and the reports.
fn report(exp: &Experiment, dir: &Path, wall: f64) -> anyhow::Result<ExitCode> {
    let done = Done::read(dir)?;
    let (curves, rows) = gather(exp, &done).map_err(|(train, solve)| {
        anyhow::anyhow!(
            "{}: {train} training and {solve} solve jobs are missing",
            dir.display()
        )
    })?;
    if !exp.solve.is_empty() {
        write_parquet(&mut solve_frame(&rows)?, &dir.join(RESULTS))?;
    }
    if !exp.train.is_empty() {
        write_parquet(&mut curve_frame(&curves)?, &dir.join(CURVES))?;
    }
    let manifest = crate::manifest::write(exp, dir, wall, true)?;
    let report = RunReport {
        dir: dir.to_path_buf(),
        name: exp.name.clone(),
        source: manifest.source,
        kinds: exp.reports.clone(),
    };
    let written = write_reports(&report)?;
    println!(
        "{}: {} solves, {} training curves in {:.1} s; wrote {} files in {}",
        exp.name,
        rows.len(),
        exp.train.len(),
        wall,
        written.files.len() + 2,
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}
