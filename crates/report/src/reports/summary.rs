//! A summary of any solve grid, not only the paper's scales: per instance group and method,
//! the count, mean ± std of E, mean B, mean time, the gap to the optimum (mean and max) and
//! the infeasible solutions; `summary.md` and `summary.csv`.

use std::fmt::Write as _;

use polars::prelude::DataFrame;

use crate::frames::write_csv;
use crate::report::{Canvas, Frame, Report, Section};
use crate::summary::{format_seconds, summarize, summary_frame, with_gap, with_labels};
use crate::{ReportError, Result};

/// The groups: every instance parameter a run may vary, then the method.
const BY: [&str; 5] = ["layout", "p_mode", "distance_model", "scale", "label"];

/// `summary.md` and `summary.csv`.
pub struct SummaryTable;

impl Report for SummaryTable {
    fn name(&self) -> &'static str {
        "summary"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let frame = with_labels(&with_gap(frame)?)?;
        // Frames written before a column existed (layout) are grouped without it.
        let by: Vec<&str> = BY.into_iter().filter(|c| frame.column(c).is_ok()).collect();
        let cells = summarize(&frame, &by)?;
        let csv = canvas.dir.join("summary.csv");
        write_csv(&mut summary_frame(&frame, &by)?, &csv)?;
        let mut md = String::from("| ");
        md.push_str(&by.join(" | "));
        md.push_str(" | n | E | B | time | gap % mean (max) | infeasible |\n|");
        md.push_str(&"---|".repeat(by.len() + 6));
        md.push('\n');
        for c in &cells {
            let gap = match (c.gap_mean, c.gap_max) {
                (Some(m), Some(x)) if !c.reference => format!("{m:.3} ({x:.3})"),
                // The reference stopped at its time limit somewhere: its gap is to its bound.
                (Some(m), Some(x)) if x > 0.0 => format!("bound: {m:.3} ({x:.3})"),
                _ if c.reference => "optimum".into(),
                _ => "-".into(),
            };
            let keys: Vec<&str> = by.iter().map(|k| c.get(k)).collect();
            writeln!(
                md,
                "| {} | {} | {:.2} ± {:.2} | {:.2} | {} | {gap} | {} |",
                keys.join(" | "),
                c.n,
                c.mean,
                c.std,
                c.benefit_mean,
                format_seconds(c.seconds),
                c.infeasible
            )
            .expect("writing to a string");
        }
        let path = canvas.dir.join("summary.md");
        let text = format!("# Summary\n\n{}\n\n{md}", canvas.source);
        std::fs::write(&path, text).map_err(ReportError::io(&path))?;
        canvas.files.extend([path, csv]);
        let infeasible: usize = cells.iter().map(|c| c.infeasible).sum();
        let worst = cells
            .iter()
            .filter(|c| !c.reference)
            .filter_map(|c| Some((c.gap_mean?, c.get("label"), c.get("scale"))))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        Ok(Section {
            title: "Summary".into(),
            body: format!("[summary.md](summary.md), [summary.csv](summary.csv)\n\n{md}"),
            versus: match worst {
                Some((g, m, s)) => format!(
                    "the largest mean gap to the optimum is {g:.3}% ({m} at {s}); \
                     {infeasible} infeasible solutions"
                ),
                None => format!("no optimum in this run; {infeasible} infeasible solutions"),
            },
        })
    }
}
