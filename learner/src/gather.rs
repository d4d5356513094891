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

use anyhow::Context as _;
use serde::Serialize;
use uav_fleet::{
    EpisodeHeader, EpisodeQueue, EpisodeReceiver, FleetNode, Heartbeat, HeartbeatSender,
    ReceivedEpisode, Role, ServiceNames, WeightsHeader, WeightsSender,
};
use uav_model::sim::{Record, RecordShape};
use uav_plan::{FleetPlan, RunFolder};
use uav_policy::learn::UpdateStats;
use uav_policy::rollout::chunk_of;
use uav_policy::train::{HoldsRecord, Rollouts};
use uav_policy::{Policy, PolicyError};
use uav_remote::{PooledWords, RemoteHub, Secret};

/// An episode from a local worker (borrowed in shared memory) or a remote one (its
/// compact words copied out of its Zenoh message, already checked).
pub enum Episode {
    Local(ReceivedEpisode),
    Remote(EpisodeHeader, PooledWords),
}

impl Episode {
    fn header(&self) -> &EpisodeHeader {
        match self {
            Episode::Local(ep) => ep.header(),
            Episode::Remote(h, _) => h,
        }
    }

    fn is_intact(&self) -> bool {
        match self {
            Episode::Local(ep) => ep.is_intact(),
            Episode::Remote(..) => true,
        }
    }
}

/// A held episode.
pub struct Held(Episode);

impl HoldsRecord for Held {
    fn record(&self) -> Record<'_> {
        match &self.0 {
            Episode::Local(ep) => ep.record(),
            // Checked once, as it arrived (`uav_remote::wire::decode_episode`).
            Episode::Remote(h, words) => {
                Record::from_checked_compact(h.shape(), h.steps as usize, words)
            }
        }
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
    /// Remote workers (`--listen`): joined, joins refused (no free slot), sessions refused
    /// for a wrong secret, and messages dropped as malformed (not decoding, or a task or
    /// shape that does not fit the run).
    pub remote_joined: u64,
    pub remote_joins_refused: u64,
    pub remote_auth_refused: u64,
    pub malformed: u64,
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
    held: BTreeMap<u64, Episode>,
    remote: Option<RemoteHub>,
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
        let remote = match &plan.remote {
            None => None,
            Some(r) => {
                let secret = Secret::read(&r.secret_file)?;
                let users = RunFolder::new(&plan.out).remote_users();
                secret.write_dictionary(&users)?;
                let slots = r.slot_range(plan.workers).map(|s| s as u32);
                let hub = RemoteHub::listen(&r.listen, &secret, &users, plan.clone(), slots)
                    .with_context(|| format!("listening for remote workers on {}", r.listen))?;
                tracing::info!(endpoint = %r.listen, slots = r.slots, "listening for remote workers");
                Some(hub)
            }
        };
        Ok(FleetRollouts {
            remote,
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
        let weights = policy.flat_weights();
        self.weights.send(header, &weights)?;
        if let Some(hub) = &mut self.remote {
            hub.publish_weights(&header, &weights)?;
        }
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
        if let Some(hub) = &self.remote {
            (s.remote_joined, s.remote_joins_refused, s.malformed) =
                (hub.joined, hub.refused, hub.malformed);
            s.remote_auth_refused = crate::refusals::refused();
        }
        s.incarnations = self.logs.values().cloned().collect();
        s.incarnations.sort_by_key(|l| (l.worker, l.incarnation));
        s
    }

    /// Serves the remote workers: answers joins, passes their heartbeats on to the
    /// orchestrator, and takes in their episodes. One whose task lies outside the run or
    /// its window, or whose shape is not its task's, is malformed: counted and dropped.
    fn serve_remote(&mut self, first: u64) -> anyhow::Result<()> {
        let Some(hub) = &mut self.remote else {
            return Ok(());
        };
        hub.serve()?;
        for beat in hub.heartbeats() {
            let _ = self.beats.send(beat);
        }
        let window = self.plan.window(self.version, self.total_tasks);
        let mut fitting = Vec::new();
        for decoded in hub.episodes() {
            let Ok((h, words)) = decoded else {
                continue;
            };
            let fits = h.task < self.total_tasks.min(window.end)
                && (h.worker as usize) < self.plan.workers
                && expected_shape(&self.plan, h.task) == Some(h.shape());
            if fits {
                fitting.push(Episode::Remote(h, words));
            } else {
                hub.count_malformed();
            }
        }
        for ep in fitting {
            self.take(ep, first);
        }
        Ok(())
    }

    /// Takes in one received episode: checks it and holds it, or counts why not.
    fn take(&mut self, ep: Episode, first: u64) {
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

/// The record shape of task `task` of the run.
fn expected_shape(plan: &FleetPlan, task: u64) -> Option<RecordShape> {
    chunk_of(&plan.train, task..task + 1)
        .first()
        .map(|(t, s)| RecordShape::of(s, t.rollouts))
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
                self.take(Episode::Local(ep), first);
            }
            self.serve_remote(first)
                .map_err(|e| PolicyError::Source(format!("{e:#}")))?;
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
