//! The attention policy of the paper in libtorch: the network and critic ([`network`]),
//! checkpoints ([`policy`]), the RL decoders as solvers ([`decode`]) and Algorithm 1
//! ([`train`]).

pub mod adam;
pub mod allocator;
pub mod bf16;
pub mod calibrate;
pub mod decode;
pub mod denormal;
pub mod hardware;
pub mod learn;
pub mod network;
pub mod policy;
pub mod rollout;
pub mod state;
pub mod statistics;
pub mod throughput;
pub mod train;

pub use decode::{
    Decoding, PolicyCheckpoint, PolicyInMemory, RlSolver, decode, decode_batch,
    decode_candidates_batch,
};
pub use hardware::native_bf16;
pub use network::{CriticNet, PolicyNet};
pub use policy::{Policy, PolicyError, Precision};
pub use state::TrainState;
pub use train::train;
pub use uav_plan::{Baseline, CurvePoint, NetworkConfig, TrainConfig, TrainPrecision};
