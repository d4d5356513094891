//! Solves in a process of their own, so the peak memory a row reports is the solve's and not
//! the run's: the methods that prove bounds (the exact solver), whose memory is one of the
//! things a run measures and grows with the instance.
//!
//! The run hands the job's resolved point, as JSON, to a child `orchestrator solve-job` on
//! its standard input; the child rebuilds the job from it, solves it as the run would, and
//! writes the row, as JSON, on its standard output. Its standard error is the run's. The
//! child ignores SIGINT, so Ctrl-C lets it finish like any other job in progress, and it
//! dies with the run's process.

use std::collections::HashMap;
use std::io::{Read, Write};
use std::os::unix::process::CommandExt;
use std::process::{Command, ExitCode, Stdio};

use anyhow::{Context, bail};
use uav_report::SolveRow;
use uav_report::frames::PEAK_OF_SOLVE;
use uav_solvers::method::Base;

use super::item::solve_item;
use crate::experiment::{SolveJob, SolvePoint};

/// Whether a job runs in a process of its own.
pub fn runs_alone(job: &SolveJob) -> bool {
    matches!(job.method().base, Base::Classical(c) if c.proves_optimum)
}

/// Solves `job` in a child process and returns its row.
pub fn solve_alone(job: &SolveJob) -> anyhow::Result<SolveRow> {
    let exe = std::env::current_exe().context("finding this program to start a solve")?;
    let mut command = Command::new(&exe);
    command
        .arg("solve-job")
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::inherit());
    // SAFETY: the closure runs in the child between fork and exec, and calls only prctl and
    // signal, which are async-signal-safe, with plain integer arguments.
    unsafe {
        command.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            libc::signal(libc::SIGINT, libc::SIG_IGN);
            Ok(())
        });
    }
    let mut child = command
        .spawn()
        .with_context(|| format!("starting {} solve-job", exe.display()))?;
    let pid = child.id();
    let point = serde_json::to_vec(&job.point).expect("a point serializes");
    child
        .stdin
        .take()
        .expect("piped")
        .write_all(&point)
        .context("handing the job to its process")?;
    let output = child
        .wait_with_output()
        .context("waiting for the solve's process")?;
    if !output.status.success() {
        bail!(
            "its process (pid {pid}) ended with {}; its messages are above",
            output.status
        );
    }
    let text = String::from_utf8_lossy(&output.stdout);
    let row: SolveRow = serde_json::from_str(text.trim())
        .with_context(|| format!("reading the row its process wrote: `{}`", text.trim()))?;
    if row.job != job.id {
        bail!("its process solved job `{}` instead", row.job);
    }
    Ok(row)
}

/// `orchestrator solve-job`: one job's point from standard input, its row to standard
/// output.
pub fn solve_job() -> anyhow::Result<ExitCode> {
    let mut input = String::new();
    std::io::stdin()
        .read_to_string(&mut input)
        .context("reading the job from standard input")?;
    let point: SolvePoint =
        serde_json::from_str(&input).context("the job on standard input is not a solve point")?;
    if point.uavs.is_none() || point.targets.is_none() {
        bail!("the job on standard input is not resolved: it lacks `uavs` or `targets`");
    }
    let job = SolveJob::new(point);
    if !runs_alone(&job) {
        bail!(
            "solve-job runs the methods that prove bounds, not `{}`",
            job.method().name()
        );
    }
    let mut rows = solve_item(&[&job], &HashMap::new(), &mut HashMap::new())
        .with_context(|| format!("job {}", job.id))?;
    let mut row = rows.pop().expect("one row per job");
    row.peak_rss_of = Some(PEAK_OF_SOLVE.into());
    println!("{}", serde_json::to_string(&row)?);
    Ok(ExitCode::SUCCESS)
}
