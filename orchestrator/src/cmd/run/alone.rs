//! Solves in a process of their own, so the peak memory a row reports is the solve's and not
//! the run's: the methods that prove bounds (the exact solver), whose memory is one of the
//! things a run measures and grows with the instance.
//!
//! The run hands the job's method, settings, seed and instance to a child `uav-solve-alone`
//! (`uav_solvers::alone`, built beside this program) on its standard input and reads the
//! solve from its standard output. The child links the solvers and the problem model, not
//! libtorch, so it starts in milliseconds and its own footprint is a few MiB. Its standard
//! error is the run's. It ignores SIGINT, so Ctrl-C lets it finish like any other job in
//! progress, and it dies with the run's process.

use std::io::Write;
use std::os::unix::process::CommandExt;
use std::process::{Command, Stdio};

use anyhow::{Context, bail};
use uav_report::SolveRow;
use uav_report::frames::PEAK_OF_SOLVE;
use uav_solvers::alone::{PROGRAM, Reply, Request};
use uav_solvers::method::Base;

use super::item::row;
use crate::experiment::SolveJob;
use crate::sibling::binary;

/// Whether a job runs in a process of its own.
pub fn runs_alone(job: &SolveJob) -> bool {
    matches!(job.method().base, Base::Classical(c) if c.proves_optimum)
}

/// Solves `job` in a child process and returns its row.
pub fn solve_alone(job: &SolveJob) -> anyhow::Result<SolveRow> {
    let program = binary(PROGRAM, "uav-solvers")?;
    let scenario = job.scenario()?;
    let request = Request::new(
        &job.method().name(),
        &job.solver_options(),
        &scenario,
        job.point.seed,
    );
    let mut command = Command::new(&program);
    command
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
        .with_context(|| format!("starting {}", program.display()))?;
    let pid = child.id();
    child
        .stdin
        .take()
        .expect("piped")
        .write_all(&serde_json::to_vec(&request).expect("a request serializes"))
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
    let reply: Reply = serde_json::from_str(text.trim())
        .with_context(|| format!("reading the solve its process wrote: `{}`", text.trim()))?;
    let peak_rss_mib = reply.peak_rss_mib;
    let mut row = row(job, &scenario, reply.solved(&scenario)?);
    row.peak_rss_mib = peak_rss_mib;
    row.peak_rss_of = Some(PEAK_OF_SOLVE.into());
    Ok(row)
}
