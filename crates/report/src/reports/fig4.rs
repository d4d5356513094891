//! Figure 4: the Table 5 comparison as grouped bars with std error bars, one panel per
//! formation and p mode, and a row of gaps to the proven optimum under it.

use polars::prelude::DataFrame;

use crate::Result;
use crate::figures::bars::{BarFigure, BarPanel, BarSeries};
use crate::figures::distinct;
use crate::report::{Canvas, Frame, Report, Section, figure_body, save_figure};
use crate::summary::{summarize, with_gap, with_labels};

/// Figure 4: the Table 5 comparison as grouped bars with std error bars, one panel per
pub struct Fig4;

impl Report for Fig4 {
    fn name(&self) -> &'static str {
        "fig4"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let name = canvas.name;
        let frame = with_labels(&with_gap(frame)?)?;
        let cells = summarize(&frame, &["p_mode", "scale", "label"])?;
        let p_modes = distinct(cells.iter().map(|c| c.get("p_mode").to_string()));
        let methods = distinct(cells.iter().map(|c| c.get("label").to_string()));
        let references = distinct(
            cells
                .iter()
                .filter(|c| c.reference)
                .map(|c| c.get("label").to_string()),
        );
        let has_gap = !references.is_empty();
        let formations = distinct(cells.iter().map(|c| targets_of(c.get("scale"))));
        let mut panels = Vec::new();
        for p in &p_modes {
            let rows: &[bool] = if has_gap { &[false, true] } else { &[false] };
            for &gap in rows {
                for &t in &formations {
                    let groups = distinct(
                        cells
                            .iter()
                            .filter(|c| c.get("p_mode") == p && targets_of(c.get("scale")) == t)
                            .map(|c| c.get("scale").to_string()),
                    );
                    let series = methods
                        .iter()
                        .filter(|m| !(gap && references.contains(m)))
                        .map(|m| BarSeries {
                            label: m.clone(),
                            values: groups
                                .iter()
                                .map(|g| {
                                    let c = cells.iter().find(|c| {
                                        c.get("p_mode") == p
                                            && c.get("scale") == g
                                            && c.get("label") == m
                                    })?;
                                    if gap {
                                        Some((c.gap_mean?, c.gap_std.unwrap_or(0.0)))
                                    } else {
                                        Some((c.mean, c.std))
                                    }
                                })
                                .collect(),
                        })
                        .collect();
                    panels.push(BarPanel {
                        title: if gap {
                            format!("F{t}, gap to optimum (%), p {p}")
                        } else {
                            format!("F{t}, E(S), p {p}")
                        },
                        groups,
                        series,
                        from_zero: gap,
                        y_format: if gap {
                            |y| format!("{y:.1}")
                        } else {
                            |y| format!("{y:.0}")
                        },
                    });
                }
            }
        }
        let columns = formations.len().max(1);
        let figure = BarFigure {
            title: format!(
                "Figure 4 ({name}): mean ± std over the instances, per scale and method"
            ),
            rows: panels.len().div_ceil(columns),
            columns,
            panels,
        };
        save_figure(canvas, &figure, "fig4")?;
        let versus = if has_gap {
            let worst = cells
                .iter()
                .filter(|c| !c.reference)
                .filter_map(|c| {
                    Some((
                        c.gap_mean?,
                        c.get("label").to_string(),
                        c.get("scale").to_string(),
                    ))
                })
                .max_by(|a, b| a.0.total_cmp(&b.0));
            match worst {
                Some((g, m, s)) => format!(
                    "the paper shows E only; here every method is also measured against the proven \
                     optimum: the largest mean gap is {g:.2}% ({m} at {s})"
                ),
                None => "no method besides the exact solver".into(),
            }
        } else {
            "the paper's Figure 4 plots the same means; see Table 5 for the ratios".into()
        };
        Ok(Section {
            title: "Figure 4: the Table 5 comparison".into(),
            body: figure_body(
                "fig4",
                "Mean E(S) ± std per scale and method (top), and the mean gap to the proven optimum ± std (bottom)",
            ),
            versus,
        })
    }
}

/// `targets` of a scale written `MxN`.
fn targets_of(scale: &str) -> u32 {
    scale
        .split_once('x')
        .and_then(|(_, t)| t.parse().ok())
        .unwrap_or(0)
}
