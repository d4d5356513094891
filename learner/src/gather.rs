//! The learner's side of the fleet: episodes in, weights out.
//!
//! Update u learns from tasks u*G .. u*G + G - 1. Episodes arrive in any order from any
//! worker; each is checked (checksum, sequence number of its worker incarnation, task,
//! policy lag) and held, borrowed in shared memory, until its update's tasks are all there.
//! After every update the new weights go out with the window of tasks they open: tasks up
//! to (u + 1 + max_policy_lag) * G, so no episode is played from weights more than
//! `max_policy_lag` updates old.

use std::collections::{BTreeMap, HashMap};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use serde::Serialize;
use uav_fleet::{
    EpisodeQueue, EpisodeReceiver, FleetNode, Heartbeat, HeartbeatSender, ReceivedEpisode, Role,
    ServiceNames, WeightsHeader, WeightsSender,
};
use uav_model::sim::Record;
use uav_plan::FleetPlan;
use uav_policy::learn::UpdateStats;
use uav_policy::train::{HoldsRecord, Rollouts};
use uav_policy::{Policy, PolicyError};

/// A held episode.
pub struct Held(ReceivedEpisode);

impl HoldsRecord for Held {
    fn record(&self) -> Record<'_> {
        self.0.record()
    }
}

/// What the learner saw of one worker incarnation.
#[derive(Debug, Clone, Default, Serialize)]
pub struct IncarnationLog {
    pub worker: u32,
    pub incarnation: u32,
    pub received: u64,
    pub first_seq: u64,
    /// The highest sequence number seen.
    pub last_seq: u64,
    /// Sequence numbers skipped or seen again (a gap or a repeat).
    pub gaps: u64,
    pub repeats: u64,
}

/// Counters of the whole run, written to `OUT/learner-summary.json` at the end.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Summary {
    pub received: u64,
    pub learned: u64,
    pub dropped_stale: u64,
    pub dropped_repeat: u64,
    pub torn: u64,
    pub updates: u64,
    pub incarnations: Vec<IncarnationLog>,
}

pub struct FleetRollouts {
    node: FleetNode,
    episodes: EpisodeReceiver,
    weights: WeightsSender,
    beats: HeartbeatSender,
    plan: FleetPlan,
    total_tasks: u64,
    /// The update in progress (= weight version published).
    version: u64,
    held: BTreeMap<u64, ReceivedEpisode>,
    logs: HashMap<(u32, u32), IncarnationLog>,
    summary: Summary,
    last_lag: f64,
    last_beat: Instant,
}

impl FleetRollouts {
    pub fn new(plan: FleetPlan, n_floats: usize, total_tasks: u64) -> anyhow::Result<Self> {
        let names = ServiceNames::of(&plan.run_id);
        let node = FleetNode::new("learner")?;
        let queue = EpisodeQueue::of(&plan);
        Ok(FleetRollouts {
            episodes: EpisodeReceiver::new(&node, &names, queue)?,
            weights: WeightsSender::new(&node, &names, n_floats)?,
            beats: HeartbeatSender::new(&node, &names)?,
            node,
            plan,
            total_tasks,
            version: 0,
            held: BTreeMap::new(),
            logs: HashMap::new(),
            summary: Summary::default(),
            last_lag: 0.0,
            last_beat: Instant::now() - Duration::from_secs(1),
        })
    }

    /// Publishes the weights of version `updates` and the window of tasks they open.
    pub fn publish(&mut self, policy: &Policy, updates: u64, finished: bool) -> anyhow::Result<()> {
        self.version = updates;
        let window = self.plan.window(updates, self.total_tasks);
        let header = WeightsHeader {
            version: updates,
            first_needed_task: window.first_needed,
            window_end_task: window.end,
            total_tasks: self.total_tasks,
            finished: finished as u64,
            ..WeightsHeader::default()
        };
        self.weights.send(header, &policy.flat_weights())?;
        Ok(())
    }

    pub fn beat(&mut self, finished: bool) {
        let beat = Heartbeat {
            role: Role::Learner as u32,
            episodes: self.summary.learned,
            updates: self.summary.updates,
            weight_version: self.version,
            queue_depth: self.held.len() as u64,
            dropped_stale: self.summary.dropped_stale,
            dropped_repeat: self.summary.dropped_repeat,
            torn: self.summary.torn,
            mean_lag: self.last_lag,
            finished: finished as u32,
            ..Heartbeat::default()
        };
        let _ = self.beats.send(beat);
        self.last_beat = Instant::now();
    }

    pub fn summary(&self) -> Summary {
        let mut s = self.summary.clone();
        s.incarnations = self.logs.values().cloned().collect();
        s.incarnations.sort_by_key(|l| (l.worker, l.incarnation));
        s
    }

    /// Takes in one received episode: checks it and holds it, or counts why not.
    fn take(&mut self, ep: ReceivedEpisode, first: u64) {
        self.summary.received += 1;
        if !ep.is_intact() {
            self.summary.torn += 1;
            return;
        }
        let h = *ep.header();
        let log = self
            .logs
            .entry((h.worker, h.incarnation))
            .or_insert(IncarnationLog {
                worker: h.worker,
                incarnation: h.incarnation,
                first_seq: h.seq,
                last_seq: h.seq,
                ..IncarnationLog::default()
            });
        let expected = if log.received == 0 {
            h.seq
        } else {
            log.last_seq + 1
        };
        log.received += 1;
        if h.seq < expected {
            log.repeats += 1;
        } else {
            log.gaps += h.seq - expected;
            log.last_seq = h.seq;
        }
        let current = first / self.plan.tasks_per_update() as u64;
        if h.task < first || self.held.contains_key(&h.task) {
            // A restarted worker replays its slot's tasks from the update in progress.
            self.summary.dropped_repeat += 1;
        } else if self.plan.is_stale(h.weight_version, current) {
            self.summary.dropped_stale += 1;
        } else {
            self.held.insert(h.task, ep);
        }
    }
}

impl Rollouts for FleetRollouts {
    type Held = Held;

    fn gather(
        &mut self,
        _policy: &Policy,
        first: u64,
        count: usize,
        stop: &AtomicBool,
    ) -> Result<Option<Vec<Held>>, PolicyError> {
        let fleet = |e: uav_fleet::FleetError| PolicyError::Source(e.to_string());
        let last = first + count as u64;
        loop {
            while let Some(ep) = self.episodes.receive().map_err(fleet)? {
                self.take(ep, first);
            }
            if (first..last).all(|k| self.held.contains_key(&k)) {
                let held: Vec<Held> = (first..last)
                    .map(|k| Held(self.held.remove(&k).expect("checked")))
                    .collect();
                let lag: u64 = held
                    .iter()
                    .map(|h| self.version - h.0.header().weight_version.min(self.version))
                    .sum();
                self.last_lag = lag as f64 / count.max(1) as f64;
                self.summary.learned += held
                    .iter()
                    .map(|h| h.0.header().rollouts as u64)
                    .sum::<u64>();
                return Ok(Some(held));
            }
            if self.last_beat.elapsed() >= Duration::from_millis(200) {
                self.beat(false);
            }
            // Late subscribers (restarted workers) get the newest weights from here.
            self.weights.update_connections().map_err(fleet)?;
            if !self.node.tick(Duration::from_millis(1)) {
                stop.store(true, Ordering::Relaxed);
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
        }
    }

    fn updated(
        &mut self,
        policy: &Policy,
        updates: u64,
        _stats: &UpdateStats,
    ) -> Result<(), PolicyError> {
        self.summary.updates = updates;
        self.publish(policy, updates, false)
            .map_err(|e| PolicyError::Source(e.to_string()))?;
        self.beat(false);
        Ok(())
    }
}
