//! `orchestrator run FILE --executor slurm`: the run's jobs as one Slurm job array.
//!
//! Array task K runs `orchestrator run FILE --dir RUN --shard K/N` in the same run folder
//! (on the shared filesystem), appending to a jobs file of its own (`jobs.rs`). Named
//! policies that must be trained first are one job ahead of the array, which waits for it
//! (`--dependency=afterok`). The submitting process waits, showing progress from the jobs
//! files and the tasks' states from `squeue`, and returns when no task is left; the caller
//! then draws the reports from the jobs files. `--resume` submits only the shards with jobs
//! missing; a task that ended without finishing its shard is reported with its Slurm id
//! and its log.

mod queue;
mod sbatch;
mod state;

use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};

use crate::experiment::Experiment;
use crate::jobs::{Done, Follow};
use crate::shard::shards_with;
pub use queue::ended;
pub use state::SlurmRun;

/// The shards of `count` with jobs `done` does not hold.
fn missing_shards(exp: &Experiment, batch: usize, count: usize, done: &Done) -> Vec<usize> {
    shards_with(
        exp,
        batch,
        count,
        |id| !done.train.contains_key(id),
        |id| !done.solve.contains_key(id),
    )
}

/// How often the waiting process looks at the jobs files (reading only what they gained),
/// so that the reports start as soon as the last job's record is written, not when Slurm
/// has seen its task end.
const LOOK: Duration = Duration::from_millis(50);
/// How often it asks the queue.
const POLL: Duration = Duration::from_millis(500);

/// The Slurm options of `orchestrator run`.
#[derive(clap::Args, Debug, Clone, Default)]
pub struct SlurmArgs {
    /// `--executor slurm`: the partition (default: the cluster's default partition).
    #[arg(long)]
    pub partition: Option<String>,
    /// `--executor slurm`: each task's time limit, in sbatch's format (e.g. 2:00:00).
    #[arg(long)]
    pub time: Option<String>,
    /// `--executor slurm`: cores of each task: a training task's fleet and a solve shard's
    /// threads follow it (SLURM_CPUS_PER_TASK).
    #[arg(long, default_value_t = 1)]
    pub cpus_per_task: usize,
    /// `--executor slurm`: an extra sbatch argument, passed through (repeatable), e.g.
    /// `--sbatch-arg=--mem=8G`.
    #[arg(long = "sbatch-arg", value_name = "ARG", allow_hyphen_values = true)]
    pub sbatch_args: Vec<String>,
    /// `--executor slurm`: array tasks (shards); default: one per training job and four
    /// for the solve jobs. A resumed run keeps its count.
    #[arg(long)]
    pub shards: Option<usize>,
    /// `--executor slurm`: return once submitted; `orchestrator status RUN` shows the run,
    /// `orchestrator run FILE --resume` draws the reports once it is done.
    #[arg(long)]
    pub detach: bool,
}

/// What a submission is of.
pub struct Plan<'a> {
    pub exp: &'a Experiment,
    pub dir: &'a Path,
    /// The command line's `--set` overrides, as given.
    pub sets: Vec<String>,
    pub batch: usize,
}

/// How waiting ended.
pub enum Waited {
    /// `--detach`: the jobs are submitted.
    Detached,
    /// Every job is done: the reports can be drawn.
    Complete,
    /// Tasks ended with jobs missing (reported); `--resume` submits them again.
    Incomplete,
    /// Ctrl-C while waiting: the jobs go on in Slurm.
    Stopped,
}

/// The default shard count: one per training job and four for the solve jobs.
fn default_shards(exp: &Experiment) -> usize {
    (exp.train.len() + if exp.solve.is_empty() { 0 } else { 4 }).max(1)
}

/// Submits what the run folder is missing, and waits unless `--detach`.
pub fn submit_and_wait(plan: &Plan, args: &SlurmArgs, stop: &AtomicBool) -> anyhow::Result<Waited> {
    let dir = std::path::absolute(plan.dir)?;
    let slurm_dir = dir.join("slurm");
    std::fs::create_dir_all(&slurm_dir)
        .with_context(|| format!("creating {}", slurm_dir.display()))?;
    let mut run = match SlurmRun::read(&dir)? {
        Some(run) => {
            if let Some(n) = args.shards.filter(|&n| n != run.shards) {
                bail!(
                    "--shards {n}: {} was submitted as {} shards, and a resumed run keeps them",
                    dir.display(),
                    run.shards
                );
            }
            run
        }
        None => SlurmRun {
            config: std::path::absolute(&plan.exp.file)?,
            sets: plan.sets.clone(),
            batch: plan.batch,
            shards: args.shards.unwrap_or_else(|| default_shards(plan.exp)),
            cwd: std::env::current_dir()?,
            submissions: Vec::new(),
        },
    };
    if run.shards == 0 {
        bail!("--shards 0: a run needs at least one shard");
    }
    let done = Done::read(&dir)?;
    let policies = !done.missing_policies(plan.exp).is_empty();
    let shards = missing_shards(plan.exp, run.batch, run.shards, &done);
    let exe = std::env::current_exe().context("finding the orchestrator binary")?;
    let mut command = vec![
        sbatch::quote(&exe.to_string_lossy()),
        "run".into(),
        sbatch::quote(&run.config.to_string_lossy()),
        "--dir".into(),
        sbatch::quote(&dir.to_string_lossy()),
        "--batch".into(),
        run.batch.to_string(),
    ];
    for set in &run.sets {
        command.extend(["--set".into(), sbatch::quote(set)]);
    }
    let mut common = vec![
        format!("--job-name={}", plan.exp.name),
        format!("--cpus-per-task={}", args.cpus_per_task),
    ];
    common.extend(args.partition.iter().map(|p| format!("--partition={p}")));
    common.extend(args.time.iter().map(|t| format!("--time={t}")));
    common.extend(args.sbatch_args.iter().cloned());

    let mut policies_job = None;
    if policies {
        let script = slurm_dir.join("policies.sh");
        let mut c = command.clone();
        c.push("--policies-only".into());
        write_script(&script, &sbatch::script("the named policies", &run.cwd, &c))?;
        let mut a = common.clone();
        a.push(format!("--output={}", slurm_dir.join("%j.log").display()));
        let id = sbatch::submit(&script, &a)?;
        eprintln!("submitted the named policies as Slurm job {id}");
        run.submissions.push(state::Submission {
            job: id.clone(),
            shards: Vec::new(),
            at: now(),
        });
        policies_job = Some(id);
    }
    if !shards.is_empty() {
        let script = slurm_dir.join("shards.sh");
        let mut c = command.clone();
        c.extend([
            "--shard".into(),
            format!("\"${{SLURM_ARRAY_TASK_ID}}/{}\"", run.shards),
        ]);
        write_script(
            &script,
            &sbatch::script(
                &format!("array task K runs shard K of {}", run.shards),
                &run.cwd,
                &c,
            ),
        )?;
        let mut a = common.clone();
        a.push(format!("--array={}", sbatch::array_spec(&shards)));
        a.push(format!(
            "--output={}",
            slurm_dir.join("%A_%a.log").display()
        ));
        if let Some(p) = &policies_job {
            a.extend([
                format!("--dependency=afterok:{p}"),
                "--kill-on-invalid-dep=yes".into(),
            ]);
        }
        let id = sbatch::submit(&script, &a)?;
        eprintln!(
            "submitted {} of {} shards as Slurm job array {id}",
            shards.len(),
            run.shards
        );
        run.submissions.push(state::Submission {
            job: id,
            shards: shards.clone(),
            at: now(),
        });
    }
    run.write(&dir)?;
    if args.detach {
        println!(
            "submitted to Slurm; `orchestrator status {}` shows the run",
            dir.display()
        );
        return Ok(Waited::Detached);
    }
    wait(plan.exp, &dir, &run, stop)
}

fn now() -> String {
    chrono::Utc::now().to_rfc3339_opts(chrono::SecondsFormat::Secs, true)
}

fn write_script(path: &Path, text: &str) -> anyhow::Result<()> {
    use std::os::unix::fs::PermissionsExt as _;
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))?;
    std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755))
        .with_context(|| format!("making {} executable", path.display()))
}

/// Waits until no task of the run is left in the queue, showing the jobs done.
fn wait(exp: &Experiment, dir: &Path, run: &SlurmRun, stop: &AtomicBool) -> anyhow::Result<Waited> {
    let total = (exp.train.len() + exp.solve.len()) as u64;
    let bar = crate::progress::Progress::new("slurm", "jobs", total);
    let ids = run.job_ids();
    let mut follow = Follow::default();
    let mut asked: Option<Instant> = None;
    loop {
        if follow.look(dir)? {
            let (train, solve) = follow.done.missing(exp);
            bar.set(total - (train + solve) as u64);
            if train + solve == 0 && follow.done.missing_policies(exp).is_empty() {
                break;
            }
        }
        if asked.is_none_or(|t| t.elapsed() >= POLL) {
            asked = Some(Instant::now());
            match queue::states(&ids) {
                Ok(states) => {
                    let pending = states.values().filter(|s| s.as_str() == "PENDING").count();
                    let running = states.values().filter(|s| !ended(s)).count() - pending;
                    bar.set_message(format!("{running} tasks running, {pending} pending"));
                    if states.values().all(|s| ended(s)) {
                        break;
                    }
                }
                // The queue is the one word on whether tasks are left: ask again.
                Err(e) => bar.set_message(format!("{e:#}; asking again")),
            }
        }
        if stop.load(Ordering::Relaxed) {
            bar.finish();
            eprintln!(
                "stopped waiting; the jobs go on in Slurm (`scancel {}` cancels them). \
                 `orchestrator status {}` shows them",
                ids.join(" "),
                dir.display()
            );
            return Ok(Waited::Stopped);
        }
        std::thread::sleep(LOOK);
    }
    bar.finish();
    let unfinished = unfinished(exp, dir, run)?;
    if unfinished.is_empty() {
        return Ok(Waited::Complete);
    }
    for line in &unfinished {
        eprintln!("{line}");
    }
    Ok(Waited::Incomplete)
}

/// A line for each shard (and the policies job) that has jobs missing: its Slurm task id,
/// its last known state and its log.
pub fn unfinished(exp: &Experiment, dir: &Path, run: &SlurmRun) -> anyhow::Result<Vec<String>> {
    let done = Done::read(dir)?;
    let missing = done.missing_policies(exp);
    let shards = missing_shards(exp, run.batch, run.shards, &done);
    if missing.is_empty() && shards.is_empty() {
        return Ok(Vec::new());
    }
    let states = queue::states(&run.job_ids())?;
    let mut lines = Vec::new();
    let describe = |what: String, k: Option<usize>| -> Option<String> {
        let submission = run.newest(k)?;
        let task = submission.task(k);
        let state = states
            .get(&task)
            .map_or("no longer in the queue", |s| s.as_str());
        let log = SlurmRun::log(dir, &task);
        Some(if log.exists() {
            format!("{what}: Slurm job {task}, {state}; log {}", log.display())
        } else {
            // A task cancelled before it started leaves no trace without accounting.
            format!("{what}: Slurm job {task}, {state}; it never started (no log)")
        })
    };
    if !missing.is_empty() {
        lines.extend(describe(
            format!("named policies not trained ({})", missing.join(", ")),
            None,
        ));
    }
    for k in shards {
        lines.push(
            describe(
                format!("shard {k}/{} has jobs missing", run.shards),
                Some(k),
            )
            .unwrap_or_else(|| {
                format!("shard {k}/{} has jobs missing: never submitted", run.shards)
            }),
        );
    }
    Ok(lines)
}

/// What `orchestrator status` prints of the run's Slurm jobs.
pub fn queue_lines(run: &SlurmRun) -> anyhow::Result<Vec<String>> {
    let ids = run.job_ids();
    let states = queue::states(&ids)?;
    let mut lines = Vec::new();
    for s in &run.submissions {
        let what = if s.shards.is_empty() {
            "the named policies".to_string()
        } else {
            format!("shards {}", sbatch::array_spec(&s.shards))
        };
        let mut counts = std::collections::BTreeMap::<&str, usize>::new();
        for (task, state) in &states {
            if task == &s.job || task.starts_with(&format!("{}_", s.job)) {
                *counts.entry(state.as_str()).or_default() += 1;
            }
        }
        let counts = if counts.is_empty() {
            "no longer in the queue".to_string()
        } else {
            counts
                .iter()
                .map(|(s, n)| format!("{n} {s}"))
                .collect::<Vec<_>>()
                .join(", ")
        };
        lines.push(format!("Slurm job {} ({what}, {}): {counts}", s.job, s.at));
    }
    Ok(lines)
}
