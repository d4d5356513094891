//! How each method scales: its mean time per instance and its mean gap to the best bound
//! against the instance size (UAVs x targets), on log-log axes, a row of panels per distance
//! model; `scaling.png`/`.svg`, and `scaling.md`/`.csv` with the figures in numbers and the
//! peak memory: a solve's own where it had a process of its own (the exact solver's), else
//! its run process's, an upper bound marked `≤ ... (run)`.
//!
//! The gap is to the exact solver's value where it proved it optimal and to its upper bound
//! where it stopped at its limit ([`with_gap`]); the exact solver's own gap is then its bound
//! gap.

use std::collections::HashMap;
use std::fmt::Write as _;

use polars::prelude::DataFrame;

use crate::figures::distinct;
use crate::figures::lines::Line;
use crate::figures::loglog::{LogLogFigure, LogLogPanel};
use crate::frames::{
    PeakMemory, SearchTally, peak_memory_values, search_tally_values, text_values, write_csv,
};
use crate::report::{Canvas, Frame, Report, Section, figure_body, save_figure};
use crate::summary::{Summary, format_seconds, summarize, summary_frame, with_gap, with_labels};
use crate::{ReportError, Result};

/// The groups: the distance model, the size, the method.
const BY: [&str; 4] = ["distance_model", "uavs", "targets", "label"];

/// Gaps below this (percent) are drawn on it: a log axis has no 0.
const GAP_FLOOR: f64 = 1e-5;

pub struct Scaling;

/// A group's size: UAVs x targets.
fn pairs(c: &Summary) -> f64 {
    let n = |k| c.get(k).parse::<f64>().unwrap_or(f64::NAN);
    n("uavs") * n("targets")
}

/// Each row's group: its values of [`BY`].
fn group_keys(frame: &DataFrame) -> Result<Vec<Vec<String>>> {
    let columns: Vec<Vec<String>> = BY
        .iter()
        .map(|c| text_values(frame, c))
        .collect::<Result<_>>()?;
    Ok((0..frame.height())
        .map(|i| columns.iter().map(|k| k[i].clone()).collect())
        .collect())
}

/// Each group's values merged, keyed by the group's values of [`BY`]; rows without a value
/// are left out.
fn by_group<T>(
    frame: &DataFrame,
    values: Vec<Option<T>>,
    merge: impl Fn(&mut T, T),
) -> Result<HashMap<Vec<String>, T>> {
    let mut out: HashMap<Vec<String>, T> = HashMap::new();
    for (key, value) in group_keys(frame)?.into_iter().zip(values) {
        let Some(value) = value else { continue };
        match out.entry(key) {
            std::collections::hash_map::Entry::Occupied(mut e) => merge(e.get_mut(), value),
            std::collections::hash_map::Entry::Vacant(e) => {
                e.insert(value);
            }
        }
    }
    Ok(out)
}

impl Report for Scaling {
    fn name(&self) -> &'static str {
        "scaling"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let frame = with_labels(&with_gap(frame)?)?;
        let cells = summarize(&frame, &BY)?;
        // The largest peak memory of each group, and its searches' work together.
        let memory = by_group(&frame, peak_memory_values(&frame)?, |m, p| *m = m.max(p))?;
        let work = by_group(&frame, search_tally_values(&frame)?, SearchTally::add)?;
        let csv = canvas.dir.join("scaling.csv");
        write_csv(&mut summary_frame(&frame, &BY)?, &csv)?;
        let models = distinct(cells.iter().map(|c| c.get("distance_model").to_string()));
        let labels = distinct(cells.iter().map(|c| c.get("label").to_string()));
        let curve = |model: &str, label: &str, y: &dyn Fn(&Summary) -> Option<f64>| {
            let mut points: Vec<(f64, f64, f64)> = cells
                .iter()
                .filter(|c| c.get("distance_model") == model && c.get("label") == label)
                .filter_map(|c| Some((pairs(c), y(c)?, 0.0)))
                .collect();
            points.sort_by(|a, b| a.0.total_cmp(&b.0));
            Line {
                label: label.to_string(),
                points,
            }
        };
        let mut panels = Vec::new();
        for m in &models {
            panels.push(LogLogPanel {
                title: format!("time, {m}"),
                x_label: "UAVs x targets".into(),
                y_label: "seconds per instance".into(),
                floor: 1e-6,
                lines: labels
                    .iter()
                    .map(|l| curve(m, l, &|c| Some(c.seconds)))
                    .collect(),
            });
            panels.push(LogLogPanel {
                title: format!("gap to the best bound, {m}"),
                x_label: "UAVs x targets".into(),
                y_label: "mean gap, %".into(),
                floor: GAP_FLOOR,
                lines: labels
                    .iter()
                    .map(|l| curve(m, l, &|c| c.gap_mean))
                    .collect(),
            });
        }
        let figure = LogLogFigure {
            title: format!("{}: time and gap against the instance size", canvas.name),
            panels,
            columns: 2,
        };
        save_figure(canvas, &figure, "scaling")?;

        let mut md = String::from(
            "| distance model | scale | method | n | time | gap % mean (max) | peak memory | search |\n\
             |---|---|---|---|---|---|---|---|\n",
        );
        for c in &cells {
            let key: Vec<String> = BY.iter().map(|k| c.get(k).to_string()).collect();
            let gap = match (c.gap_mean, c.gap_max) {
                (Some(m), Some(x)) => format!("{m:.4} ({x:.4})"),
                _ => "-".into(),
            };
            let mib = memory.get(&key).map_or("-".into(), PeakMemory::to_string);
            let search = work.get(&key).map_or("-".into(), SearchTally::to_string);
            writeln!(
                md,
                "| {} | {}x{} | {} | {} | {} | {gap} | {mib} | {search} |",
                c.get("distance_model"),
                c.get("uavs"),
                c.get("targets"),
                c.get("label"),
                c.n,
                format_seconds(c.seconds),
            )
            .expect("writing to a string");
        }
        let path = canvas.dir.join("scaling.md");
        let text = format!(
            "# Time and gap against the instance size\n\n{}\n\nThe gap is to the exact \
             solver's proven optimum, or to its upper bound where it stopped at its time \
             limit (its own row then shows its bound gap). Peak memory is the largest peak \
             resident memory of a group's solves: the exact solver's own, from a process that \
             ran the solve alone (the libraries it loads count too), the others' \
             marked `≤ ... (run)`, the run's process's when the solve ended, an upper bound \
             on the solve's own. Search: a time-bounded search's mean kicks per solve (all \
             its chains' or starts' together) and how many of its solves its time limit \
             stopped, whose values then depend on the machine's speed.\n\n{md}",
            canvas.source
        );
        std::fs::write(&path, text).map_err(ReportError::io(&path))?;
        canvas.files.extend([path, csv]);

        // The largest size: the closest method, and the fastest within 0.01% of the bound.
        let largest = cells.iter().map(pairs).fold(f64::NEG_INFINITY, f64::max);
        let at_largest: Vec<&Summary> = cells
            .iter()
            .filter(|c| pairs(c) == largest && !c.reference && c.gap_mean.is_some())
            .collect();
        let closest = at_largest
            .iter()
            .min_by(|a, b| a.gap_mean.unwrap().total_cmp(&b.gap_mean.unwrap()));
        let fastest_close = at_largest
            .iter()
            .filter(|c| c.gap_max.is_some_and(|g| g <= 0.01))
            .min_by(|a, b| a.seconds.total_cmp(&b.seconds));
        let describe = |c: &Summary| {
            format!(
                "{} ({}, mean gap {:.4}%, max {:.4}%, {} per instance)",
                c.get("label"),
                c.get("distance_model"),
                c.gap_mean.unwrap_or(f64::NAN),
                c.gap_max.unwrap_or(f64::NAN),
                format_seconds(c.seconds)
            )
        };
        let versus = match (closest, fastest_close) {
            (Some(c), Some(f)) => format!(
                "at the largest size the closest method is {}; the fastest within 0.01% of \
                 the bound on every instance is {}",
                describe(c),
                describe(f)
            ),
            (Some(c), None) => format!(
                "at the largest size the closest method is {}; none is within 0.01% of the \
                 bound on every instance",
                describe(c)
            ),
            _ => "no bound in this run: gaps are not known".into(),
        };
        Ok(Section {
            title: "Time and gap against the instance size".into(),
            body: format!(
                "{}\n[scaling.md](scaling.md), [scaling.csv](scaling.csv)\n\n{md}",
                figure_body(
                    "scaling",
                    "mean time per instance and mean gap to the best bound against UAVs x \
                     targets, log-log (gaps below 1e-5 % drawn at 1e-5 %)"
                )
            ),
            versus,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::solve_frame;
    use crate::frames::tests::row;

    #[test]
    fn draws_time_and_gap_per_size_and_names_the_closest_method() {
        let mut rows = Vec::new();
        for (uavs, seed) in [(10u32, 1u64), (20, 2)] {
            let mut exact = row("exact", uavs, seed, 100.0);
            exact.status = Some("time_limit".into());
            exact.upper_bound = Some(101.0);
            exact.peak_rss_mib = Some(64.0 * uavs as f64);
            exact.peak_rss_of = Some("solve".into());
            let mut greedy = row("greedy", uavs, seed, 90.0);
            greedy.peak_rss_mib = Some(500.0);
            let mut vlsn = row("vlsn", uavs, seed, 100.995);
            (vlsn.search_kicks, vlsn.search_timed_out) = (Some(100 * seed), Some(seed == 2));
            rows.extend([exact, greedy, vlsn]);
        }
        let frame = solve_frame(&rows).unwrap();
        let dir = tempfile::tempdir().unwrap();
        let mut files = Vec::new();
        let mut canvas = Canvas {
            dir: dir.path(),
            name: "t",
            source: "test rows",
            files: &mut files,
        };
        let section = Scaling.draw(&mut canvas, &frame).unwrap();
        for f in ["scaling.png", "scaling.svg", "scaling.md", "scaling.csv"] {
            assert!(dir.path().join(f).is_file(), "{f}");
        }
        let md = std::fs::read_to_string(dir.path().join("scaling.md")).unwrap();
        assert!(md.contains("| 20x3 | exact | 1 |"), "{md}");
        assert!(md.contains("| 1280 MiB |"), "{md}");
        assert!(md.contains("| ≤ 500 MiB (run) |"), "{md}");
        assert!(md.contains("| 200 kicks, time limit |"), "{md}");
        assert!(md.contains("| 100 kicks, ended |"), "{md}");
        assert!(
            section.versus.contains("closest method is vlsn"),
            "{}",
            section.versus
        );
        assert!(
            section.versus.contains("fastest within 0.01%"),
            "{}",
            section.versus
        );
    }
}
