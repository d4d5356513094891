//! The learner's end: joins answered, weights out, episodes and heartbeats in.

use std::collections::VecDeque;
use std::path::Path;
use std::time::{Duration, Instant};

use serde::{Deserialize, Serialize};
use uav_fleet::{Heartbeat, WeightsHeader};
use uav_plan::FleetPlan;
use zenoh::handlers::{FifoChannel, FifoChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::query::{Query, Queryable};
use zenoh::sample::Sample;
use zenoh::{Session, Wait as _};

use crate::wire::{Decoded, decode_episode, decode_heartbeat, encode_weights};
use crate::{RecordPool, RemoteError, Result, Secret, keys, session};

/// The answer to a join: the run's plan and the slot to play, or why not.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub enum Join {
    Accepted {
        plan: Box<FleetPlan>,
        slot: u32,
        incarnation: u32,
    },
    Refused(String),
}

/// How often the newest weights are put again, for a worker that missed them.
const REPUT: Duration = Duration::from_secs(1);

/// The fewest episodes Zenoh may queue for the learner between two of its looks.
///
/// Zenoh's default subscriber queue holds 256 samples; when it is full, Zenoh's receiving
/// task blocks until the learner drains it, and the sender's TCP stream with it. The learner
/// looks once a tick (1 ms), and 10x3 episodes cross the veth pair of `bench transport
/// --namespaces` at about 250 a millisecond. With 256 the wire carried 0.63 GB/s at 10x3
/// and a remote episode cost the learner 2.2x a local one; with 1024 to 8192, 1.5 GB/s and
/// 0.9-1.9x (medians of three rounds, `results/bench/README.md`).
pub const MIN_EPISODE_QUEUE: usize = 1024;

/// How many episodes the learner's subscription queues: every episode that may be
/// outstanding at once (`outstanding`, the plan's window and replays), so no burst of a
/// run's own episodes ever blocks Zenoh, and at least [`MIN_EPISODE_QUEUE`]. Its memory is
/// bounded: that many messages of at most the run's largest record each.
pub fn episode_queue_len(outstanding: usize) -> usize {
    outstanding.max(MIN_EPISODE_QUEUE)
}

/// The queue the learner subscribes to episodes with ([`episode_queue_len`]).
pub fn episode_queue(outstanding: usize) -> FifoChannel {
    FifoChannel::new(episode_queue_len(outstanding))
}

pub struct RemoteHub {
    _session: Session,
    joins: Queryable<FifoChannelHandler<Query>>,
    episodes: Subscriber<FifoChannelHandler<Sample>>,
    heartbeats: Subscriber<FifoChannelHandler<Sample>>,
    weights: Publisher<'static>,
    plan: FleetPlan,
    /// The buffers episodes are decoded into, as many kept as the learner may hold.
    pool: RecordPool,
    /// The words of the run's largest record: no episode's shape may hold more.
    max_words: usize,
    /// The remote slots no worker has joined yet.
    free: VecDeque<u32>,
    latest: Option<Vec<u8>>,
    last_put: Instant,
    /// Workers that joined, joins refused (no free slot), messages that did not decode.
    pub joined: u64,
    pub refused: u64,
    pub malformed: u64,
}

impl RemoteHub {
    /// Listens on `endpoint` for the remote slots `slots` of `plan`, admitting the
    /// sessions that hold `secret` (its dictionary at `dictionary`).
    pub fn listen(
        endpoint: &str,
        secret: &Secret,
        dictionary: &Path,
        plan: FleetPlan,
        slots: impl IntoIterator<Item = u32>,
    ) -> Result<RemoteHub> {
        let session = session::listen(endpoint, secret, dictionary)?;
        let z = |what: &str| {
            let what = what.to_string();
            move |e: zenoh::Error| RemoteError::zenoh(what, e)
        };
        let joins = session
            .declare_queryable(keys::JOIN)
            .wait()
            .map_err(z("declaring the join queryable"))?;
        let episodes = session
            .declare_subscriber(keys::EPISODES)
            .with(episode_queue(plan.outstanding_tasks()))
            .wait()
            .map_err(z("subscribing to episodes"))?;
        let heartbeats = session
            .declare_subscriber(keys::HEARTBEATS)
            .wait()
            .map_err(z("subscribing to heartbeats"))?;
        let weights = session
            .declare_publisher(keys::WEIGHTS)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(z("declaring the weights publisher"))?;
        Ok(RemoteHub {
            _session: session,
            joins,
            episodes,
            heartbeats,
            weights,
            pool: RecordPool::new(plan.outstanding_tasks()),
            max_words: plan.max_record_words(),
            plan,
            free: slots.into_iter().collect(),
            latest: None,
            last_put: Instant::now(),
            joined: 0,
            refused: 0,
            malformed: 0,
        })
    }

    /// Puts a new weight version out to the remote workers.
    pub fn publish_weights(&mut self, header: &WeightsHeader, weights: &[f32]) -> Result<()> {
        let bytes = encode_weights(header, weights);
        self.put_weights(&bytes)?;
        self.latest = Some(bytes);
        Ok(())
    }

    fn put_weights(&mut self, bytes: &[u8]) -> Result<()> {
        self.last_put = Instant::now();
        self.weights
            .put(bytes.to_vec())
            .wait()
            .map_err(|e| RemoteError::zenoh("putting weights", e))
    }

    /// Answers the joins waiting, and puts the newest weights again when a worker joined
    /// or a second has passed.
    pub fn serve(&mut self) -> Result<()> {
        let mut joined = false;
        while let Ok(Some(query)) = self.joins.try_recv() {
            let answer = match self.free.pop_front() {
                Some(slot) => {
                    self.joined += 1;
                    joined = true;
                    Join::Accepted {
                        plan: Box::new(self.plan.clone()),
                        slot,
                        incarnation: 0,
                    }
                }
                None => {
                    self.refused += 1;
                    Join::Refused("every remote slot of the run is taken".into())
                }
            };
            let text = serde_json::to_string(&answer).expect("a join answer");
            query
                .reply(keys::JOIN, text)
                .wait()
                .map_err(|e| RemoteError::zenoh("answering a join", e))?;
        }
        if (joined || self.last_put.elapsed() >= REPUT)
            && let Some(bytes) = self.latest.take()
        {
            let sent = self.put_weights(&bytes);
            self.latest = Some(bytes);
            sent?;
        }
        Ok(())
    }

    /// The episodes that arrived, decoded and checked (`wire::decode_episode`); a
    /// malformed one is counted here and returned as its error.
    pub fn episodes(&mut self) -> Vec<Decoded> {
        let mut out = Vec::new();
        while let Ok(Some(sample)) = self.episodes.try_recv() {
            let bytes = sample.payload().to_bytes();
            let decoded = decode_episode(&bytes, self.max_words, &self.pool);
            self.malformed += decoded.is_err() as u64;
            out.push(decoded);
        }
        out
    }

    /// The heartbeats that arrived (malformed ones counted and dropped).
    pub fn heartbeats(&mut self) -> Vec<Heartbeat> {
        let mut out = Vec::new();
        while let Ok(Some(sample)) = self.heartbeats.try_recv() {
            match decode_heartbeat(&sample.payload().to_bytes()) {
                Ok(beat) => out.push(beat),
                Err(_) => self.malformed += 1,
            }
        }
        out
    }

    /// Counts a message that decoded but does not fit the run (its task or shape).
    pub fn count_malformed(&mut self) {
        self.malformed += 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_episode_queue_holds_every_outstanding_episode_and_never_less_than_its_floor() {
        assert_eq!(episode_queue_len(0), MIN_EPISODE_QUEUE);
        assert_eq!(episode_queue_len(64), MIN_EPISODE_QUEUE);
        assert_eq!(episode_queue_len(5000), 5000);
    }
}
