//! What a training run is, independent of torch and of the transport: Algorithm 1's
//! configuration ([`config`]), the tasks its updates learn from ([`task`]), the window of
//! tasks a weight version opens to the fleet ([`window`]), the plan every fleet process
//! reads ([`fleet_plan`]), and the files of a run's folder ([`run_folder`], [`curve`]).
//!
//! The policy crate trains from it, the learner and the workers agree through it, and the
//! orchestrator writes it; none of them spells a rule or a file name of its own.

pub mod config;
pub mod curve;
pub mod fleet_plan;
pub mod run_folder;
pub mod task;
pub mod window;

pub use config::{
    Advantage, Baseline, BatchNormStats, ImitationLoss, ImitationOrder, Keep, LrSchedule,
    NetworkConfig, TrainConfig, TrainPrecision,
};
pub use curve::{CURVE_HEADER, CurveError, CurvePoint, open_curve, read_curve};
pub use fleet_plan::{FleetPlan, RemotePlan};
pub use run_folder::RunFolder;
pub use task::{
    Task, chunk_tasks, chunks_before, chunks_per_update, episodes_per_update, max_record_words,
    tasks_per_update,
};
pub use window::TaskWindow;
