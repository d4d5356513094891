//! Where a worker's weights come from and its episodes and heartbeats go: the local
//! fleet's iceoryx2 services, or a learner on another host over Zenoh (`--connect`).

use std::time::Duration;

use anyhow::Context;
use uav_fleet::{
    EpisodeHeader, EpisodeQueue, EpisodeSender, FleetNode, Heartbeat, HeartbeatSender,
    ServiceNames, WeightsHeader, WeightsReceiver,
};
use uav_model::sim::{RecordMut, RecordShape};
use uav_plan::FleetPlan;
use uav_policy::Policy;
use uav_remote::{RemoteBeats, RemoteLink};

pub enum Transport {
    Local {
        sender: EpisodeSender,
        weights: WeightsReceiver,
    },
    Remote {
        link: Box<RemoteLink>,
        worker: u32,
        incarnation: u32,
        seq: u64,
    },
}

impl Transport {
    /// The local fleet's services of `plan`, and where the heartbeats go.
    pub fn local(
        node: &FleetNode,
        plan: &FleetPlan,
        slot: u32,
        incarnation: u32,
    ) -> anyhow::Result<(Transport, BeatSink)> {
        let names = ServiceNames::of(&plan.run_id);
        let queue = EpisodeQueue::of(plan);
        let transport = Transport::Local {
            sender: EpisodeSender::new(node, &names, queue, slot, incarnation)
                .context("opening the episode service")?,
            weights: WeightsReceiver::new(node, &names).context("opening the weights service")?,
        };
        Ok((
            transport,
            BeatSink::Local(HeartbeatSender::new(node, &names)?),
        ))
    }

    /// A joined remote link, and where the heartbeats go.
    pub fn remote(link: RemoteLink) -> anyhow::Result<(Transport, BeatSink)> {
        let beats = BeatSink::Remote(link.beats()?);
        let (worker, incarnation) = (link.joined.slot, link.joined.incarnation);
        let transport = Transport::Remote {
            link: Box::new(link),
            worker,
            incarnation,
            seq: 0,
        };
        Ok((transport, beats))
    }

    /// Episodes sent so far.
    pub fn sent(&self) -> u64 {
        match self {
            Transport::Local { sender, .. } => sender.sent(),
            Transport::Remote { seq, .. } => *seq,
        }
    }

    /// Loads the newest intact weights into `policy`, if new ones came; their header.
    pub fn load_newest(
        &mut self,
        policy: &mut Policy,
        slot: u32,
    ) -> anyhow::Result<Option<WeightsHeader>> {
        match self {
            Transport::Local { weights, .. } => {
                let Some(w) = weights.latest()? else {
                    return Ok(None);
                };
                if !w.is_intact() {
                    eprintln!("worker {slot}: weights failed their checksum; waiting for the next");
                    return Ok(None);
                }
                policy.load_flat_weights(w.weights())?;
                Ok(Some(*w.header()))
            }
            Transport::Remote { link, .. } => {
                let Some((header, floats)) = link.latest_weights() else {
                    return Ok(None);
                };
                policy.load_flat_weights(&floats)?;
                Ok(Some(header))
            }
        }
    }

    /// Plays a chunk: `fill` writes the tasks' records, which then go out in order.
    pub fn send_chunk(
        &mut self,
        tasks: &[(RecordShape, u64)],
        weight_version: u64,
        fill: impl for<'a> FnOnce(Vec<RecordMut<'a>>) -> Vec<usize>,
    ) -> anyhow::Result<()> {
        match self {
            Transport::Local { sender, .. } => {
                sender.send_chunk(tasks, weight_version, fill)?;
            }
            Transport::Remote {
                link,
                worker,
                incarnation,
                seq,
            } => {
                let mut buffers: Vec<Vec<u64>> = tasks
                    .iter()
                    .map(|(shape, _)| vec![0; shape.words()])
                    .collect();
                let records = buffers
                    .iter_mut()
                    .zip(tasks)
                    .map(|(b, (shape, _))| RecordMut::new(*shape, b))
                    .collect();
                let steps = fill(records);
                for ((buffer, &(shape, task)), steps) in buffers.iter().zip(tasks).zip(steps) {
                    // The checksum is set as the episode is encoded.
                    let header = EpisodeHeader::of(
                        (*worker, *incarnation, *seq),
                        task,
                        weight_version,
                        shape,
                        steps,
                    );
                    link.send_episode(&header, buffer)?;
                    *seq += 1;
                }
            }
        }
        Ok(())
    }
}

/// Where a worker's heartbeats go: the local heartbeat service, or the remote learner.
pub enum BeatSink {
    Local(HeartbeatSender),
    Remote(RemoteBeats),
}

impl BeatSink {
    pub fn send(&self, beat: Heartbeat) {
        let _ = match self {
            BeatSink::Local(sender) => sender.send(beat).map_err(|e| e.to_string()),
            BeatSink::Remote(beats) => beats
                .send(&Heartbeat {
                    time_ms: Heartbeat::now_ms(),
                    pid: std::process::id(),
                    ..beat
                })
                .map_err(|e| e.to_string()),
        };
    }
}

/// How long a worker waits between looks at its weights.
pub const IDLE: Duration = Duration::from_millis(1);
