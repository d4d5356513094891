//! The figures, drawn with plotters as PNG and SVG from the same code. Text uses the
//! embedded DejaVu Sans (no system fonts needed).

pub mod bars;
pub mod heatmap;
pub mod lines;

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;

use crate::{ReportError, Result};

/// The embedded font, registered once as `sans-serif`.
static FONT: &[u8] = include_bytes!("../../assets/DejaVuSans.ttf");
pub const FAMILY: &str = "sans-serif";

fn register_font() {
    static ONCE: Once = Once::new();
    ONCE.call_once(|| {
        plotters::style::register_font(FAMILY, FontStyle::Normal, FONT)
            .unwrap_or_else(|_| panic!("the embedded DejaVu Sans is a valid font"));
    });
}

/// A figure: drawn on any plotters backend.
pub trait Figure {
    /// Pixel size of the PNG (the SVG has the same size in user units).
    fn size(&self) -> (u32, u32);
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Plot<()>;
}

/// Drawing errors as text (plotters' errors are generic over the backend).
pub type Plot<T> = std::result::Result<T, String>;

/// `.s()?` turns any displayable error into a [`Plot`] error.
pub trait Stringify<T> {
    fn s(self) -> Plot<T>;
}

impl<T, E: std::fmt::Display> Stringify<T> for std::result::Result<T, E> {
    fn s(self) -> Plot<T> {
        self.map_err(|e| e.to_string())
    }
}

/// Writes `{stem}.png` and `{stem}.svg` in `dir`.
pub fn save<F: Figure>(figure: &F, dir: &Path, stem: &str) -> Result<()> {
    register_font();
    let png = dir.join(format!("{stem}.png"));
    let svg = dir.join(format!("{stem}.svg"));
    let fail = |path: &Path| {
        let path = path.to_path_buf();
        move |message| ReportError::Plot { path, message }
    };
    {
        let root = BitMapBackend::new(&png, figure.size()).into_drawing_area();
        root.fill(&WHITE).s().map_err(fail(&png))?;
        figure.draw(&root).map_err(fail(&png))?;
        root.present().s().map_err(fail(&png))?;
    }
    {
        let root = SVGBackend::new(&svg, figure.size()).into_drawing_area();
        root.fill(&WHITE).s().map_err(fail(&svg))?;
        figure.draw(&root).map_err(fail(&svg))?;
        root.present().s().map_err(fail(&svg))?;
    }
    Ok(())
}

/// Distinguishable colours (Tableau 10).
pub const PALETTE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// A figure's one legend: coloured marks and labels in a row, in a strip of its own under
/// the title (so it covers no data), and the panel grid below it.
pub fn legend_and_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    labels: &[String],
    rows: usize,
    cols: usize,
) -> Plot<Vec<DrawingArea<DB, Shift>>> {
    let body = root.titled(title, font(22)).s()?;
    let (strip, rest) = body.split_vertically(34);
    let mut x = 50;
    for (k, label) in labels.iter().enumerate() {
        strip
            .draw(&Rectangle::new([(x, 10), (x + 14, 24)], colour(k).filled()))
            .s()?;
        strip
            .draw(&Text::new(label.clone(), (x + 20, 10), font(14)))
            .s()?;
        x += 40 + 8 * label.chars().count() as i32;
    }
    Ok(rest.split_evenly((rows.max(1), cols.max(1))))
}

/// A row-by-column grid of panels below a title line.
pub fn panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    rows: usize,
    cols: usize,
) -> Plot<Vec<DrawingArea<DB, Shift>>> {
    let body = root.titled(title, font(22)).s()?;
    Ok(body.split_evenly((rows.max(1), cols.max(1))))
}

/// The width a figure needs for its title line (about 11 pixels a character at 22 px).
pub fn title_width(title: &str) -> u32 {
    11 * title.chars().count() as u32 + 40
}

/// The range `lo..hi` widened by `pad` of its width on each side (and never empty).
pub fn padded(lo: f64, hi: f64, pad: f64) -> std::ops::Range<f64> {
    let (lo, hi) = if lo.is_finite() && hi.is_finite() {
        (lo, hi)
    } else {
        (0.0, 1.0)
    };
    let w = (hi - lo).abs().max(1e-9 + hi.abs() * 1e-3);
    (lo - pad * w)..(hi + pad * w)
}

/// The distinct values of `xs` in order of first appearance.
pub fn distinct<T: PartialEq + Clone>(xs: impl IntoIterator<Item = T>) -> Vec<T> {
    let mut out: Vec<T> = Vec::new();
    for x in xs {
        if !out.contains(&x) {
            out.push(x);
        }
    }
    out
}
