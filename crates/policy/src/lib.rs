//! The attention policy of the paper in libtorch: the network and critic ([`network`]),
//! checkpoints ([`policy`]) and the RL decoders as solvers ([`decode`]).

pub mod decode;
pub mod network;
pub mod policy;

pub use decode::{Decoding, RlSolver, decode};
pub use network::{CriticNet, NetworkConfig, PolicyNet};
pub use policy::{Policy, PolicyError};
