//! A run folder's reports: every report its experiment asks for, drawn from the stored
//! frames, and the folder's `README.md` that shows them.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use polars::prelude::DataFrame;

use crate::frames::{read_parquet, write_csv};
use crate::report::{Canvas, Frame, Section};
use crate::reports::ReportKind;
use crate::{ReportError, Result};

/// The stored frames of a run folder.
pub const RESULTS: &str = "results.parquet";
pub const CURVES: &str = "curves.parquet";

/// A run folder and what to draw in it.
#[derive(Debug, Clone)]
pub struct RunReport {
    pub dir: PathBuf,
    /// The experiment's name, for titles.
    pub name: String,
    /// One paragraph: which command, configuration, revision and machine made the frames.
    pub source: String,
    pub kinds: Vec<ReportKind>,
}

/// What was written, for the caller to print.
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    pub files: Vec<PathBuf>,
}

/// Reads the run folder's frames, rewrites their CSV, draws every report of `report.kinds`
/// and writes the folder's `README.md`. Deterministic: the same frames give the same files.
pub fn write_reports(report: &RunReport) -> Result<RunInfo> {
    let dir = &report.dir;
    let mut info = RunInfo::default();
    let results = load(dir, RESULTS, "results.csv", &mut info)?;
    let curves = load(dir, CURVES, "curves.csv", &mut info)?;
    let mut sections = Vec::new();
    for kind in &report.kinds {
        let r = kind.report();
        let (frame, stored) = match r.reads() {
            Frame::Results => (results.as_ref(), RESULTS),
            Frame::Curves => (curves.as_ref(), CURVES),
        };
        let frame = frame.ok_or_else(|| ReportError::Unsuitable {
            report: r.name().into(),
            message: format!("{} has no {stored}", dir.display()),
        })?;
        let mut canvas = Canvas {
            dir,
            name: &report.name,
            source: &report.source,
            files: &mut info.files,
        };
        sections.push(r.draw(&mut canvas, frame)?);
    }
    let readme = dir.join("README.md");
    std::fs::write(
        &readme,
        index(report, &sections, results.as_ref(), curves.as_ref()),
    )
    .map_err(ReportError::io(&readme))?;
    info.files.push(readme);
    Ok(info)
}

/// A stored frame, if the run has it, and its CSV rewritten beside it.
fn load(dir: &Path, parquet: &str, csv: &str, info: &mut RunInfo) -> Result<Option<DataFrame>> {
    let path = dir.join(parquet);
    if !path.exists() {
        return Ok(None);
    }
    let mut frame = read_parquet(&path)?;
    let csv = dir.join(csv);
    write_csv(&mut frame, &csv)?;
    info.files.push(csv);
    Ok(Some(frame))
}

fn index(
    report: &RunReport,
    sections: &[Section],
    results: Option<&DataFrame>,
    curves: Option<&DataFrame>,
) -> String {
    let mut md = format!("# {}\n\n{}\n\n", report.name, report.source);
    if !sections.is_empty() {
        md.push_str("How ours compare with the paper:\n\n");
        for s in sections {
            writeln!(md, "- **{}**: {}", s.title, s.versus).unwrap();
        }
    }
    for s in sections {
        write!(md, "\n## {}\n\n{}\n", s.title, s.body).unwrap();
    }
    md.push_str("\n## Files\n\n");
    if let Some(r) = results {
        writeln!(
            md,
            "- `results.parquet`, `results.csv`: {} rows, one per (job, instance, method)",
            r.height()
        )
        .unwrap();
    }
    if let Some(c) = curves {
        writeln!(
            md,
            "- `curves.parquet`, `curves.csv`: {} rows, one per training episode of each training job",
            c.height()
        )
        .unwrap();
    }
    md.push_str(
        "- `manifest.json`: the resolved configuration, git revision, seeds and machine\n\
         - `jobs.jsonl`: every finished job, as it finished (what `--resume` continues from)\n\
         - redraw everything from the frames: `orchestrator report DIR`\n",
    );
    md
}
