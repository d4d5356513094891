//! Curves with confidence bands, a panel per group: Figure 3 (learning curves) and
//! Figure 5 (combat benefit against the number of UAVs).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, Plot, Stringify, colour, font, legend_and_panels, padded};

/// One curve: (x, mean, half-width of its band) in x order.
#[derive(Debug, Clone, PartialEq)]
pub struct Line {
    pub label: String,
    pub points: Vec<(f64, f64, f64)>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LinePanel {
    pub title: String,
    pub lines: Vec<Line>,
}

#[derive(Debug, Clone, PartialEq)]
pub struct LineFigure {
    pub title: String,
    pub x_label: String,
    pub panels: Vec<LinePanel>,
    /// Mark each curve's highest mean and its x.
    pub mark_peak: bool,
    /// Whether x values are integers (printed without decimals).
    pub integer_x: bool,
}

impl Line {
    /// The point with the highest mean.
    pub fn peak(&self) -> Option<(f64, f64, f64)> {
        self.points
            .iter()
            .copied()
            .filter(|p| p.1.is_finite())
            .max_by(|a, b| a.1.total_cmp(&b.1))
    }
}

impl LineFigure {
    fn columns(&self) -> usize {
        self.panels.len().clamp(1, 2)
    }

    fn rows(&self) -> usize {
        self.panels.len().div_ceil(self.columns()).max(1)
    }
}

impl Figure for LineFigure {
    fn size(&self) -> (u32, u32) {
        panels_size(&self.title, self.rows(), self.columns())
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Plot<()> {
        let labels = legend_of(self.panels.first().map(|p| &p.lines[..]));
        let areas = legend_and_panels(root, &self.title, &labels, self.rows(), self.columns())?;
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(self, panel, area)?;
        }
        Ok(())
    }
}

/// The size of a figure of `rows` x `columns` panels of lines under its title and legend.
pub fn panels_size(title: &str, rows: usize, columns: usize) -> (u32, u32) {
    (
        (560 * columns.max(1) as u32 + 40).max(super::title_width(title)),
        420 * rows.max(1) as u32 + 84,
    )
}

/// The legend of panels that share their lines: the labels of the first panel's.
pub fn legend_of(lines: Option<&[Line]>) -> Vec<String> {
    lines
        .unwrap_or_default()
        .iter()
        .map(|l| l.label.clone())
        .collect()
}

fn draw_panel<DB: DrawingBackend>(
    fig: &LineFigure,
    panel: &LinePanel,
    area: &DrawingArea<DB, Shift>,
) -> Plot<()> {
    let points = || panel.lines.iter().flat_map(|l| l.points.iter());
    let (x0, x1) = points().fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
        (a.0.min(p.0), a.1.max(p.0))
    });
    let (y0, y1) = points()
        .filter(|p| p.1.is_finite())
        .fold((f64::INFINITY, f64::NEG_INFINITY), |a, p| {
            (a.0.min(p.1 - p.2), a.1.max(p.1 + p.2))
        });
    let right = x0 + 0.8 * (x1 - x0);
    let xs = padded(x0, x1, 0.02);
    let ys = padded(y0, y1, 0.08);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(18))
        .margin(12)
        .x_label_area_size(48)
        .y_label_area_size(64)
        .build_cartesian_2d(xs, ys)
        .s()?;
    let integer = fig.integer_x;
    let x_fmt = move |x: &f64| {
        if integer {
            format!("{x:.0}")
        } else {
            format!("{x}")
        }
    };
    chart
        .configure_mesh()
        .x_desc(fig.x_label.as_str())
        .axis_desc_style(font(15))
        .label_style(font(13))
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&|y: &f64| format!("{y:.0}"))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .s()?;
    for (i, line) in panel.lines.iter().enumerate() {
        let c = colour(i);
        let band: Vec<(f64, f64)> = line
            .points
            .iter()
            .map(|p| (p.0, p.1 + p.2))
            .chain(line.points.iter().rev().map(|p| (p.0, p.1 - p.2)))
            .collect();
        chart
            .draw_series(std::iter::once(Polygon::new(band, c.mix(0.2).filled())))
            .s()?;
        chart
            .draw_series(LineSeries::new(
                line.points.iter().map(|p| (p.0, p.1)),
                c.stroke_width(2),
            ))
            .s()?;
        if let Some((x, y, _)) = line.peak().filter(|_| fig.mark_peak) {
            // The label goes left of a peak near the right edge, so it is not clipped.
            let dx = if x > right { -70 } else { 6 };
            chart
                .draw_series([EmptyElement::at((x, y))
                    + Circle::new((0, 0), 5, c.filled())
                    + Text::new(format!("peak {}", x_fmt(&x)), (dx, -18), font(13))])
                .s()?;
        }
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn peak_is_the_highest_mean() {
        let l = Line {
            label: "F3".into(),
            points: vec![(5.0, 1.0, 0.1), (10.0, 3.0, 0.1), (15.0, 2.0, 0.1)],
        };
        assert_eq!(l.peak(), Some((10.0, 3.0, 0.1)));
    }
}
