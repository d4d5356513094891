//! The attention policy of the paper in libtorch: the network and critic ([`network`]),
//! checkpoints ([`policy`]), the RL decoders as solvers ([`decode`]) and Algorithm 1
//! ([`train`]).

pub mod adam;
pub mod decode;
pub mod learn;
pub mod network;
pub mod plan;
pub mod policy;
pub mod rollout;
pub mod train;

pub use decode::{Decoding, RlSolver, decode};
pub use network::{CriticNet, NetworkConfig, PolicyNet};
pub use policy::{Policy, PolicyError, Precision};
pub use train::{CurveRow, TrainConfig, TrainState, train};
