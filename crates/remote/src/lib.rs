//! The rollout fleet beyond one host, over Zenoh (the protocol iceoryx2 itself uses to
//! leave the host). Knows nothing of torch; local workers stay on iceoryx2 (`uav-fleet`).
//!
//! A listening learner ([`RemoteHub`]) is a Zenoh peer that binds only the endpoint it is
//! given (no scouting, no other listener) and admits only sessions that present the run's
//! secret (Zenoh's user-password authentication; [`Secret`], written per run with mode
//! 600). A remote worker ([`RemoteLink`]) is a Zenoh client that connects to it and asks to
//! join: the learner answers with the run's plan and a free remote slot. Four key
//! expressions carry the run:
//!
//! - `uav/fleet/join`, a query, worker -> learner: the plan, the slot and its incarnation;
//! - `uav/fleet/weights`, learner -> workers: each weight version with the task window it
//!   opens (also put again when a worker joins, and every second);
//! - `uav/fleet/episodes`, workers -> learner: one message per played task, its header and
//!   the played part of its record in compact form (`uav_model::sim::compact`) under a
//!   checksum (`wire.rs`), checked and held as it came, in buffers used again (`pool.rs`);
//!   a message that does not decode is counted and dropped;
//! - `uav/fleet/heartbeats`, workers -> learner: liveness and counters, which the learner
//!   passes on to the orchestrator's heartbeat service, so a remote worker is watched like a
//!   local one.

mod hub;
mod link;
mod pool;
mod secret;
pub mod session;
pub mod wire;

pub use hub::{Join, MIN_EPISODE_QUEUE, RemoteHub, episode_queue, episode_queue_len};
pub use link::{Joined, RemoteBeats, RemoteLink};
pub use pool::{PooledWords, RecordPool};
pub use secret::Secret;

/// The key expressions of the run.
pub mod keys {
    pub const JOIN: &str = "uav/fleet/join";
    pub const WEIGHTS: &str = "uav/fleet/weights";
    pub const EPISODES: &str = "uav/fleet/episodes";
    pub const HEARTBEATS: &str = "uav/fleet/heartbeats";
}

/// A message that does not decode: what is wrong with it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("malformed message: {0}")]
pub struct Malformed(pub String);

/// Errors of the remote transport, with what was being done.
#[derive(Debug, thiserror::Error)]
pub enum RemoteError {
    #[error("zenoh: {action}: {detail}")]
    Zenoh { action: String, detail: String },
    #[error("{0}")]
    Io(String),
    #[error("joining {endpoint}: {detail}")]
    Join { endpoint: String, detail: String },
}

impl RemoteError {
    pub(crate) fn zenoh(action: impl Into<String>, detail: impl std::fmt::Display) -> Self {
        RemoteError::Zenoh {
            action: action.into(),
            detail: detail.to_string(),
        }
    }
}

pub type Result<T> = std::result::Result<T, RemoteError>;
