//! The MDP of Sec. 2.3 (docs/model.md §3) as a simulator.
//!
//! [`Env`] is one episode on one scenario: the state, the feasibility mask, the transition
//! and the marginal-return reward. A step touches only the acting UAV's row of the mask and
//! one target's remaining value, so it costs O(N_V) and allocates nothing; the twelve Table 1
//! features are written on demand into a caller's buffer ([`features`]). [`EnvBatch`] steps
//! many environments at once across threads.

mod batch;
pub mod compact;
mod env;
pub mod features;
pub mod record;
mod shape;

pub use batch::EnvBatch;
pub use compact::CompactError;
pub use env::{Env, InfeasibleAction, Pair};
pub use features::{FEATURES, FeatureScale, View};
pub use record::{Record, RecordBuf, RecordMut};
pub use shape::RecordShape;
