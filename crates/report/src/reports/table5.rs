//! Table 5 in the paper's layout: per scale and method, mean ± std of E(S) over the
//! instances and the mean solve time, the best non-exact method in bold, the proven optimum
//! and every method's gap to it, and the paper's own numbers (docs/model.md §7) beside ours.
//! One table per `p_mode` when the experiment varies it.

use std::fmt::Write as _;

use polars::prelude::*;

use crate::figures::distinct;
use crate::frames::write_csv;
use crate::paper;
use crate::report::{Canvas, Frame, Report, Section};
use crate::summary::{Summary, format_seconds, summarize, with_gap, with_labels};
use crate::{ReportError, Result};

/// `table5.md` and `table5.csv`.
pub struct Table5;

impl Report for Table5 {
    fn name(&self) -> &'static str {
        "table5"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let table = Table5Cells::new(&with_gap(frame)?)?;
        let md = table.markdown(canvas.source);
        let (md_path, csv_path) = (canvas.dir.join("table5.md"), canvas.dir.join("table5.csv"));
        std::fs::write(&md_path, &md).map_err(ReportError::io(&md_path))?;
        write_csv(&mut table.frame()?, &csv_path)?;
        canvas.files.extend([md_path, csv_path]);
        let body = md
            .split_once('\n')
            .map_or(md.as_str(), |(_, rest)| rest)
            .replace("\n## ", "\n### ");
        Ok(Section {
            title: "Table 5".into(),
            body: format!("[table5.md](table5.md), [table5.csv](table5.csv)\n{body}"),
            versus: table
                .versus_paper()
                .unwrap_or_else(|| "no scale of the paper's Table 5 in this run".into()),
        })
    }
}

/// Key columns of the table's groups (the label is the method, with its policy where the
/// run compares several).
const BY: [&str; 3] = ["p_mode", "scale", "label"];

/// The table's cells, from a frame with the gap column.
pub struct Table5Cells {
    cells: Vec<Summary>,
}

impl Table5Cells {
    pub fn new(frame: &DataFrame) -> Result<Table5Cells> {
        Ok(Table5Cells {
            cells: summarize(&with_labels(frame)?, &BY)?,
        })
    }

    fn p_modes(&self) -> Vec<String> {
        distinct(self.cells.iter().map(|c| c.get("p_mode").to_string()))
    }

    fn scales(&self) -> Vec<String> {
        distinct(self.cells.iter().map(|c| c.get("scale").to_string()))
    }

    fn methods(&self) -> Vec<String> {
        distinct(self.cells.iter().map(|c| c.get("label").to_string()))
    }

    fn cell(&self, p_mode: &str, scale: &str, method: &str) -> Option<&Summary> {
        self.cells.iter().find(|c| {
            c.get("p_mode") == p_mode && c.get("scale") == scale && c.get("label") == method
        })
    }

    /// Whether the method labelled `label` proves the optimum (its rows hold bounds).
    fn is_reference(&self, label: &str) -> bool {
        self.cells
            .iter()
            .any(|c| c.reference && c.get("label") == label)
    }

    /// The best mean among the methods other than the exact solver.
    fn best(&self, p_mode: &str, scale: &str) -> f64 {
        self.cells
            .iter()
            .filter(|c| c.get("p_mode") == p_mode && c.get("scale") == scale && !c.reference)
            .map(|c| c.mean)
            .fold(f64::NEG_INFINITY, f64::max)
    }

    /// `table5.csv`: one row per (p_mode, scale, method).
    pub fn frame(&self) -> Result<DataFrame> {
        let c = &self.cells;
        let paper: Vec<Option<(f64, f64, f64)>> = c
            .iter()
            .map(|s| paper::lookup(s.get("scale"), s.get("label")))
            .collect();
        let key = |k: &str| c.iter().map(|s| s.get(k).to_string()).collect::<Vec<_>>();
        let num = |f: fn(&Summary) -> f64| c.iter().map(f).collect::<Vec<f64>>();
        Ok(DataFrame::new_infer_height(vec![
            Column::new("p_mode".into(), key("p_mode")),
            Column::new("scale".into(), key("scale")),
            Column::new("method".into(), key("label")),
            Column::new(
                "instances".into(),
                c.iter().map(|s| s.n as u32).collect::<Vec<_>>(),
            ),
            Column::new("mean".into(), num(|s| s.mean)),
            Column::new("std".into(), num(|s| s.std)),
            Column::new("seconds".into(), num(|s| s.seconds)),
            Column::new(
                "gap_mean_pct".into(),
                c.iter().map(|s| s.gap_mean).collect::<Vec<_>>(),
            ),
            Column::new(
                "gap_max_pct".into(),
                c.iter().map(|s| s.gap_max).collect::<Vec<_>>(),
            ),
            Column::new(
                "best".into(),
                c.iter()
                    .map(|s| !s.reference && s.mean == self.best(s.get("p_mode"), s.get("scale")))
                    .collect::<Vec<_>>(),
            ),
            Column::new(
                "paper_mean".into(),
                paper.iter().map(|p| p.map(|p| p.0)).collect::<Vec<_>>(),
            ),
            Column::new(
                "paper_std".into(),
                paper.iter().map(|p| p.map(|p| p.1)).collect::<Vec<_>>(),
            ),
            Column::new(
                "paper_seconds".into(),
                paper.iter().map(|p| p.map(|p| p.2)).collect::<Vec<_>>(),
            ),
        ])?)
    }

    /// `table5.md`. `source` says which run and configuration the numbers come from.
    pub fn markdown(&self, source: &str) -> String {
        let methods = self.methods();
        let scales = self.scales();
        let n = self.cells.first().map_or(0, |c| c.n);
        let mut md = format!(
            "# Table 5\n\n{source}\n\nEach cell: mean ± sample std of E(S) over the {n} instances of the scale, \
             then the mean solve time; the best method other than the exact solver in bold.\n"
        );
        for p_mode in self.p_modes() {
            writeln!(md, "\n## E(S), p_mode = {p_mode}\n").unwrap();
            md.push_str("| scale |");
            for m in &methods {
                write!(md, " {m} |").unwrap();
            }
            md.push_str("\n|---|");
            md.push_str(&"---|".repeat(methods.len()));
            md.push('\n');
            for scale in &scales {
                let best = self.best(&p_mode, scale);
                write!(md, "| {scale} |").unwrap();
                for m in &methods {
                    match self.cell(&p_mode, scale, m) {
                        Some(c) => {
                            let text = format!("{:.2} ± {:.2}", c.mean, c.std);
                            let text = if !c.reference && c.mean == best {
                                format!("**{text}**")
                            } else {
                                text
                            };
                            let bad = if c.infeasible > 0 {
                                format!(" ({} infeasible)", c.infeasible)
                            } else {
                                String::new()
                            };
                            write!(md, " {text}, {}{bad} |", format_seconds(c.seconds)).unwrap();
                        }
                        None => md.push_str(" - |"),
                    }
                }
                md.push('\n');
            }
            if self.cells.iter().any(|c| c.reference) {
                self.gap_table(&mut md, &p_mode, &scales, &methods);
            }
            self.paper_table(&mut md, &p_mode, &scales, &methods);
        }
        md
    }

    fn gap_table(&self, md: &mut String, p_mode: &str, scales: &[String], methods: &[String]) {
        let others: Vec<&String> = methods.iter().filter(|m| !self.is_reference(m)).collect();
        write!(
            md,
            "\nGap to the proven optimum (the exact solver's E on the same instance), \
             100 (optimum - E) / optimum: mean (max), p_mode = {p_mode}\n\n| scale | optimum |"
        )
        .unwrap();
        for m in &others {
            write!(md, " {m} |").unwrap();
        }
        md.push_str("\n|---|---|");
        md.push_str(&"---|".repeat(others.len()));
        md.push('\n');
        for scale in scales {
            let opt = self
                .cells
                .iter()
                .find(|c| c.reference && c.get("p_mode") == p_mode && c.get("scale") == scale)
                .map_or("-".to_string(), |c| format!("{:.2}", c.mean));
            write!(md, "| {scale} | {opt} |").unwrap();
            for m in &others {
                match self
                    .cell(p_mode, scale, m)
                    .and_then(|c| Some((c.gap_mean?, c.gap_max?)))
                {
                    Some((mean, max)) => write!(md, " {mean:.3}% ({max:.3}%) |").unwrap(),
                    None => md.push_str(" - |"),
                }
            }
            md.push('\n');
        }
    }

    fn paper_table(&self, md: &mut String, p_mode: &str, scales: &[String], methods: &[String]) {
        let with_paper: Vec<&String> = methods
            .iter()
            .filter(|m| paper::lookup("10x3", m).is_some())
            .collect();
        if with_paper.is_empty() {
            return;
        }
        write!(
            md,
            "\nThe paper's Table 5 (its own instances, not published) beside ours: the paper's \
             mean ± std and time, then ours / paper of the means, p_mode = {p_mode}\n\n| scale |"
        )
        .unwrap();
        for m in &with_paper {
            write!(md, " {m}: paper | ours / paper |").unwrap();
        }
        md.push_str("\n|---|");
        md.push_str(&"---|---|".repeat(with_paper.len()));
        md.push('\n');
        for scale in scales {
            write!(md, "| {scale} |").unwrap();
            for m in &with_paper {
                match (paper::lookup(scale, m), self.cell(p_mode, scale, m)) {
                    (Some((mean, std, t)), Some(c)) => write!(
                        md,
                        " {mean:.2} ± {std:.2}, {} | {:.3} |",
                        format_seconds(t),
                        c.mean / mean
                    )
                    .unwrap(),
                    (Some((mean, std, t)), None) => {
                        write!(md, " {mean:.2} ± {std:.2}, {} | - |", format_seconds(t)).unwrap()
                    }
                    _ => md.push_str(" - | - |"),
                }
            }
            md.push('\n');
        }
    }

    /// One line: how our best non-exact method compares with the paper's best, per scale.
    pub fn versus_paper(&self) -> Option<String> {
        let p_mode = self.p_modes().into_iter().next()?;
        let ratios: Vec<(String, f64)> = self
            .scales()
            .into_iter()
            .filter_map(|scale| {
                let paper_best = paper::TABLE5
                    .iter()
                    .find(|(s, _)| *s == scale)?
                    .1
                    .iter()
                    .map(|c| c.1)
                    .fold(f64::NEG_INFINITY, f64::max);
                Some((scale.clone(), self.best(&p_mode, &scale) / paper_best))
            })
            .collect();
        if ratios.is_empty() {
            return None;
        }
        let (lo, hi) = ratios
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |a, r| {
                (a.0.min(r.1), a.1.max(r.1))
            });
        Some(format!(
            "our best non-exact method reaches {:.3} to {:.3} times the paper's best method's mean E \
             across the {} scales (p_mode = {p_mode}; different instances, same generator)",
            lo,
            hi,
            ratios.len()
        ))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{SolveRow, solve_frame};
    use crate::summary::with_gap;

    fn row(method: &str, seed: u64, e: f64) -> SolveRow {
        crate::frames::tests::row(method, 10, seed, e)
    }

    #[test]
    fn bolds_the_best_non_exact_method_and_shows_gaps_and_the_paper() {
        let rows = vec![
            row("rsa", 1, 100.0),
            row("greedy", 1, 110.0),
            row("exact", 1, 120.0),
        ];
        let t = Table5Cells::new(&with_gap(&solve_frame(&rows).unwrap()).unwrap()).unwrap();
        let md = t.markdown("from a test");
        assert!(md.contains("**110.00 ± 0.00**"), "{md}");
        assert!(!md.contains("**120.00"), "{md}");
        assert!(
            md.contains("| 10x3 | 120.00 | 16.667% (16.667%) | 8.333% (8.333%) |"),
            "{md}"
        );
        assert!(
            md.contains("106.91 ± 7.93"),
            "the paper's RSA at 10x3: {md}"
        );
        let f = t.frame().unwrap();
        assert_eq!(f.height(), 3);
        let best: Vec<Option<bool>> = f.column("best").unwrap().bool().unwrap().iter().collect();
        assert_eq!(best, [Some(false), Some(true), Some(false)]);
    }
}
