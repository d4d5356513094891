//! The problem model of heterogeneous-UAV task assignment (docs/model.md §1-§3, §8).
//!
//! Everything the solvers, the policy and the programs share, with no knowledge of torch
//! or of inter-process transport:
//!
//! - [`Scenario`]: UAVs, targets, damage probabilities, time limit and distance model;
//! - [`Solution`]: one ordered task list per UAV;
//! - [`effectiveness`] (Eq. 5) and [`benefit`] (Eq. 24);
//! - [`check`]: feasibility, naming the constraint a solution breaks and where;
//! - [`generator`]: the paper's instances (formations, UAV types, type mix, p modes);
//! - [`sim`]: the MDP of Sec. 2.3 as a fast, allocation-free simulator, single or batched;
//! - [`io`]: strict JSON readers and writers for instance and solution files.

pub mod feasibility;
pub mod generator;
pub mod geometry;
pub mod io;
pub mod objective;
pub mod scenario;
pub mod sim;
pub mod solution;

pub use feasibility::{Flight, Violation, check, flight_distances, plan_fits};
pub use objective::{benefit, effectiveness, swarm_cost};
pub use scenario::{DistanceModel, InvalidScenario, Scenario, Target, Uav};
pub use solution::Solution;

/// Tolerance on flight budgets, in km (docs/model.md §1): a plan may overrun `speed * T` by this much.
pub const BUDGET_TOLERANCE_KM: f64 = 1e-9;
