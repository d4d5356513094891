//! Grouped bars with error bars, a panel per group: Figure 4 (the Table 5 comparison).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, Plot, Stringify, colour, font, legend_and_panels};

/// One method's bars across a panel's groups: (mean, error) or nothing where not run.
#[derive(Debug, Clone, PartialEq)]
pub struct BarSeries {
    pub label: String,
    pub values: Vec<Option<(f64, f64)>>,
}

#[derive(Debug, Clone)]
pub struct BarPanel {
    pub title: String,
    /// The groups along x (e.g. scales).
    pub groups: Vec<String>,
    pub series: Vec<BarSeries>,
    /// Where the bars start: 0, or a floor under the smallest bar so the differences show.
    pub from_zero: bool,
    pub y_format: fn(f64) -> String,
}

#[derive(Debug, Clone)]
pub struct BarFigure {
    pub title: String,
    pub rows: usize,
    pub columns: usize,
    pub panels: Vec<BarPanel>,
}

impl Figure for BarFigure {
    fn size(&self) -> (u32, u32) {
        (
            (520 * self.columns.max(1) as u32 + 40).max(super::title_width(&self.title)),
            440 * self.rows.max(1) as u32 + 84,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Plot<()> {
        let labels: Vec<String> = self
            .panels
            .first()
            .map(|p| p.series.iter().map(|s| s.label.clone()).collect())
            .unwrap_or_default();
        let areas = legend_and_panels(root, &self.title, &labels, self.rows, self.columns)?;
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(panel, area)?;
        }
        Ok(())
    }
}

/// The y range: from 0, or from a little under the lowest bar's error.
fn y_range(panel: &BarPanel) -> std::ops::Range<f64> {
    let vals = panel
        .series
        .iter()
        .flat_map(|s| s.values.iter().flatten())
        .filter(|v| v.0.is_finite());
    let (lo, hi) = vals.fold((f64::INFINITY, f64::NEG_INFINITY), |a, v| {
        (a.0.min(v.0 - v.1), a.1.max(v.0 + v.1))
    });
    if !lo.is_finite() {
        return 0.0..1.0;
    }
    let hi = if hi > 0.0 { hi } else { 1.0 };
    let lo = if panel.from_zero || lo <= 0.0 {
        lo.min(0.0)
    } else {
        (lo - 0.15 * (hi - lo)).max(0.0)
    };
    lo..hi + 0.12 * (hi - lo)
}

fn draw_panel<DB: DrawingBackend>(panel: &BarPanel, area: &DrawingArea<DB, Shift>) -> Plot<()> {
    // Integer x in half-bar units: bar k of group g spans [2(gw + k), 2(gw + k) + 2],
    // where w = bars + 1 leaves a bar's gap between groups.
    let bars = panel.series.len() as i32;
    let w = bars + 1;
    let groups = panel.groups.len() as i32;
    let ys = y_range(panel);
    let floor = ys.start;
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(18))
        .margin(12)
        .x_label_area_size(36)
        .y_label_area_size(64)
        .build_cartesian_2d(-1..2 * groups * w - 1, ys)
        .s()?;
    let names = panel.groups.clone();
    let x_fmt = move |x: &i32| {
        let (g, r) = ((x - bars).div_euclid(2 * w), (x - bars).rem_euclid(2 * w));
        if r == 0 && g >= 0 && (g as usize) < names.len() {
            names[g as usize].clone()
        } else {
            String::new()
        }
    };
    let y_fmt = panel.y_format;
    chart
        .configure_mesh()
        .disable_x_mesh()
        .x_labels((2 * groups * w + 2) as usize)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|y: &f64| y_fmt(*y))
        .label_style(font(13))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .s()?;
    for (k, series) in panel.series.iter().enumerate() {
        let c = colour(k);
        let x = |g: usize| 2 * (g as i32 * w + k as i32);
        chart
            .draw_series(series.values.iter().enumerate().filter_map(|(g, v)| {
                let (mean, _) = (*v)?;
                Some(Rectangle::new(
                    [(x(g), floor), (x(g) + 2, mean)],
                    c.filled(),
                ))
            }))
            .s()?;
        chart
            .draw_series(series.values.iter().enumerate().filter_map(|(g, v)| {
                let (mean, err) = (*v)?;
                (err > 0.0).then(|| {
                    ErrorBar::new_vertical(x(g) + 1, mean - err, mean, mean + err, BLACK, 6)
                })
            }))
            .s()?;
    }
    Ok(())
}
