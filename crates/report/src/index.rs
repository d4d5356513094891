//! Every table and figure of a run folder, drawn from its stored frames, and the folder's
//! `README.md` that shows them.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use polars::prelude::DataFrame;
use serde::{Deserialize, Serialize};

use crate::figures::bars::{BarFigure, BarPanel, BarSeries};
use crate::figures::heatmap::{HeatFigure, HeatPanel};
use crate::figures::lines::{Line, LineFigure, LinePanel};
use crate::figures::{distinct, save};
use crate::frames::{f64_values, read_parquet, str_values, write_csv};
use crate::summary::{REFERENCE, ci95, mean_std, summarize, with_gap, with_labels};
use crate::table5::Table5;
use crate::{ReportError, Result};

/// The stored frames of a run folder.
pub const RESULTS: &str = "results.parquet";
pub const CURVES: &str = "curves.parquet";

/// What an experiment asks to be drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ReportKind {
    /// `table5.md` and `table5.csv`.
    Table5,
    /// Learning curves, `fig3.png/svg`.
    Fig3,
    /// The Table 5 comparison as grouped bars, `fig4.png/svg`.
    Fig4,
    /// Combat benefit against the number of UAVs, `fig5.png/svg`.
    Fig5,
    /// Gap to the optimum, training scale by evaluation scale, `heatmap.png/svg`.
    Heatmap,
}

impl ReportKind {
    pub const ALL: [ReportKind; 5] = [
        ReportKind::Table5,
        ReportKind::Fig3,
        ReportKind::Fig4,
        ReportKind::Fig5,
        ReportKind::Heatmap,
    ];

    pub fn name(self) -> &'static str {
        match self {
            ReportKind::Table5 => "table5",
            ReportKind::Fig3 => "fig3",
            ReportKind::Fig4 => "fig4",
            ReportKind::Fig5 => "fig5",
            ReportKind::Heatmap => "heatmap",
        }
    }

    pub fn parse(name: &str) -> Option<ReportKind> {
        ReportKind::ALL.into_iter().find(|k| k.name() == name)
    }

    /// Whether it is drawn from the training curves (else from the solve results).
    fn reads_curves(self) -> bool {
        self == ReportKind::Fig3
    }
}

/// A run folder and what to draw in it.
#[derive(Debug, Clone)]
pub struct Report {
    pub dir: PathBuf,
    /// The experiment's name, for titles.
    pub name: String,
    /// One paragraph: which command, configuration, revision and machine made the frames.
    pub source: String,
    pub kinds: Vec<ReportKind>,
}

/// What was written, for the caller to print.
#[derive(Debug, Clone, Default)]
pub struct RunInfo {
    pub files: Vec<PathBuf>,
}

/// One section of the README.
struct Section {
    title: String,
    /// Markdown: a figure or a table.
    body: String,
    /// One line: how ours compare with the paper.
    versus: String,
}

/// Reads the run folder's frames, rewrites their CSV, draws every report of `report.kinds`
/// and writes the folder's `README.md`. Deterministic: the same frames give the same files.
pub fn write_reports(report: &Report) -> Result<RunInfo> {
    let dir = &report.dir;
    let mut info = RunInfo::default();
    let results = load(dir, RESULTS, "results.csv", &mut info)?;
    let curves = load(dir, CURVES, "curves.csv", &mut info)?;
    let mut sections = Vec::new();
    for &kind in &report.kinds {
        let frame = if kind.reads_curves() {
            curves.as_ref()
        } else {
            results.as_ref()
        };
        let frame = frame.ok_or_else(|| ReportError::Unsuitable {
            report: kind.name().into(),
            message: format!(
                "{} has no {}",
                dir.display(),
                if kind.reads_curves() { CURVES } else { RESULTS }
            ),
        })?;
        let section = match kind {
            ReportKind::Table5 => table5(dir, frame, &report.source, &mut info)?,
            ReportKind::Fig3 => fig3(dir, &report.name, frame, &mut info)?,
            ReportKind::Fig4 => fig4(dir, &report.name, frame, &mut info)?,
            ReportKind::Fig5 => fig5(dir, &report.name, frame, &mut info)?,
            ReportKind::Heatmap => heatmap(dir, &report.name, frame, &mut info)?,
        };
        sections.push(section);
    }
    let readme = dir.join("README.md");
    std::fs::write(
        &readme,
        index(report, &sections, results.as_ref(), curves.as_ref()),
    )
    .map_err(ReportError::io(&readme))?;
    info.files.push(readme);
    Ok(info)
}

/// A stored frame, if the run has it, and its CSV rewritten beside it.
fn load(dir: &Path, parquet: &str, csv: &str, info: &mut RunInfo) -> Result<Option<DataFrame>> {
    let path = dir.join(parquet);
    if !path.exists() {
        return Ok(None);
    }
    let mut frame = read_parquet(&path)?;
    let csv = dir.join(csv);
    write_csv(&mut frame, &csv)?;
    info.files.push(csv);
    Ok(Some(frame))
}

fn figure_body(stem: &str, caption: &str) -> String {
    format!("![{caption}]({stem}.png)\n\n{caption} ([SVG]({stem}.svg))\n")
}

fn table5(dir: &Path, frame: &DataFrame, source: &str, info: &mut RunInfo) -> Result<Section> {
    let table = Table5::new(&with_gap(frame)?)?;
    let md = table.markdown(source);
    let (md_path, csv_path) = (dir.join("table5.md"), dir.join("table5.csv"));
    std::fs::write(&md_path, &md).map_err(ReportError::io(&md_path))?;
    write_csv(&mut table.frame()?, &csv_path)?;
    info.files.extend([md_path, csv_path]);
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

/// `targets` of a scale written `MxN`.
fn targets_of(scale: &str) -> u32 {
    scale
        .split_once('x')
        .and_then(|(_, t)| t.parse().ok())
        .unwrap_or(0)
}

fn fig4(dir: &Path, name: &str, frame: &DataFrame, info: &mut RunInfo) -> Result<Section> {
    let frame = with_labels(&with_gap(frame)?)?;
    let cells = summarize(&frame, &["p_mode", "scale", "label"])?;
    let p_modes = distinct(cells.iter().map(|c| c.get(0).to_string()));
    let methods = distinct(cells.iter().map(|c| c.get(2).to_string()));
    let has_gap = methods.iter().any(|m| m == REFERENCE);
    let formations = distinct(cells.iter().map(|c| targets_of(c.get(1))));
    let mut panels = Vec::new();
    for p in &p_modes {
        let rows: &[bool] = if has_gap { &[false, true] } else { &[false] };
        for &gap in rows {
            for &t in &formations {
                let groups = distinct(
                    cells
                        .iter()
                        .filter(|c| c.get(0) == p && targets_of(c.get(1)) == t)
                        .map(|c| c.get(1).to_string()),
                );
                let series = methods
                    .iter()
                    .filter(|m| !(gap && *m == REFERENCE))
                    .map(|m| BarSeries {
                        label: m.clone(),
                        values: groups
                            .iter()
                            .map(|g| {
                                let c = cells
                                    .iter()
                                    .find(|c| c.get(0) == p && c.get(1) == g && c.get(2) == m)?;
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
        title: format!("Figure 4 ({name}): mean ± std over the instances, per scale and method"),
        rows: panels.len().div_ceil(columns),
        columns,
        panels,
    };
    save(&figure, dir, "fig4")?;
    info.files
        .extend([dir.join("fig4.png"), dir.join("fig4.svg")]);
    let versus = if has_gap {
        let worst = cells
            .iter()
            .filter(|c| c.get(2) != REFERENCE)
            .filter_map(|c| Some((c.gap_mean?, c.get(2).to_string(), c.get(1).to_string())))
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

fn fig5(dir: &Path, name: &str, frame: &DataFrame, info: &mut RunInfo) -> Result<Section> {
    let cells = summarize(
        &with_labels(frame)?,
        &["label", "p_mode", "targets", "uavs"],
    )?;
    let keys = distinct(
        cells
            .iter()
            .map(|c| (c.get(0).to_string(), c.get(1).to_string())),
    );
    let mut peaks = Vec::new();
    let panels: Vec<LinePanel> = keys
        .iter()
        .map(|(m, p)| {
            let mine: Vec<_> = cells
                .iter()
                .filter(|c| c.get(0) == m && c.get(1) == p)
                .collect();
            let formations = distinct(mine.iter().map(|c| c.get(2).to_string()));
            let lines: Vec<Line> = formations
                .iter()
                .map(|t| {
                    let mut points: Vec<(f64, f64, f64)> = mine
                        .iter()
                        .filter(|c| c.get(2) == t)
                        .map(|c| {
                            (
                                c.get(3).parse().unwrap_or(f64::NAN),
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
    save(&figure, dir, "fig5")?;
    info.files
        .extend([dir.join("fig5.png"), dir.join("fig5.svg")]);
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

fn baseline_label(b: &str) -> String {
    match b {
        "none" => "REINFORCE".into(),
        "critic" => "REINFORCE + critic".into(),
        "shared" => "REINFORCE + shared baseline".into(),
        other => other.into(),
    }
}

/// The most points a curve is drawn with.
const MAX_POINTS: usize = 400;

fn fig3(dir: &Path, name: &str, frame: &DataFrame, info: &mut RunInfo) -> Result<Section> {
    let jobs = str_values(frame, "job")?;
    let scales = str_values(frame, "train_scales")?;
    let baselines = str_values(frame, "baseline")?;
    let episode = f64_values(frame, "episode")?;
    let window = f64_values(frame, "episodes_per_update")?;
    let e = f64_values(frame, "sampled_effectiveness")?;
    // Each job's curve, smoothed over one update's batch of episodes (trailing mean).
    let mut by_job: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
    for (i, j) in jobs.iter().enumerate() {
        by_job.entry(j).or_default().push(i);
    }
    // (scales, baseline) -> episode -> smoothed values of the seeds.
    let mut groups: BTreeMap<(String, String), BTreeMap<u64, Vec<f64>>> = BTreeMap::new();
    for rows in by_job.values() {
        let mut rows = rows.clone();
        rows.sort_by(|a, b| {
            episode[*a]
                .unwrap_or(0.0)
                .total_cmp(&episode[*b].unwrap_or(0.0))
        });
        let w = window[rows[0]].unwrap_or(1.0).max(1.0) as usize;
        let values: Vec<f64> = rows.iter().map(|&i| e[i].unwrap_or(f64::NAN)).collect();
        let key = (scales[rows[0]].clone(), baselines[rows[0]].clone());
        let curve = groups.entry(key).or_default();
        for (k, &i) in rows.iter().enumerate() {
            let from = (k + 1).saturating_sub(w);
            let (m, _) = mean_std(&values[from..=k]);
            curve
                .entry(episode[i].unwrap_or(0.0) as u64)
                .or_default()
                .push(m);
        }
    }
    let panel_keys = distinct(groups.keys().map(|k| k.0.clone()));
    let mut finals = Vec::new();
    let panels = panel_keys
        .iter()
        .map(|scale| {
            let lines = groups
                .iter()
                .filter(|(k, _)| &k.0 == scale)
                .map(|((_, b), curve)| {
                    let step = curve.len().div_ceil(MAX_POINTS).max(1);
                    let points: Vec<(f64, f64, f64)> = curve
                        .iter()
                        .enumerate()
                        .filter(|(i, _)| i % step == step - 1 || *i == curve.len() - 1)
                        .map(|(_, (ep, v))| {
                            let (m, s) = mean_std(v);
                            (*ep as f64, m, ci95(s, v.len()))
                        })
                        .collect();
                    let seeds = curve.values().next().map_or(0, |v| v.len());
                    if let Some(last) = points.last() {
                        finals.push(format!(
                            "{} at {scale}: {:.1} after {} episodes ({seeds} seeds)",
                            baseline_label(b),
                            last.1,
                            last.0
                        ));
                    }
                    Line {
                        label: format!("{} ({seeds} seeds)", baseline_label(b)),
                        points,
                    }
                })
                .collect();
            LinePanel {
                title: format!("trained on {scale}"),
                lines,
            }
        })
        .collect();
    let figure = LineFigure {
        title: format!(
            "Figure 3 ({name}): E(S) of the sampled training episodes, batch mean, 95% band over seeds"
        ),
        x_label: "training episode".into(),
        panels,
        mark_peak: false,
        integer_x: true,
    };
    save(&figure, dir, "fig3")?;
    info.files
        .extend([dir.join("fig3.png"), dir.join("fig3.svg")]);
    Ok(Section {
        title: "Figure 3: learning curves".into(),
        body: figure_body(
            "fig3",
            "Combat effectiveness of the training episodes (mean of each update's batch), mean over the seeds with a 95% confidence band",
        ),
        versus: format!(
            "{}; the paper: with the critic ~210 by episode ~300 (10x10) and ~515 by ~150 (50x10), without it converging at ~400 and ~500",
            finals.join("; ")
        ),
    })
}

fn heatmap(dir: &Path, name: &str, frame: &DataFrame, info: &mut RunInfo) -> Result<Section> {
    let frame = with_gap(frame)?;
    let cells = summarize(&frame, &["method", "policy", "scale"])?;
    let rl: Vec<_> = cells
        .iter()
        .filter(|c| !c.get(1).is_empty() && c.get(0) != REFERENCE)
        .collect();
    if rl.is_empty() || rl.iter().all(|c| c.gap_mean.is_none()) {
        return Err(ReportError::Unsuitable {
            report: "heatmap".into(),
            message: "needs RL methods with a policy and the exact method on the same instances"
                .into(),
        });
    }
    let methods = distinct(rl.iter().map(|c| c.get(0).to_string()));
    let policies = distinct(rl.iter().map(|c| c.get(1).to_string()));
    let scales = distinct(rl.iter().map(|c| c.get(2).to_string()));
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
                            let g = rl
                                .iter()
                                .find(|c| c.get(0) == m && c.get(1) == p && c.get(2) == s)?
                                .gap_mean?;
                            if p == s { &mut diagonal } else { &mut off }.push(g);
                            Some(g)
                        })
                        .collect()
                })
                .collect(),
        })
        .collect();
    let figure = HeatFigure {
        title: format!("Generalization ({name}): policy trained on (rows), evaluated on (columns)"),
        row_label: "trained on".into(),
        column_label: "evaluated on".into(),
        panels,
        format: |v| format!("{v:.2}"),
    };
    save(&figure, dir, "heatmap")?;
    info.files
        .extend([dir.join("heatmap.png"), dir.join("heatmap.svg")]);
    let versus = format!(
        "mean gap {:.2}% where the evaluation scale is the training scale, {:.2}% elsewhere; the paper \
         evaluates only its 10x3 policy on the other scales",
        mean_std(&diagonal).0,
        mean_std(&off).0
    );
    Ok(Section {
        title: "Generalization across scales".into(),
        body: figure_body(
            "heatmap",
            "Mean gap of each policy to the proven optimum, training scale by evaluation scale",
        ),
        versus,
    })
}

fn index(
    report: &Report,
    sections: &[Section],
    results: Option<&DataFrame>,
    curves: Option<&DataFrame>,
) -> String {
    let mut md = format!("# {}\n\n{}\n\n", report.name, report.source);
    if !sections.is_empty() {
        md.push_str("How ours compare with the paper:\n\n");
        for s in sections {
            writeln!(md, "- **{}**: {}", s.title, s.versus).unwrap();
        }
    }
    for s in sections {
        write!(md, "\n## {}\n\n{}\n", s.title, s.body).unwrap();
    }
    md.push_str("\n## Files\n\n");
    if let Some(r) = results {
        writeln!(
            md,
            "- `results.parquet`, `results.csv`: {} rows, one per (job, instance, method)",
            r.height()
        )
        .unwrap();
    }
    if let Some(c) = curves {
        writeln!(
            md,
            "- `curves.parquet`, `curves.csv`: {} rows, one per training episode of each training job",
            c.height()
        )
        .unwrap();
    }
    md.push_str(
        "- `manifest.json`: the resolved configuration, git revision, seeds and machine\n\
         - `jobs.jsonl`: every finished job, as it finished (what `--resume` continues from)\n\
         - redraw everything from the frames: `orchestrator report DIR`\n",
    );
    md
}
