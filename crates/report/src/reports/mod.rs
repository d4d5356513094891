//! Every report an experiment can ask for, one module each behind the [`Report`] trait, and
//! the registry that names them.
//!
//! Adding a report: a module here with a unit struct that implements [`Report`], and one
//! line in [`REGISTRY`]. Experiment files, the manifest and `orchestrator report` find it by
//! its name.

use std::fmt;
use std::path::{Path, PathBuf};

use polars::prelude::DataFrame;

use crate::Result;

pub mod fig3;
pub mod fig4;
pub mod fig5;
pub mod heatmap;
pub mod table5;

/// Which stored frame of a run a report is drawn from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Frame {
    /// `results.parquet`: one row per solve.
    Results,
    /// `curves.parquet`: one row per training episode.
    Curves,
}

/// Where a report draws, and what it may say about its source.
pub struct Canvas<'a> {
    /// The run folder.
    pub dir: &'a Path,
    /// The experiment's name, for titles.
    pub name: &'a str,
    /// One paragraph: which command, configuration, revision and machine made the frames.
    pub source: &'a str,
    /// Every file written, for the caller to list.
    pub files: &'a mut Vec<PathBuf>,
}

/// What a report adds to the run's `README.md`.
pub struct Section {
    pub title: String,
    /// Markdown: a figure or a table.
    pub body: String,
    /// One line: how ours compare with the paper.
    pub versus: String,
}

/// A table or a figure drawn from one of a run's frames.
pub trait Report: Sync {
    /// Its name in experiment files (`reports = [...]`).
    fn name(&self) -> &'static str;
    /// The frame it is drawn from.
    fn reads(&self) -> Frame;
    /// Writes its files into the canvas's folder and returns its README section.
    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section>;
}

/// Every report, one line each.
pub const REGISTRY: &[&dyn Report] = &[
    &table5::Table5,
    &fig3::Fig3,
    &fig4::Fig4,
    &fig5::Fig5,
    &heatmap::Heatmap,
];

/// A report of the registry, as experiment files and manifests name it.
#[derive(Clone, Copy)]
pub struct ReportKind(&'static dyn Report);

impl ReportKind {
    pub fn parse(name: &str) -> Option<ReportKind> {
        REGISTRY
            .iter()
            .find(|r| r.name() == name)
            .map(|r| ReportKind(*r))
    }

    /// The names of every report, in registry order.
    pub fn names() -> Vec<&'static str> {
        REGISTRY.iter().map(|r| r.name()).collect()
    }

    pub fn name(self) -> &'static str {
        self.0.name()
    }

    pub fn report(self) -> &'static dyn Report {
        self.0
    }
}

impl PartialEq for ReportKind {
    fn eq(&self, other: &Self) -> bool {
        self.name() == other.name()
    }
}

impl Eq for ReportKind {}

impl fmt::Debug for ReportKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl serde::Serialize for ReportKind {
    fn serialize<S: serde::Serializer>(&self, s: S) -> std::result::Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

impl<'de> serde::Deserialize<'de> for ReportKind {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> std::result::Result<Self, D::Error> {
        let name = String::deserialize(d)?;
        ReportKind::parse(&name).ok_or_else(|| {
            serde::de::Error::custom(format!(
                "unknown report `{name}` (known: {})",
                ReportKind::names().join(", ")
            ))
        })
    }
}

/// A figure's README body: the PNG, its caption and a link to the SVG.
pub(crate) fn figure_body(stem: &str, caption: &str) -> String {
    format!("![{caption}]({stem}.png)\n\n{caption} ([SVG]({stem}.svg))\n")
}

/// Saves `figure` as `{stem}.png` and `{stem}.svg` in the canvas's folder.
pub(crate) fn save_figure(
    canvas: &mut Canvas,
    figure: &impl crate::figures::Figure,
    stem: &str,
) -> Result<()> {
    crate::figures::save(figure, canvas.dir, stem)?;
    canvas.files.extend([
        canvas.dir.join(format!("{stem}.png")),
        canvas.dir.join(format!("{stem}.svg")),
    ]);
    Ok(())
}
