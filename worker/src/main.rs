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
//! Started by `orchestrator train CONFIG --workers N`.

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::{Duration, Instant};

use anyhow::Context;
use clap::Parser;
use tch::Device;
use uav_fleet::{
    EpisodeQueue, EpisodeSender, FleetNode, Heartbeat, HeartbeatSender, Role, ServiceNames,
    WeightsHeader, WeightsReceiver,
};
use uav_model::sim::RecordShape;
use uav_plan::{FleetPlan, TaskWindow, chunk_tasks};
use uav_policy::Policy;
use uav_policy::rollout::{chunk_of, play_chunk_into};

#[derive(Parser)]
#[command(name = "worker", version, about = "A rollout process of the fleet")]
struct Args {
    /// The run's plan, written by the orchestrator.
    #[arg(long)]
    plan: PathBuf,
    /// Which tasks to play: those with index % workers == slot.
    #[arg(long)]
    slot: u32,
    /// Counts this slot's restarts; names the worker's episodes with its slot.
    #[arg(long, default_value_t = 0)]
    incarnation: u32,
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

struct Beats {
    sender: HeartbeatSender,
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
        let _ = self.sender.send(Heartbeat {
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
    let plan = FleetPlan::read(&args.plan).map_err(anyhow::Error::msg)?;
    tch::set_num_threads(1);
    let names = ServiceNames::of(&plan.run_id);
    let node = FleetNode::new(&format!("worker-{}-{}", args.slot, args.incarnation))?;
    let queue = EpisodeQueue::of(&plan);
    let mut sender = EpisodeSender::new(&node, &names, queue, args.slot, args.incarnation)
        .context("opening the episode service")?;
    let weights = WeightsReceiver::new(&node, &names).context("opening the weights service")?;
    let mut beats = Beats {
        sender: HeartbeatSender::new(&node, &names)?,
        last: Instant::now() - Duration::from_secs(1),
        template: Heartbeat {
            role: Role::Worker as u32,
            slot: args.slot,
            incarnation: args.incarnation,
            ..Heartbeat::default()
        },
    };
    let mut policy = Policy::new(plan.network, Device::Cpu);
    policy.set_precision(Policy::play_precision(plan.train.precision))?;
    let mut current: Option<WeightsHeader> = None;
    let slots = plan.workers.max(1) as u64;
    let slot = args.slot as u64;
    let mut next = slot;
    loop {
        if !node.tick(Duration::ZERO) {
            return Ok(ExitCode::from(130));
        }
        if let Some(w) = weights.latest()? {
            if w.is_intact() {
                policy.load_flat_weights(w.weights())?;
                current = Some(*w.header());
            } else {
                eprintln!(
                    "worker {}: weights failed their checksum; waiting for the next",
                    args.slot
                );
            }
        }
        let version = current.map_or(0, |h| h.version);
        beats.maybe(sender.sent(), version);
        let Some(h) = current else {
            node.tick(Duration::from_millis(1));
            continue;
        };
        if h.finished == 1 {
            break;
        }
        let window = TaskWindow {
            first_needed: h.first_needed_task,
            end: h.window_end_task,
        };
        let Some(chunk) = plan.chunk_window(window).next_for_slot(next, slot, slots) else {
            node.tick(Duration::from_millis(1));
            continue;
        };
        next = chunk;
        let range = chunk_tasks(&plan.train, chunk);
        let tasks = chunk_of(&plan.train, range.start..range.end.min(h.total_tasks));
        let shapes: Vec<(RecordShape, u64)> = tasks
            .iter()
            .map(|(task, s)| (RecordShape::of(s, task.rollouts), task.index))
            .collect();
        let sent = sender.sent();
        sender.send_chunk(&shapes, h.version, |records| {
            play_chunk_into(&policy, &plan.train, &tasks, records, &mut || {
                beats.maybe(sent, version)
            })
        })?;
        next += slots;
    }
    beats.now(sender.sent(), current.map_or(0, |h| h.version), true);
    Ok(ExitCode::SUCCESS)
}
