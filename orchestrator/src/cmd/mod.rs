//! One module per subcommand.

pub mod bench;
pub mod calibrate;
pub mod check;
pub mod generate;
pub mod import_wta;
pub mod report;
pub mod run;
pub mod solve;
pub mod status;
pub mod train;
