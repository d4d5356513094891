//! Figure 5: the combat benefit B(S, U) against the number of UAVs, a curve per formation
//! with its 95% band and its peak marked, a panel per method and p mode.

use polars::prelude::DataFrame;

use crate::Result;
use crate::figures::distinct;
use crate::figures::lines::{Line, LineFigure, LinePanel};
use crate::report::{Canvas, Frame, Report, Section, figure_body, save_figure};
use crate::summary::{ci95, summarize, with_labels};

/// Figure 5: the combat benefit B(S, U) against the number of UAVs, a curve per formation
pub struct Fig5;

impl Report for Fig5 {
    fn name(&self) -> &'static str {
        "fig5"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let name = canvas.name;
        let cells = summarize(
            &with_labels(frame)?,
            &["label", "p_mode", "targets", "uavs"],
        )?;
        let keys = distinct(
            cells
                .iter()
                .map(|c| (c.get("label").to_string(), c.get("p_mode").to_string())),
        );
        let mut peaks = Vec::new();
        let panels: Vec<LinePanel> = keys
            .iter()
            .map(|(m, p)| {
                let mine: Vec<_> = cells
                    .iter()
                    .filter(|c| c.get("label") == m && c.get("p_mode") == p)
                    .collect();
                let formations = distinct(mine.iter().map(|c| c.get("targets").to_string()));
                let lines: Vec<Line> = formations
                    .iter()
                    .map(|t| {
                        let mut points: Vec<(f64, f64, f64)> = mine
                            .iter()
                            .filter(|c| c.get("targets") == t)
                            .map(|c| {
                                (
                                    c.get("uavs").parse().unwrap_or(f64::NAN),
                                    c.benefit_mean,
                                    ci95(c.benefit_std, c.n),
                                )
                            })
                            .collect();
                        points.sort_by(|a, b| a.0.total_cmp(&b.0));
                        Line {
                            label: format!("F{t}"),
                            points,
                        }
                    })
                    .collect();
                let at: Vec<String> = lines
                    .iter()
                    .filter_map(|l: &Line| Some(format!("{} at M = {}", l.label, l.peak()?.0)))
                    .collect();
                peaks.push(format!("{m}, p {p}: {}", at.join(", ")));
                LinePanel {
                    title: format!("{m}, p {p}"),
                    lines,
                }
            })
            .collect();
        let figure = LineFigure {
            title: format!("Figure 5 ({name}): combat benefit B(S, U), mean and 95% band"),
            x_label: "number of UAVs M".into(),
            panels,
            mark_peak: true,
            integer_x: true,
        };
        save_figure(canvas, &figure, "fig5")?;
        Ok(Section {
            title: "Figure 5: combat benefit against the swarm size".into(),
            body: figure_body(
                "fig5",
                "B(S, U) = E(S) - C(U) against the number of UAVs, a curve per formation, the peak marked",
            ),
            versus: format!(
                "peaks: {}; the paper's peak near M = 20 (F3), 40 (F6) and 60 (F10)",
                peaks.join("; ")
            ),
        })
    }
}
