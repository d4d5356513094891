//! Figure 3: learning curves, the sampled training episodes' E as each update's batch mean,
//! the mean over seeds with a 95% Student-t band, a panel per training scale.

use std::collections::BTreeMap;

use polars::prelude::DataFrame;

use crate::Result;
use crate::figures::distinct;
use crate::figures::lines::{Line, LineFigure, LinePanel};
use crate::frames::{f64_values, str_values};
use crate::report::{Canvas, Frame, Report, Section, figure_body, save_figure};
use crate::summary::{ci95, mean_std};

/// Figure 3: learning curves, the sampled training episodes' E as each update's batch mean,
pub struct Fig3;

impl Report for Fig3 {
    fn name(&self) -> &'static str {
        "fig3"
    }

    fn reads(&self) -> Frame {
        Frame::Curves
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let name = canvas.name;
        let jobs = str_values(frame, "job")?;
        let scales = str_values(frame, "train_scales")?;
        let baselines = str_values(frame, "baseline")?;
        // Runs made before the precision column trained in f32.
        let precisions = str_values(frame, "precision")
            .unwrap_or_else(|_| vec!["f32".to_string(); frame.height()]);
        // And before the step fraction, on every step.
        let fractions: Vec<String> = f64_values(frame, "step_fraction")
            .map(|v| v.iter().map(|q| q.unwrap_or(1.0).to_string()).collect())
            .unwrap_or_else(|_| vec!["1".to_string(); frame.height()]);
        let episode = f64_values(frame, "episode")?;
        let window = f64_values(frame, "episodes_per_update")?;
        let e = f64_values(frame, "sampled_effectiveness")?;
        // Each job's curve, smoothed over one update's batch of episodes (trailing mean).
        let mut by_job: BTreeMap<&str, Vec<usize>> = BTreeMap::new();
        for (i, j) in jobs.iter().enumerate() {
            by_job.entry(j).or_default().push(i);
        }
        // (scales, baseline, precision and step fraction) -> episode -> smoothed values of
        // the seeds. The precision and the step fraction are named only where they vary.
        let both = distinct(precisions.iter().cloned()).len() > 1;
        let sampled = distinct(fractions.iter().cloned()).len() > 1;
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
            let mut series = baseline_label(&baselines[rows[0]]);
            if both {
                series = format!("{series}, {}", precisions[rows[0]]);
            }
            if sampled {
                series = format!("{series}, steps x{}", fractions[rows[0]]);
            }
            let key = (scales[rows[0]].clone(), series);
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
                                "{b} at {scale}: {:.1} after {} episodes ({seeds} seeds)",
                                last.1, last.0
                            ));
                        }
                        Line {
                            label: format!("{b} ({seeds} seeds)"),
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
        save_figure(canvas, &figure, "fig3")?;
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
