//! The figures, drawn with plotters as PNG and SVG from the same code. Text uses the
//! embedded DejaVu Sans (no system fonts needed).

pub mod bars;
pub mod heatmap;
pub mod lines;
pub mod loglog;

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

/// Distinguishable colours: Tableau 10, then its ten lighter companions (Tableau 20's), so
/// that up to 20 series never share a colour.
pub const PALETTE: [RGBColor; 20] = [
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
    RGBColor(174, 199, 232),
    RGBColor(255, 187, 120),
    RGBColor(152, 223, 138),
    RGBColor(255, 152, 150),
    RGBColor(197, 176, 213),
    RGBColor(196, 156, 148),
    RGBColor(247, 182, 210),
    RGBColor(199, 199, 199),
    RGBColor(219, 219, 141),
    RGBColor(158, 218, 229),
];

pub fn colour(i: usize) -> RGBColor {
    PALETTE[i % PALETTE.len()]
}

pub fn font(size: u32) -> TextStyle<'static> {
    (FAMILY, size).into_font().color(&BLACK)
}

/// A figure's one legend: coloured marks and labels in rows (as many as the labels need to
/// fit the width), in a strip of its own under the title (so it covers no data), and the
/// panel grid below it.
pub fn legend_and_panels<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    title: &str,
    labels: &[String],
    rows: usize,
    cols: usize,
) -> Plot<Vec<DrawingArea<DB, Shift>>> {
    let body = root.titled(title, font(22)).s()?;
    let places = legend_places(labels, body.dim_in_pixel().0 as i32);
    let lines = places.last().map_or(1, |&(_, line)| line + 1);
    let (strip, rest) = body.split_vertically(34 + LEGEND_LINE * (lines as i32 - 1));
    for (k, (label, &(x, line))) in labels.iter().zip(&places).enumerate() {
        let y = 10 + LEGEND_LINE * line as i32;
        strip
            .draw(&Rectangle::new(
                [(x, y), (x + 14, y + 14)],
                colour(k).filled(),
            ))
            .s()?;
        strip
            .draw(&Text::new(label.clone(), (x + 20, y), font(14)))
            .s()?;
    }
    Ok(rest.split_evenly((rows.max(1), cols.max(1))))
}

/// The height of a legend line, pixels.
const LEGEND_LINE: i32 = 22;

/// Where each legend entry goes: its x and its line, wrapping before an entry that would
/// pass `width` (about 8 pixels a character at 14 px).
fn legend_places(labels: &[String], width: i32) -> Vec<(i32, usize)> {
    let (start, mut x, mut line) = (50, 50, 0);
    labels
        .iter()
        .map(|label| {
            let w = 40 + 8 * label.chars().count() as i32;
            if x > start && x + w > width {
                (x, line) = (start, line + 1);
            }
            let place = (x, line);
            x += w;
            place
        })
        .collect()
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_legend_wraps_before_an_entry_would_pass_the_width() {
        let labels: Vec<String> = (0..11).map(|k| format!("rl-sample-{k} [mixed]")).collect();
        let one_line = legend_places(&labels[..2], 1600);
        assert!(one_line.iter().all(|&(_, line)| line == 0));
        let places = legend_places(&labels, 1600);
        let lines = places.last().unwrap().1 + 1;
        assert!(lines >= 2, "{places:?}");
        for (label, &(x, _)) in labels.iter().zip(&places) {
            assert!(
                x + 40 + 8 * label.chars().count() as i32 <= 1600,
                "{places:?}"
            );
        }
        // Every line starts at the left margin, and no two series share a colour.
        assert!((0..lines).all(|l| places.iter().find(|p| p.1 == l).unwrap().0 == 50));
        assert!((0..labels.len()).all(|k| (0..k).all(|j| colour(j) != colour(k))));
    }
}
