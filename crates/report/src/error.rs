//! What can go wrong while storing frames and drawing reports.

use std::path::PathBuf;

#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    #[error("{path}: {source}")]
    Io {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    #[error("{path}: {source}")]
    Frame {
        path: PathBuf,
        #[source]
        source: polars::error::PolarsError,
    },
    #[error("{0}")]
    Polars(#[from] polars::error::PolarsError),
    #[error("drawing {path}: {message}")]
    Plot { path: PathBuf, message: String },
    #[error("report `{report}`: {message}")]
    Unsuitable { report: String, message: String },
}

impl ReportError {
    pub fn io(path: impl Into<PathBuf>) -> impl FnOnce(std::io::Error) -> ReportError {
        let path = path.into();
        move |source| ReportError::Io { path, source }
    }
}
