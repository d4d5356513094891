//! `wta.md` and `wta.csv`: the public weapon-target assignment instances (Andersen, Pavlikov
//! and Toffolo, 2022), ours beside the best published result, in the WTA convention: the
//! expected surviving value sum_j v_j - E, lower is better.
//!
//! Per instance: the exact solver's bounds on the surviving value (its solution's value
//! above, its dual bound below), status, time and peak memory (its own, from the process
//! `orchestrator run` runs it in), every other method's value, its gap to the
//! best known value and its time; and, from the `results.csv` beside the instance files
//! (their table: one block per approach), the best known value (the least UB of any
//! approach), the best lower bound and the fastest proof with its approach.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::Path;

use polars::prelude::DataFrame;

use crate::frames::{
    PeakMemory, SearchTally, f64_values, peak_memory_values, search_tally_values, str_values,
    write_csv,
};
use crate::report::{Canvas, Frame, Report, Section};
use crate::summary::format_seconds;
use crate::{ReportError, Result};

pub struct Wta;

/// The best of the published approaches on one instance (surviving values).
#[derive(Debug, Clone, PartialEq)]
pub struct Published {
    pub best_ub: f64,
    pub best_lb: f64,
    /// The fastest proof: seconds and approach.
    pub fastest: Option<(f64, String)>,
}

/// Parses their `results.csv`: blocks that open with `Approach: NAME`, then rows
/// `,W,T,mu,delta,LB,UB,Gap,Time(s)` (Gap `opt` where proven). Keyed `wta_{W}x{T}x{mu}`.
pub fn parse_published(text: &str) -> BTreeMap<String, Published> {
    let mut out: BTreeMap<String, Published> = BTreeMap::new();
    let mut approach = String::new();
    for line in text.lines() {
        if let Some(name) = line.strip_prefix("Approach:") {
            approach = name.trim().to_string();
            continue;
        }
        let f: Vec<&str> = line.split(',').map(str::trim).collect();
        let [_, w, t, mu, _, lb, ub, gap, time] = f[..] else {
            continue;
        };
        let (Ok(lb), Ok(ub), Ok(time)) = (lb.parse::<f64>(), ub.parse::<f64>(), time.parse())
        else {
            continue;
        };
        let entry = out.entry(format!("wta_{w}x{t}x{mu}")).or_insert(Published {
            best_ub: f64::INFINITY,
            best_lb: f64::NEG_INFINITY,
            fastest: None,
        });
        entry.best_ub = entry.best_ub.min(ub);
        entry.best_lb = entry.best_lb.max(lb);
        if gap == "opt" && entry.fastest.as_ref().is_none_or(|f| time < f.0) {
            entry.fastest = Some((time, approach.clone()));
        }
    }
    out
}

/// The exact solver on one instance.
struct ExactCell {
    /// The surviving value of its solution, and its lower bound.
    value: f64,
    lower: Option<f64>,
    status: String,
    seconds: f64,
    /// Its peak memory.
    mib: Option<PeakMemory>,
}

/// A line of `wta.csv`.
struct CsvRow {
    instance: String,
    method: String,
    /// Surviving value, and the exact solver's lower bound on it.
    value: f64,
    lower: Option<f64>,
    seconds: f64,
    status: String,
    work: Option<SearchTally>,
}

/// One instance of the run.
#[derive(Default)]
struct Instance {
    published: Option<Published>,
    exact: Option<ExactCell>,
    /// Every other method: surviving value, seconds, and a search's work.
    others: BTreeMap<String, (f64, f64, Option<SearchTally>)>,
}

impl Report for Wta {
    fn name(&self) -> &'static str {
        "wta"
    }

    fn reads(&self) -> Frame {
        Frame::Results
    }

    fn draw(&self, canvas: &mut Canvas, frame: &DataFrame) -> Result<Section> {
        let unsuitable = |message: String| ReportError::Unsuitable {
            report: "wta".into(),
            message,
        };
        if frame.column("file").is_err() {
            return Err(unsuitable("the run has no instance files".into()));
        }
        let files = str_values(frame, "file")?;
        let methods = str_values(frame, "method")?;
        let e = f64_values(frame, "effectiveness")?;
        let total = f64_values(frame, "total_value")?;
        let upper = f64_values(frame, "upper_bound")?;
        let status = str_values(frame, "status")?;
        let seconds = f64_values(frame, "seconds")?;
        let memory = peak_memory_values(frame)?;
        let work = search_tally_values(frame)?;
        let mut instances: BTreeMap<String, Instance> = BTreeMap::new();
        let mut tables: BTreeMap<String, BTreeMap<String, Published>> = BTreeMap::new();
        for r in 0..files.len() {
            if files[r].is_empty() {
                continue;
            }
            let path = Path::new(&files[r]);
            let name = path
                .file_stem()
                .map_or(files[r].clone(), |s| s.to_string_lossy().into_owned());
            let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
            let table = tables.entry(dir.display().to_string()).or_insert_with(|| {
                std::fs::read_to_string(dir.join("results.csv"))
                    .map(|t| parse_published(&t))
                    .unwrap_or_default()
            });
            let inst = instances.entry(name.clone()).or_default();
            inst.published = table.get(&name).cloned();
            let (Some(e), Some(total), Some(secs)) = (e[r], total[r], seconds[r]) else {
                continue;
            };
            if methods[r] == "exact" {
                let lower = upper[r].map(|u| total - u);
                inst.exact = Some(ExactCell {
                    value: total - e,
                    lower,
                    status: status[r].clone(),
                    seconds: secs,
                    mib: memory[r],
                });
            } else {
                inst.others
                    .insert(methods[r].clone(), (total - e, secs, work[r]));
            }
        }
        if instances.is_empty() {
            return Err(unsuitable(
                "no solve of the run read an instance file".into(),
            ));
        }
        let others: Vec<String> = {
            let mut m: Vec<String> = instances
                .values()
                .flat_map(|i| i.others.keys().cloned())
                .collect();
            m.sort();
            m.dedup();
            m
        };
        let mut md = String::from(
            "| instance | best known | best LB | fastest proof | exact: value | exact: LB | gap | status | time | peak memory |",
        );
        let mut sep = String::from("|---|---|---|---|---|---|---|---|---|---|");
        for m in &others {
            write!(md, " {m} | vs best known | time |").expect("string");
            sep.push_str("---|---|---|");
        }
        md.push('\n');
        md.push_str(&sep);
        md.push('\n');
        let mut csv_rows: Vec<CsvRow> = Vec::new();
        let mut worst: Option<(f64, String, String)> = None;
        for (name, inst) in &instances {
            let p = inst.published.as_ref();
            let known = p.map(|p| p.best_ub);
            let cell = |v: Option<f64>| v.map_or("-".into(), |v| format!("{v:.4}"));
            let fastest = p
                .and_then(|p| p.fastest.as_ref())
                .map_or("not proven".into(), |(t, a)| format!("{t:.1} s ({a})"));
            write!(
                md,
                "| {name} | {} | {} | {fastest} |",
                cell(known),
                cell(p.map(|p| p.best_lb))
            )
            .expect("string");
            match &inst.exact {
                Some(x) => {
                    let gap = x.lower.map(|l| (x.value - l) / x.value.max(1e-12) * 100.0);
                    write!(
                        md,
                        " {:.4} | {} | {} | {} | {} | {} |",
                        x.value,
                        cell(x.lower),
                        gap.map_or("-".into(), |g| format!("{g:.3}%")),
                        x.status,
                        format_seconds(x.seconds),
                        x.mib.map_or("-".into(), |m| m.to_string())
                    )
                    .expect("string");
                    csv_rows.push(CsvRow {
                        instance: name.clone(),
                        method: "exact".into(),
                        value: x.value,
                        lower: x.lower,
                        seconds: x.seconds,
                        status: x.status.clone(),
                        work: None,
                    });
                }
                None => md.push_str(" - | - | - | - | - | - |"),
            }
            for m in &others {
                match inst.others.get(m) {
                    Some(&(value, secs, work)) => {
                        let vs = known.map(|k| (value - k) / k.max(1e-12) * 100.0);
                        if let Some(v) = vs.filter(|&v| worst.as_ref().is_none_or(|w| v > w.0)) {
                            worst = Some((v, m.clone(), name.clone()));
                        }
                        let searched = work.map_or(String::new(), |w| format!(" ({w})"));
                        write!(
                            md,
                            " {value:.4} | {} | {}{searched} |",
                            vs.map_or("-".into(), |v| format!("{v:+.3}%")),
                            format_seconds(secs)
                        )
                        .expect("string");
                        csv_rows.push(CsvRow {
                            instance: name.clone(),
                            method: m.clone(),
                            value,
                            lower: None,
                            seconds: secs,
                            status: String::new(),
                            work,
                        });
                    }
                    None => md.push_str(" - | - | - |"),
                }
            }
            md.push('\n');
        }
        let csv = canvas.dir.join("wta.csv");
        let mut table = polars::df!(
            "instance" => csv_rows.iter().map(|r| r.instance.clone()).collect::<Vec<_>>(),
            "method" => csv_rows.iter().map(|r| r.method.clone()).collect::<Vec<_>>(),
            "surviving_value" => csv_rows.iter().map(|r| r.value).collect::<Vec<_>>(),
            "lower_bound" => csv_rows.iter().map(|r| r.lower).collect::<Vec<_>>(),
            "seconds" => csv_rows.iter().map(|r| r.seconds).collect::<Vec<_>>(),
            "status" => csv_rows.iter().map(|r| r.status.clone()).collect::<Vec<_>>(),
            "search_kicks" => csv_rows.iter().map(|r| r.work.map(|w| w.kicks)).collect::<Vec<_>>(),
            "search_timed_out" => csv_rows
                .iter()
                .map(|r| r.work.map(|w| w.timed_out > 0))
                .collect::<Vec<_>>(),
        )?;
        write_csv(&mut table, &csv)?;
        let path = canvas.dir.join("wta.md");
        let text = format!(
            "# The public WTA instances\n\n{}\n\nSurviving value sum_j v_j - E (lower is \
             better). Best known, best LB and fastest proof: the best of every approach in \
             the published `results.csv` beside the instance files (CPLEX 12.10, one thread, \
             7200 s). Peak memory: the exact solve's own, from a process that ran it alone \
             (the libraries it loads count too); `≤ ... (run)` where it shared the run's \
             process, an upper bound on its own. A time-bounded search's time is followed \
             by its kicks (all its chains' or starts' together) and whether its time limit \
             stopped it (its value then depends on the machine's speed) or it ended on its \
             own.\n\n{md}",
            canvas.source
        );
        std::fs::write(&path, text).map_err(ReportError::io(&path))?;
        canvas.files.extend([path, csv]);
        Ok(Section {
            title: "Public WTA instances".into(),
            body: format!("[wta.md](wta.md), [wta.csv](wta.csv)\n\n{md}"),
            versus: match worst {
                Some((v, m, i)) => {
                    format!("the largest gap to the best known value is {v:+.3}% ({m} on {i})")
                }
                None => "no published value to compare with".into(),
            },
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_the_best_of_every_approach() {
        let text = "Approach: a\n\n,|W|,|T|,\\mi,delta,LB,UB,Gap,Time(s)\n\
                    ,5,10,1,,10.0,12.0,16%,7200.0\n,5,10,2,,3.0,3.0,opt,40.0\n\n\
                    Approach: b_delta_0.1\n,5,10,1,0.1,11.0,11.5,4%,7200.0\n,5,10,2,0.1,3.0,3.0,opt,20.5\n";
        let p = parse_published(text);
        assert_eq!(
            p["wta_5x10x1"],
            Published {
                best_ub: 11.5,
                best_lb: 11.0,
                fastest: None
            }
        );
        assert_eq!(p["wta_5x10x2"].fastest, Some((20.5, "b_delta_0.1".into())));
    }
}
