//! Curves on log-log axes, a panel each: how a method's time and its gap grow with the
//! instance size. Values at or below a panel's floor are drawn on the floor.

use plotters::coord::Shift;
use plotters::prelude::*;

use super::lines::{Line, legend_of, panels_size};
use super::{Figure, Plot, Stringify, colour, font, legend_and_panels};

#[derive(Debug, Clone, PartialEq)]
pub struct LogLogPanel {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    /// The lowest y drawn: values below it (a gap of 0) sit on it.
    pub floor: f64,
    /// Curves of (x, y, unused) points; a line's label is its legend entry.
    pub lines: Vec<Line>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LogLogFigure {
    pub title: String,
    /// Panels in rows of `columns`.
    pub panels: Vec<LogLogPanel>,
    pub columns: usize,
}

impl LogLogFigure {
    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.columns.max(1)).max(1)
    }
}

impl Figure for LogLogFigure {
    fn size(&self) -> (u32, u32) {
        panels_size(&self.title, self.rows(), self.columns)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Plot<()> {
        let labels = legend_of(self.panels.first().map(|p| &p.lines[..]));
        let areas = legend_and_panels(root, &self.title, &labels, self.rows(), self.columns)?;
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(panel, area)?;
        }
        Ok(())
    }
}

/// `lo..hi` on a log axis: a decade's margin where the range is one value, else a little.
fn log_range(lo: f64, hi: f64) -> std::ops::Range<f64> {
    if !(lo.is_finite() && hi.is_finite() && lo > 0.0) {
        return 0.1..10.0;
    }
    if hi <= lo * 1.0001 {
        return lo / 3.0..hi * 3.0;
    }
    lo / 1.5..hi * 1.5
}

/// A log axis's tick label: 1, 2 and 5 times a power of ten are labelled, the ticks between
/// them are not (a decade's nine labels run into each other).
fn log_label(v: f64) -> String {
    let mantissa = v / 10f64.powf(v.log10().floor());
    if [1.0, 2.0, 5.0, 10.0]
        .iter()
        .any(|m| (mantissa - m).abs() < 1e-6)
    {
        format!("{v}")
    } else {
        String::new()
    }
}

fn draw_panel<DB: DrawingBackend>(panel: &LogLogPanel, area: &DrawingArea<DB, Shift>) -> Plot<()> {
    let y = |v: f64| v.max(panel.floor);
    let points = || {
        panel
            .lines
            .iter()
            .flat_map(|l| l.points.iter())
            .filter(|p| p.0 > 0.0 && p.1.is_finite())
    };
    let (x0, x1) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (y0, y1) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(y(p.1)), a.1.max(y(p.1)))
    });
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(18))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(72)
        .build_cartesian_2d(log_range(x0, x1).log_scale(), log_range(y0, y1).log_scale())
        .s()?;
    chart
        .configure_mesh()
        .x_desc(panel.x_label.as_str())
        .y_desc(panel.y_label.as_str())
        .axis_desc_style(font(15))
        .label_style(font(13))
        .x_label_formatter(&|x: &f64| log_label(*x))
        .y_label_formatter(&|v: &f64| format!("{v}"))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .s()?;
    for (i, line) in panel.lines.iter().enumerate() {
        let c = colour(i);
        let xy: Vec<(f64, f64)> = line
            .points
            .iter()
            .filter(|p| p.0 > 0.0 && p.1.is_finite())
            .map(|p| (p.0, y(p.1)))
            .collect();
        chart
            .draw_series(LineSeries::new(xy.iter().copied(), c.stroke_width(2)))
            .s()?;
        chart
            .draw_series(xy.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .s()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_one_two_and_five_times_a_power_of_ten_are_labelled() {
        let labelled: Vec<String> = [2000.0, 3000.0, 10000.0, 20000.0, 40000.0, 50000.0, 0.5]
            .iter()
            .map(|&v| log_label(v))
            .collect();
        assert_eq!(labelled, ["2000", "", "10000", "20000", "", "50000", "0.5"]);
    }

    #[test]
    fn a_log_range_is_never_empty_nor_below_zero() {
        assert_eq!(log_range(f64::INFINITY, f64::NEG_INFINITY), 0.1..10.0);
        let r = log_range(5.0, 5.0);
        assert!(r.start > 0.0 && r.start < 5.0 && r.end > 5.0);
        let r = log_range(1.0, 100.0);
        assert!(r.start < 1.0 && r.end > 100.0);
    }
}
