//! `worker`: a rollout process of the fleet.
//!
//! Plays the chunks of tasks of its slot (chunk k belongs to slot k % workers, see
//! `uav_plan::task`) with the newest weights the learner published: the simulator and
//! the policy (CPU, one libtorch thread, no gradient) play a chunk's tasks together and
//! write each step straight into the tasks' loaned shared-memory samples, which are sent
//! when the chunk is done. A chunk is started only inside the window the newest weights
//! open, which bounds the policy lag; outside it the worker waits for newer weights.
//! Heartbeats go out every 200 ms, also during a long chunk. Ends when the learner says
//! training is over, or on SIGINT / SIGTERM.
//!
//! Started by `orchestrator train CONFIG --workers N`; on another host, by hand (or by
//! `srun`): `worker --connect tcp/HOST:PORT --secret-file FILE` joins a learner started
//! with `orchestrator train CONFIG --listen tcp/HOST:PORT` and plays the slot it is given.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use clap::Parser;
use tch::Device;
use uav_fleet::{FleetNode, Heartbeat, Role, WeightsHeader};
use uav_model::sim::RecordShape;
use uav_plan::{FleetPlan, TaskWindow, chunk_tasks};
use uav_policy::Policy;
use uav_policy::rollout::{chunk_of, play_chunk_into};
use uav_remote::{RemoteLink, Secret};

mod transport;
use transport::{BeatSink, IDLE, Transport};

#[derive(Parser)]
#[command(name = "worker", version, about = "A rollout process of the fleet")]
struct Args {
    /// The run's plan, written by the orchestrator (a local worker).
    #[arg(long, required_unless_present = "connect", conflicts_with = "connect")]
    plan: Option<PathBuf>,
    /// Which tasks to play: those with index % workers == slot.
    #[arg(long, default_value_t = 0)]
    slot: u32,
    /// Counts this slot's restarts; names the worker's episodes with its slot.
    #[arg(long, default_value_t = 0)]
    incarnation: u32,
    /// Join a learner on another host over Zenoh (`orchestrator train --listen`), e.g.
    /// tcp/10.0.0.1:7447: the plan and the slot come from it.
    #[arg(long, value_name = "ENDPOINT", requires = "secret_file")]
    connect: Option<String>,
    /// The run's secret (the learner's `OUT/remote.secret`, copied here).
    #[arg(long, value_name = "FILE")]
    secret_file: Option<PathBuf>,
    /// How long to keep trying to join, s.
    #[arg(long, default_value_t = 60.0)]
    join_timeout: f64,
}

fn main() -> ExitCode {
    uav_policy::allocator::keep_freed_memory();
    uav_policy::denormal::flush_denormals();
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("worker: {e:#}");
            ExitCode::FAILURE
        }
    }
}

/// Heartbeats every 200 ms.
struct Beats {
    sink: BeatSink,
    last: Instant,
    template: Heartbeat,
}

impl Beats {
    fn maybe(&mut self, sent: u64, version: u64) {
        if self.last.elapsed() >= Duration::from_millis(200) {
            self.now(sent, version, false);
        }
    }

    fn now(&mut self, sent: u64, version: u64, finished: bool) {
        self.sink.send(Heartbeat {
            episodes: sent,
            weight_version: version,
            finished: finished as u32,
            ..self.template
        });
        self.last = Instant::now();
    }
}

fn run() -> anyhow::Result<ExitCode> {
    let args = Args::parse();
    tch::set_num_threads(1);
    let (plan, slot, incarnation, node, (mut transport, sink)) = match &args.connect {
        Some(endpoint) => {
            let secret_file = args.secret_file.as_ref().expect("clap requires it");
            let secret = Secret::read(secret_file)?;
            let link = RemoteLink::connect(
                endpoint,
                &secret,
                Duration::from_secs_f64(args.join_timeout.max(0.0)),
            )?;
            let joined = link.joined.clone();
            eprintln!(
                "worker: joined {endpoint} as slot {} (run {})",
                joined.slot, joined.plan.run_id
            );
            let node = FleetNode::new(&format!("remote-worker-{}", std::process::id()))?;
            let transport = Transport::remote(link)?;
            (
                joined.plan,
                joined.slot,
                joined.incarnation,
                node,
                transport,
            )
        }
        None => {
            let path = args.plan.as_ref().expect("clap requires it");
            let plan = FleetPlan::read(path).map_err(anyhow::Error::msg)?;
            let node = FleetNode::new(&format!("worker-{}-{}", args.slot, args.incarnation))?;
            let transport = Transport::local(&node, &plan, args.slot, args.incarnation)?;
            (plan, args.slot, args.incarnation, node, transport)
        }
    };
    let mut beats = Beats {
        sink,
        last: Instant::now() - Duration::from_secs(1),
        template: Heartbeat {
            role: Role::Worker as u32,
            slot,
            incarnation,
            ..Heartbeat::default()
        },
    };
    let mut policy = Policy::new(plan.network, Device::Cpu);
    policy.set_precision(Policy::play_precision(plan.train.precision))?;
    let mut current: Option<WeightsHeader> = None;
    let slots = plan.workers.max(1) as u64;
    let mut next = slot as u64;
    loop {
        if !node.tick(Duration::ZERO) {
            return Ok(ExitCode::from(130));
        }
        if let Some(h) = transport.load_newest(&mut policy, slot)? {
            current = Some(h);
        }
        let version = current.map_or(0, |h| h.version);
        beats.maybe(transport.sent(), version);
        let Some(h) = current else {
            node.tick(IDLE);
            continue;
        };
        if h.finished == 1 {
            break;
        }
        let window = TaskWindow {
            first_needed: h.first_needed_task,
            end: h.window_end_task,
        };
        let Some(chunk) = plan
            .chunk_window(window)
            .next_for_slot(next, slot as u64, slots)
        else {
            node.tick(IDLE);
            continue;
        };
        next = chunk;
        let range = chunk_tasks(&plan.train, chunk);
        let tasks = chunk_of(&plan.train, range.start..range.end.min(h.total_tasks));
        let shapes: Vec<(RecordShape, u64)> = tasks
            .iter()
            .map(|(task, s)| (RecordShape::of(s, task.rollouts), task.index))
            .collect();
        let sent = transport.sent();
        transport.send_chunk(&shapes, h.version, |records| {
            play_chunk_into(&policy, &plan.train, &tasks, records, &mut || {
                beats.maybe(sent, version)
            })
        })?;
        next += slots;
    }
    beats.now(transport.sent(), current.map_or(0, |h| h.version), true);
    Ok(ExitCode::SUCCESS)
}
