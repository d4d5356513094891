//! A remote worker's end: join, then weights in, episodes and heartbeats out.

use std::time::{Duration, Instant};

use uav_fleet::{EpisodeHeader, Heartbeat, WeightsHeader};
use uav_plan::FleetPlan;
use zenoh::handlers::{RingChannel, RingChannelHandler};
use zenoh::pubsub::{Publisher, Subscriber};
use zenoh::qos::CongestionControl;
use zenoh::sample::Sample;
use zenoh::{Session, Wait as _};

use crate::hub::Join;
use crate::wire::{decode_weights, encode_episode, encode_heartbeat};
use crate::{RemoteError, Result, Secret, keys, session};

/// What a join gave: the run's plan and the slot this worker plays.
#[derive(Debug, Clone)]
pub struct Joined {
    pub plan: FleetPlan,
    pub slot: u32,
    pub incarnation: u32,
}

pub struct RemoteLink {
    session: Session,
    weights: Subscriber<RingChannelHandler<Sample>>,
    episodes: Publisher<'static>,
    pub joined: Joined,
    /// Weight messages that did not decode.
    pub malformed_weights: u64,
}

impl RemoteLink {
    /// Connects to the learner at `endpoint` with the run's secret and joins the run,
    /// trying again for up to `patience` while the learner is not there yet.
    pub fn connect(endpoint: &str, secret: &Secret, patience: Duration) -> Result<RemoteLink> {
        let started = Instant::now();
        let session = loop {
            match session::connect(endpoint, secret) {
                Ok(s) => break s,
                Err(e) if started.elapsed() >= patience => return Err(e),
                Err(_) => std::thread::sleep(Duration::from_millis(250)),
            }
        };
        let z = |what: &'static str| move |e: zenoh::Error| RemoteError::zenoh(what, e);
        // Subscribed before joining: the learner puts its newest weights once it answers.
        let weights = session
            .declare_subscriber(keys::WEIGHTS)
            .with(RingChannel::new(1))
            .wait()
            .map_err(z("subscribing to weights"))?;
        let episodes = session
            .declare_publisher(keys::EPISODES)
            .congestion_control(CongestionControl::Block)
            .wait()
            .map_err(z("declaring the episode publisher"))?;
        let join_error = |detail: String| RemoteError::Join {
            endpoint: endpoint.to_string(),
            detail,
        };
        let answer = loop {
            let replies = session
                .get(keys::JOIN)
                .timeout(Duration::from_secs(5))
                .wait()
                .map_err(z("asking to join"))?;
            if let Ok(reply) = replies.recv() {
                let sample = reply.result().map_err(|e| {
                    join_error(format!("the learner answered with an error: {e:?}"))
                })?;
                let text = sample
                    .payload()
                    .try_to_string()
                    .map_err(|e| join_error(e.to_string()))?;
                break serde_json::from_str::<Join>(&text)
                    .map_err(|e| join_error(e.to_string()))?;
            }
            if started.elapsed() >= patience {
                return Err(join_error("no answer to the join".into()));
            }
        };
        let joined = match answer {
            Join::Accepted {
                plan,
                slot,
                incarnation,
            } => Joined {
                plan: *plan,
                slot,
                incarnation,
            },
            Join::Refused(why) => return Err(join_error(format!("refused: {why}"))),
        };
        Ok(RemoteLink {
            session,
            weights,
            episodes,
            joined,
            malformed_weights: 0,
        })
    }

    /// The newest weight version that arrived since the last call, if any.
    pub fn latest_weights(&mut self) -> Option<(WeightsHeader, Vec<f32>)> {
        let mut newest = None;
        while let Ok(Some(sample)) = self.weights.try_recv() {
            match decode_weights(&sample.payload().to_bytes()) {
                Ok(w) => newest = Some(w),
                Err(_) => self.malformed_weights += 1,
            }
        }
        newest
    }

    /// Sends one played task (its checksum is computed here).
    pub fn send_episode(&self, header: &EpisodeHeader, record: &[u64]) -> Result<()> {
        self.episodes
            .put(encode_episode(header, record))
            .wait()
            .map_err(|e| RemoteError::zenoh("putting an episode", e))
    }

    /// A heartbeat sender of this link, usable beside it.
    pub fn beats(&self) -> Result<RemoteBeats> {
        let publisher = self
            .session
            .declare_publisher(keys::HEARTBEATS)
            .wait()
            .map_err(|e| RemoteError::zenoh("declaring the heartbeat publisher", e))?;
        Ok(RemoteBeats { publisher })
    }
}

/// A remote worker's heartbeats.
pub struct RemoteBeats {
    publisher: Publisher<'static>,
}

impl RemoteBeats {
    pub fn send(&self, beat: &Heartbeat) -> Result<()> {
        self.publisher
            .put(encode_heartbeat(beat))
            .wait()
            .map_err(|e| RemoteError::zenoh("putting a heartbeat", e))
    }
}
