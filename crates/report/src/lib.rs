//! Experiment results as Polars frames, and everything drawn from them.
//!
//! `orchestrator run` turns each finished job into rows ([`SolveRow`], [`CurveRow`]),
//! stores them as frames (`results.parquet` and `curves.parquet`, CSV beside), and then
//! calls [`write_reports`], which reads the stored frames back and writes every table and
//! figure the experiment asks for. `orchestrator report DIR` calls the same function, so a
//! report can always be redrawn from the frames without recomputing anything.
//!
//! Nothing here knows torch, IPC or the solvers: rows are plain data.

pub mod error;
pub mod figures;
pub mod frames;
pub mod index;
pub mod paper;
pub mod report;
pub mod reports;
pub mod summary;

pub use error::ReportError;
pub use frames::{CurveRow, SolveRow};
pub use index::{CURVES, RESULTS, RunInfo, RunReport, write_reports};
pub use report::Report;
pub use reports::ReportKind;

pub type Result<T> = std::result::Result<T, ReportError>;
