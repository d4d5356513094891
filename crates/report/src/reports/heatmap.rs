//! The generalization heatmap: each policy's mean gap to the proven optimum, training
//! scale (rows) by evaluation scale (columns), a panel per RL method.

use polars::prelude::DataFrame;

use crate::figures::distinct;
use crate::figures::heatmap::{HeatFigure, HeatPanel};
use crate::report::{Canvas, Frame, Report, Section, figure_body, save_figure};
use crate::summary::{mean_std, summarize, with_gap};
use crate::{ReportError, Result};

/// The generalization heatmap: each policy's mean gap to the proven optimum, training
pub struct Heatmap;

impl Report for Heatmap {
    fn name(&self) -> &'static str {
        "heatmap"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let name = canvas.name;
        let frame = with_gap(frame)?;
        let cells = summarize(&frame, &["method", "policy", "scale"])?;
        let rl: Vec<_> = cells
            .iter()
            .filter(|c| !c.get("policy").is_empty() && !c.reference)
            .collect();
        if rl.is_empty() || rl.iter().all(|c| c.gap_mean.is_none()) {
            return Err(ReportError::Unsuitable {
                report: "heatmap".into(),
                message:
                    "needs RL methods with a policy and the exact method on the same instances"
                        .into(),
            });
        }
        let methods = distinct(rl.iter().map(|c| c.get("method").to_string()));
        let policies = distinct(rl.iter().map(|c| c.get("policy").to_string()));
        let scales = distinct(rl.iter().map(|c| c.get("scale").to_string()));
        // The mean gap of method m's policy p at scale s, where there is one.
        let gap = |m: &str, p: &str, s: &str| {
            rl.iter()
                .find(|c| c.get("method") == m && c.get("policy") == p && c.get("scale") == s)?
                .gap_mean
        };
        let mut diagonal = Vec::new();
        let mut off = Vec::new();
        let panels = methods
            .iter()
            .map(|m| HeatPanel {
                title: format!("{m}: mean gap to the optimum (%)"),
                rows: policies.clone(),
                columns: scales.clone(),
                cells: policies
                    .iter()
                    .map(|p| {
                        scales
                            .iter()
                            .map(|s| {
                                let g = gap(m, p, s)?;
                                if p == s { &mut diagonal } else { &mut off }.push(g);
                                Some(g)
                            })
                            .collect()
                    })
                    .collect(),
            })
            .collect();
        let figure = HeatFigure {
            title: format!(
                "Generalization ({name}): policy trained on (rows), evaluated on (columns)"
            ),
            row_label: "trained on".into(),
            column_label: "evaluated on".into(),
            panels,
            format: |v| format!("{v:.2}"),
        };
        save_figure(canvas, &figure, "heatmap")?;
        // A line per policy and decoder: where it stays within 1% of the optimum, where not.
        let mut lines = Vec::new();
        for m in &methods {
            for p in &policies {
                let gaps: Vec<(&String, f64)> = scales
                    .iter()
                    .filter_map(|s| Some((s, gap(m, p, s)?)))
                    .collect();
                let list = |within: bool| {
                    let picked: Vec<String> = gaps
                        .iter()
                        .filter(|(_, g)| (*g <= GENERALIZES) == within)
                        .map(|(s, g)| format!("{s} ({g:.2}%)"))
                        .collect();
                    picked.join(", ")
                };
                let (within, beyond) = (list(true), list(false));
                let line = match (within.is_empty(), beyond.is_empty()) {
                    (false, true) => {
                        format!("within {GENERALIZES}% of the optimum at every scale: {within}")
                    }
                    (true, false) => {
                        format!("beyond {GENERALIZES}% of the optimum at every scale: {beyond}")
                    }
                    _ => format!(
                        "within {GENERALIZES}% of the optimum at {within}; beyond it at {beyond}"
                    ),
                };
                lines.push(format!("- policy {p}, {m}: {line}"));
            }
        }
        let versus = versus_paper(&diagonal, &off);
        Ok(Section {
            title: "Generalization across scales".into(),
            body: format!(
                "{}\n\nWhere each policy generalizes (mean gap per scale):\n\n{}\n",
                figure_body(
                    "heatmap",
                    "Mean gap of each policy to the proven optimum, training scale by evaluation scale",
                ),
                lines.join("\n")
            ),
            versus,
        })
    }
}

/// The mean gap to the optimum, %, up to which a policy is said to generalize to a scale.
const GENERALIZES: f64 = 1.0;

/// The comparison line: the mean gap where a policy is evaluated on the scale it is named
/// for and elsewhere, or over every cell when no policy is named for an evaluation scale
/// (a mixed-scale policy's name is no scale).
fn versus_paper(diagonal: &[f64], off: &[f64]) -> String {
    let paper = "the paper evaluates only its 10x3 policy on the other scales";
    if diagonal.is_empty() {
        return format!(
            "mean gap {:.2}% over every policy and scale (no policy here is named for an \
             evaluation scale); {paper}",
            mean_std(off).0
        );
    }
    format!(
        "mean gap {:.2}% where the evaluation scale is the training scale, {:.2}% elsewhere; \
         {paper}",
        mean_std(diagonal).0,
        mean_std(off).0
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_comparison_never_averages_an_empty_diagonal() {
        let line = versus_paper(&[], &[1.0, 3.0]);
        assert!(
            line.starts_with("mean gap 2.00% over every policy"),
            "{line}"
        );
        assert!(!line.contains("NaN"));
        let line = versus_paper(&[0.5], &[1.0, 3.0]);
        assert!(line.starts_with("mean gap 0.50% where"), "{line}");
        assert!(line.contains("2.00% elsewhere"), "{line}");
    }
}
