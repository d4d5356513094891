//! What a report is: the [`Report`] trait, the frame it reads, the canvas it draws on and
//! the README section it returns. The reports themselves are in the `reports` module.

use std::path::{Path, PathBuf};

use polars::prelude::DataFrame;

use crate::Result;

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
