//! Strict JSON readers and writers for instance and solution files (docs/model.md §8), and the
//! reader of public weapon-target assignment instances ([`read_wta`]).
//!
//! Readers name the file and the field of anything they reject: an unknown `format`,
//! missing fields, NaN or infinities, negative speeds, attacks, ranges, costs, values or time
//! limit, p outside [0, 1], ragged matrices and out-of-range plan indices. Unknown extra
//! fields are ignored (solution files keep them, so solvers may add bounds and status).

mod file;
mod instance;
mod solution;
mod wta;

pub use file::FileError;
pub use instance::{
    INSTANCE_FORMAT, instance_from_str, instance_to_string, read_instance, write_instance,
};
pub use solution::{
    SOLUTION_FORMAT, SolutionFile, read_solution, solution_from_str, write_solution,
};
pub use wta::{read_wta, wta_from_str, wta_scenario};

use std::path::Path;

use crate::Scenario;

/// Whether [`read_any_instance`] reads `path` as a public WTA file: its extension is `.txt`.
pub fn is_wta_file(path: impl AsRef<Path>) -> bool {
    path.as_ref().extension().and_then(|e| e.to_str()) == Some("txt")
}

/// An instance in either format, by its extension: a public WTA file (`.txt`, [`read_wta`])
/// or an instance file (anything else, [`read_instance`]).
pub fn read_any_instance(path: impl AsRef<Path>) -> Result<Scenario, FileError> {
    let path = path.as_ref();
    if is_wta_file(path) {
        read_wta(path)
    } else {
        read_instance(path)
    }
}
