//! A heatmap with its values written in the cells: the generalization figure (gap to the
//! optimum, training scale by evaluation scale).

use plotters::coord::Shift;
use plotters::prelude::*;

use super::{Figure, Plot, Stringify, font, panels};

#[derive(Debug, Clone, PartialEq)]
pub struct HeatPanel {
    pub title: String,
    /// Row labels, top to bottom.
    pub rows: Vec<String>,
    pub columns: Vec<String>,
    /// `cells[r][c]`.
    pub cells: Vec<Vec<Option<f64>>>,
}

#[derive(Debug, Clone)]
pub struct HeatFigure {
    pub title: String,
    pub row_label: String,
    pub column_label: String,
    pub panels: Vec<HeatPanel>,
    pub format: fn(f64) -> String,
}

impl Figure for HeatFigure {
    fn size(&self) -> (u32, u32) {
        let cols = self
            .panels
            .iter()
            .map(|p| p.columns.len())
            .max()
            .unwrap_or(1) as u32;
        let rows = self.panels.iter().map(|p| p.rows.len()).max().unwrap_or(1) as u32;
        (
            (110 + 84 * cols)
                .max(520)
                .max(super::title_width(&self.title)),
            (150 + 60 * rows) * self.panels.len().max(1) as u32 + 50,
        )
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Plot<()> {
        let areas = panels(root, &self.title, self.panels.len(), 1)?;
        let max = self
            .panels
            .iter()
            .flat_map(|p| p.cells.iter().flatten().flatten())
            .fold(0.0f64, |a, v| a.max(*v));
        for (panel, area) in self.panels.iter().zip(&areas) {
            draw_panel(self, panel, area, max)?;
        }
        Ok(())
    }
}

/// White at 0 to dark red at `max`.
fn shade(v: f64, max: f64) -> RGBColor {
    let t = if max > 0.0 {
        (v / max).clamp(0.0, 1.0)
    } else {
        0.0
    };
    let lerp = |a: f64, b: f64| (a + (b - a) * t).round() as u8;
    RGBColor(lerp(255.0, 165.0), lerp(255.0, 15.0), lerp(255.0, 21.0))
}

fn draw_panel<DB: DrawingBackend>(
    fig: &HeatFigure,
    panel: &HeatPanel,
    area: &DrawingArea<DB, Shift>,
    max: f64,
) -> Plot<()> {
    let (nr, nc) = (panel.rows.len() as i32, panel.columns.len() as i32);
    let mut chart = ChartBuilder::on(area)
        .caption(&panel.title, font(18))
        .margin(12)
        .x_label_area_size(52)
        .y_label_area_size(90)
        .build_cartesian_2d(0..2 * nc, 0..2 * nr)
        .s()?;
    let cols = panel.columns.clone();
    let rows = panel.rows.clone();
    // Cell (r, c) spans x in [2c, 2c + 2] and y in [2(nr - 1 - r), ... + 2]: row 0 on top.
    let x_fmt = move |x: &i32| {
        if x % 2 == 1 {
            cols.get((x / 2) as usize).cloned().unwrap_or_default()
        } else {
            String::new()
        }
    };
    let y_fmt = move |y: &i32| {
        if y % 2 == 1 {
            rows.get((nr - 1 - y / 2) as usize)
                .cloned()
                .unwrap_or_default()
        } else {
            String::new()
        }
    };
    chart
        .configure_mesh()
        .disable_mesh()
        .x_labels((2 * nc + 1) as usize)
        .y_labels((2 * nr + 1) as usize)
        .x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .x_desc(fig.column_label.as_str())
        .axis_desc_style(font(14))
        .label_style(font(13))
        .draw()
        .s()?;
    for (r, row) in panel.cells.iter().enumerate() {
        for (c, v) in row.iter().enumerate() {
            let (x, y) = (2 * c as i32, 2 * (nr - 1 - r as i32));
            let fill = v.map_or(RGBColor(225, 225, 225), |v| shade(v, max));
            chart
                .draw_series([Rectangle::new([(x, y), (x + 2, y + 2)], fill.filled())])
                .s()?;
            let text = v.map_or("-".to_string(), fig.format);
            let dark = v.is_some_and(|v| max > 0.0 && v / max > 0.6);
            let style = font(13).color(if dark { &WHITE } else { &BLACK }).pos(
                plotters::style::text_anchor::Pos::new(
                    plotters::style::text_anchor::HPos::Center,
                    plotters::style::text_anchor::VPos::Center,
                ),
            );
            chart
                .draw_series([Text::new(text, (x + 1, y + 1), style)])
                .s()?;
        }
    }
    // The row axis's name, above the row labels.
    area.draw(&Text::new(fig.row_label.clone(), (8, 30), font(14)))
        .s()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shades_from_white_to_red() {
        assert_eq!(shade(0.0, 5.0), RGBColor(255, 255, 255));
        assert_eq!(shade(5.0, 5.0), RGBColor(165, 15, 21));
        assert_eq!(shade(1.0, 0.0), RGBColor(255, 255, 255));
    }
}
