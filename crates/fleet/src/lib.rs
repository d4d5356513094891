//! The rollout fleet's transport over iceoryx2 shared memory. Knows nothing of torch.
//!
//! Three publish-subscribe services per run, named after the run's id ([`ServiceNames`]):
//!
//! - **episodes**, workers -> learner: one sample per played task, an [`EpisodeHeader`] and
//!   the task's record ([`uav_model::sim::Record`]) as a `[u64]` slice, written in place into
//!   the loaned sample by the worker and read in place by the learner. Bounded: a worker
//!   whose learner is behind blocks in `send` (backpressure) instead of filling memory.
//! - **weights**, learner -> workers: each new weight version as a [`WeightsHeader`] and the
//!   policy's tensors as one flat `[f32]` slice, with a checksum; history 1, so a worker
//!   that starts late still gets the newest version, and a subscriber that falls behind
//!   only ever sees the newest.
//! - **heartbeats**, learner and workers -> orchestrator: [`Heartbeat`]s with the counters
//!   the progress bar and the run's fleet CSV show.
//!
//! A worker killed mid-write never sends its sample, so the learner never sees it; every
//! sample also carries a checksum of its payload, which the learner verifies.

mod episode;
mod heartbeat;
mod names;
mod node;
mod weights;

pub use episode::{
    EpisodeHeader, EpisodeQueue, EpisodeReceiver, EpisodeSender, ReceivedEpisode, checksum,
    checksum_of,
};
pub use heartbeat::{Heartbeat, HeartbeatReceiver, HeartbeatSender, Role};
pub use names::ServiceNames;
pub use node::{FleetNode, cleanup_dead_nodes};
pub use weights::{
    ReceivedWeights, WeightsHeader, WeightsReceiver, WeightsSender, weights_checksum,
};

/// Errors of the transport, with what was being done.
#[derive(Debug, thiserror::Error)]
#[error("iceoryx2: {action}: {detail}")]
pub struct FleetError {
    pub action: String,
    pub detail: String,
}

impl FleetError {
    pub fn new(action: impl Into<String>, detail: impl std::fmt::Debug) -> Self {
        FleetError {
            action: action.into(),
            detail: format!("{detail:?}"),
        }
    }
}

pub type Result<T> = std::result::Result<T, FleetError>;
