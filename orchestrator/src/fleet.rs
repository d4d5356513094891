//! Running the fleet: one learner and N workers as child processes, watched.
//!
//! The supervisor writes the run's plan, clears what dead nodes of a crashed run left in
//! shared memory, starts the learner and the workers (each dies with the orchestrator:
//! `PR_SET_PDEATHSIG`), and then every 50 ms: reads the heartbeats, draws the progress bar,
//! appends a row to `OUT/fleet.csv` every second, restarts a worker that exited or whose
//! heartbeats stopped for `hang_timeout`, and ends when the learner does. Ctrl-C asks every
//! process to stop (SIGINT: the learner saves its checkpoint and curve), waits at most a
//! second, kills what is left and cleans up its shared memory.

use std::io::Write;
use std::os::unix::process::CommandExt;
use std::path::Path;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::Context;
use uav_fleet::{FleetNode, Heartbeat, HeartbeatReceiver, Role, ServiceNames, cleanup_dead_nodes};
use uav_plan::{FleetPlan, RunFolder};

use crate::sibling::binary;

/// How a fleet run ended.
#[derive(Debug)]
pub struct FleetOutcome {
    pub learner: ExitStatus,
    pub restarts: u64,
    pub stopped: bool,
    pub last: Heartbeat,
}

/// One worker process of the run, in `OUT/workers.json`: the episodes its last heartbeat
/// counted as sent, and how it ended.
#[derive(Debug, serde::Serialize)]
struct WorkerLog {
    slot: usize,
    incarnation: u32,
    episodes_sent: u64,
    /// The last heartbeat was its final one (it finished its work).
    finished: bool,
    exit: String,
    /// On another host, over Zenoh.
    remote: bool,
}

pub const FLEET_CSV_HEADER: &str = "seconds,episodes,episodes_per_s,updates,updates_per_s,queue_depth,mean_lag,dropped_stale,dropped_repeat,torn,workers_alive,restarts";

struct WorkerProc {
    /// None: a remote worker's slot (its process runs on another host).
    child: Option<Child>,
    incarnation: u32,
    started: Instant,
    last_beat: Instant,
    episodes: u64,
    finished: bool,
    exited: Option<ExitStatus>,
}

impl WorkerProc {
    fn log(&self, slot: usize) -> WorkerLog {
        WorkerLog {
            slot,
            incarnation: self.incarnation,
            episodes_sent: self.episodes,
            finished: self.finished,
            exit: match (&self.child, self.exited) {
                (_, Some(status)) => status.to_string(),
                (Some(_), None) => "running".into(),
                (None, None) if self.finished => "finished".into(),
                (None, None) => "dropped or never joined".into(),
            },
            remote: self.child.is_none(),
        }
    }
}

/// A child that dies with this process, its stdout discarded and its stderr to `log`.
fn spawn(program: &Path, args: &[String], log: &Path) -> anyhow::Result<Child> {
    let log_file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(log)
        .with_context(|| format!("opening {}", log.display()))?;
    let mut cmd = Command::new(program);
    cmd.args(args).stdout(Stdio::null()).stderr(log_file);
    // SAFETY: prctl is async-signal-safe; the closure touches no memory of the parent.
    unsafe {
        cmd.pre_exec(|| {
            libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGKILL);
            Ok(())
        });
    }
    cmd.spawn()
        .with_context(|| format!("starting {}", program.display()))
}

/// Takes in heartbeats: the learner's newest, and each current worker's liveness and count.
fn absorb(beats: Vec<Heartbeat>, last: &mut Heartbeat, workers: &mut [WorkerProc]) {
    for beat in beats {
        if beat.role == Role::Learner as u32 {
            *last = beat;
        } else if let Some(w) = workers.get_mut(beat.slot as usize)
            && w.incarnation == beat.incarnation
        {
            w.last_beat = Instant::now();
            w.episodes = beat.episodes;
            w.finished |= beat.finished == 1;
        }
    }
}

/// A word for `sh -c`, single-quoted.
fn quote(word: &str) -> String {
    format!("'{}'", word.replace('\'', r"'\''"))
}

fn signal(child: &Child, sig: i32) {
    // SAFETY: kill with a child's pid and a valid signal number.
    unsafe {
        libc::kill(child.id() as i32, sig);
    }
}

pub fn run_fleet(
    plan: &FleetPlan,
    hang_timeout: Duration,
    stop: &AtomicBool,
    total_episodes: u64,
) -> anyhow::Result<FleetOutcome> {
    let _span = tracing::info_span!("fleet", run = %plan.run_id, workers = plan.workers).entered();
    let (learner_bin, worker_bin) = (binary("learner", "learner")?, binary("worker", "worker")?);
    let cleaned = cleanup_dead_nodes();
    if cleaned > 0 {
        tracing::info!(cleaned, "removed what dead nodes of an earlier run left");
    }
    let plan_path = plan.write().context("writing the fleet plan")?;
    let names = ServiceNames::of(&plan.run_id);
    let node = FleetNode::without_signals(&format!("orchestrator-{}", std::process::id()))?;
    let beats = HeartbeatReceiver::new(&node, &names)?;
    let plan_arg = plan_path.display().to_string();
    let log = RunFolder::new(&plan.out).fleet_log();
    let mut learner = spawn(&learner_bin, &["--plan".into(), plan_arg.clone()], &log)?;
    // Remote workers this run starts itself: `PREFIX worker --connect ...` each (ssh, srun).
    let mut launched: Vec<Child> = match &plan.remote {
        Some(r) => r
            .launch
            .iter()
            .map(|prefix| {
                let command = format!(
                    "{prefix} {} --connect {} --secret-file {}",
                    quote(&worker_bin.to_string_lossy()),
                    quote(&r.listen),
                    quote(&r.secret_file.to_string_lossy())
                );
                spawn(
                    Path::new("/bin/sh"),
                    &["-c".into(), format!("exec {command}")],
                    &log,
                )
            })
            .collect::<anyhow::Result<_>>()?,
        None => Vec::new(),
    };
    let start_worker = |slot: usize, incarnation: u32| -> anyhow::Result<WorkerProc> {
        let child = spawn(
            &worker_bin,
            &[
                "--plan".into(),
                plan_arg.clone(),
                "--slot".into(),
                slot.to_string(),
                "--incarnation".into(),
                incarnation.to_string(),
            ],
            &log,
        )?;
        Ok(WorkerProc {
            child: Some(child),
            incarnation,
            started: Instant::now(),
            last_beat: Instant::now(),
            episodes: 0,
            finished: false,
            exited: None,
        })
    };
    let remote = plan
        .remote
        .as_ref()
        .map_or(plan.workers..plan.workers, |r| r.slot_range(plan.workers));
    let mut workers: Vec<WorkerProc> = (0..plan.workers)
        .map(|s| {
            if remote.contains(&s) {
                // Joins over Zenoh; watched by its heartbeats, which the learner passes on.
                Ok(WorkerProc {
                    child: None,
                    incarnation: 0,
                    started: Instant::now(),
                    last_beat: Instant::now(),
                    episodes: 0,
                    finished: false,
                    exited: None,
                })
            } else {
                start_worker(s, 0)
            }
        })
        .collect::<anyhow::Result<_>>()?;
    tracing::info!(
        learner = learner.id(),
        "started the learner and the workers"
    );
    let csv_path = RunFolder::new(&plan.out).fleet_csv();
    let mut csv = std::io::BufWriter::new(
        std::fs::File::create(&csv_path)
            .with_context(|| format!("creating {}", csv_path.display()))?,
    );
    writeln!(csv, "{FLEET_CSV_HEADER}")?;
    let bar = crate::progress::Progress::new("train", "episodes", total_episodes);
    let started = Instant::now();
    let mut last = Heartbeat::default();
    let mut restarts = 0u64;
    let mut last_row = Instant::now();
    let (mut row_episodes, mut row_updates) = (0u64, 0u64);
    let mut stopping: Option<Instant> = None;
    let mut logs: Vec<WorkerLog> = Vec::new();
    let status = loop {
        absorb(beats.drain(), &mut last, &mut workers);
        if let Some(status) = learner.try_wait()? {
            break status;
        }
        if stop.load(Ordering::Relaxed) && stopping.is_none() {
            stopping = Some(Instant::now());
            signal(&learner, libc::SIGINT);
            for child in workers.iter().filter_map(|w| w.child.as_ref()) {
                signal(child, libc::SIGINT);
            }
        }
        if let Some(t) = stopping {
            if t.elapsed() > Duration::from_secs(1) {
                let _ = learner.kill();
                break learner.wait()?;
            }
        } else {
            for (slot, w) in workers.iter_mut().enumerate() {
                let silent = !w.finished
                    && w.last_beat.elapsed() > hang_timeout
                    && w.started.elapsed() > hang_timeout;
                let Some(child) = w.child.as_mut() else {
                    if silent {
                        tracing::warn!(
                            slot,
                            "remote worker sent no heartbeat for {hang_timeout:?}: dropped, \
                             its tasks go to a local worker"
                        );
                        logs.push(w.log(slot));
                        *w = start_worker(slot, w.incarnation + 1)?;
                        restarts += 1;
                    }
                    continue;
                };
                if w.exited.is_none() {
                    w.exited = child.try_wait()?;
                }
                if w.exited.is_none() && silent {
                    tracing::warn!(
                        slot,
                        "worker sent no heartbeat for {hang_timeout:?}: killed"
                    );
                    let _ = child.kill();
                    w.exited = Some(child.wait()?);
                }
                if let Some(status) = w.exited
                    && !status.success()
                {
                    tracing::warn!(slot, %status, "worker exited: restarted");
                    // Its ports stay registered with the services until cleaned up.
                    cleanup_dead_nodes();
                    logs.push(w.log(slot));
                    *w = start_worker(slot, w.incarnation + 1)?;
                    restarts += 1;
                }
            }
        }
        bar.set(last.episodes.min(total_episodes));
        if last_row.elapsed() >= Duration::from_secs(1) {
            let dt = last_row.elapsed().as_secs_f64();
            let alive = workers.iter().filter(|w| w.exited.is_none()).count();
            let eps = (last.episodes - row_episodes.min(last.episodes)) as f64 / dt;
            let ups = (last.updates - row_updates.min(last.updates)) as f64 / dt;
            bar.set_message(format!(
                "{eps:.1} ep/s, {ups:.2} upd/s, queue {}, lag {:.2}, dropped {}, restarts {restarts}",
                last.queue_depth,
                last.mean_lag,
                last.dropped_stale + last.dropped_repeat
            ));
            writeln!(
                csv,
                "{:.3},{},{eps:.3},{},{ups:.4},{},{},{},{},{},{alive},{restarts}",
                started.elapsed().as_secs_f64(),
                last.episodes,
                last.updates,
                last.queue_depth,
                last.mean_lag,
                last.dropped_stale,
                last.dropped_repeat,
                last.torn
            )?;
            csv.flush()?;
            (row_episodes, row_updates) = (last.episodes, last.updates);
            last_row = Instant::now();
        }
        std::thread::sleep(Duration::from_millis(50));
    };
    // The learner is done: the workers got its last weights (finished) or a SIGINT.
    let deadline = Instant::now() + Duration::from_secs(2);
    for child in &mut launched {
        while child.try_wait()?.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        if child.try_wait()?.is_none() {
            let _ = child.kill();
        }
        let _ = child.wait();
    }
    for w in &mut workers {
        let Some(child) = w.child.as_mut() else {
            continue;
        };
        while child.try_wait()?.is_none() && Instant::now() < deadline {
            std::thread::sleep(Duration::from_millis(10));
        }
        if child.try_wait()?.is_none() {
            let _ = child.kill();
        }
        w.exited = Some(child.wait()?);
    }
    absorb(beats.drain(), &mut last, &mut workers);
    logs.extend(workers.iter().enumerate().map(|(slot, w)| w.log(slot)));
    logs.sort_by_key(|l| (l.slot, l.incarnation));
    std::fs::write(
        RunFolder::new(&plan.out).workers(),
        serde_json::to_string_pretty(&logs)?,
    )?;
    bar.finish();
    tracing::info!(%status, restarts, episodes = last.episodes, "the learner ended");
    drop(beats);
    drop(node);
    cleanup_dead_nodes();
    Ok(FleetOutcome {
        learner: status,
        restarts,
        stopped: stopping.is_some() || status.code() == Some(130),
        last,
    })
}
