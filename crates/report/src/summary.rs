//! Aggregates of the solve frame, computed with Polars: mean ± std of E and B, mean time
//! and the gap to the proven optimum, per group of grid parameters.

use std::collections::HashMap;

use polars::prelude::*;

use crate::Result;
use crate::frames::{f64_values, str_values, text_values};

/// The frame with `optimum` and `gap` ((optimum - E) / optimum, in percent) columns added.
/// The optimum of an instance is the E of the row that proves bounds on it (a `status`, from
/// the exact solver), where there is one: the reference every other method is measured
/// against, found by what the row holds, not by its method's name. Where that row stopped
/// at its time limit, the reference is its upper bound, so gaps are to the best bound.
pub fn with_gap(frame: &DataFrame) -> Result<DataFrame> {
    let instances = str_values(frame, "instance")?;
    let proven = str_values(frame, "status")?;
    let e = f64_values(frame, "effectiveness")?;
    let upper = f64_values(frame, "upper_bound")?;
    let optimum: HashMap<&str, f64> = instances
        .iter()
        .zip(&proven)
        .zip(e.iter().zip(&upper))
        .filter(|((_, s), _)| !s.is_empty())
        .filter_map(|((i, s), (e, u))| {
            let reference = if s == "time_limit" { u.or(*e) } else { *e };
            reference.map(|r| (i.as_str(), r))
        })
        .collect();
    let opt: Vec<Option<f64>> = instances
        .iter()
        .map(|i| optimum.get(i.as_str()).copied())
        .collect();
    let gap: Vec<Option<f64>> = opt
        .iter()
        .zip(&e)
        .map(|(o, e)| Some(100.0 * (o.as_ref()? - e.as_ref()?) / o.as_ref()?))
        .collect();
    let mut out = frame.clone();
    out.with_column(Column::new("optimum".into(), opt))?;
    out.with_column(Column::new("gap".into(), gap))?;
    Ok(out)
}

/// The frame with a `label` column: the method, and its policy in brackets where the
/// frame has RL rows of more than one policy (so their results are not pooled).
pub fn with_labels(frame: &DataFrame) -> Result<DataFrame> {
    let methods = str_values(frame, "method")?;
    let policies = str_values(frame, "policy")?;
    let mut distinct: Vec<&str> = policies
        .iter()
        .map(String::as_str)
        .filter(|p| !p.is_empty())
        .collect();
    distinct.sort();
    distinct.dedup();
    let labels: Vec<String> = methods
        .iter()
        .zip(&policies)
        .map(|(m, p)| {
            if distinct.len() > 1 && !p.is_empty() {
                format!("{m} [{p}]")
            } else {
                m.clone()
            }
        })
        .collect();
    let mut out = frame.clone();
    out.with_column(Column::new("label".into(), labels))?;
    Ok(out)
}

/// One group of the summary.
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// The group's key columns and their values, as text, in the order of `by`.
    pub key: Vec<(String, String)>,
    /// Whether the group's rows prove bounds: they are the optimum the gaps are measured to.
    pub reference: bool,
    pub n: usize,
    pub mean: f64,
    pub std: f64,
    pub benefit_mean: f64,
    pub benefit_std: f64,
    pub seconds: f64,
    /// Mean and max gap to the optimum, percent, where the optimum is known.
    pub gap_mean: Option<f64>,
    pub gap_std: Option<f64>,
    pub gap_max: Option<f64>,
    pub infeasible: usize,
}

impl Summary {
    /// The group's value of key column `column`.
    ///
    /// # Panics
    /// When `column` is not one the summary was grouped by: a report's own mistake.
    pub fn get(&self, column: &str) -> &str {
        self.key
            .iter()
            .find(|(c, _)| c == column)
            .map(|(_, v)| v.as_str())
            .unwrap_or_else(|| panic!("the summary is not grouped by `{column}`"))
    }
}

/// The frame grouped by `by` (groups in order of first appearance), with `n`, `mean`,
/// `std` (sample), `benefit_mean`, `benefit_std`, `seconds`, `gap_mean`, `gap_std`, `gap_max` and
/// `infeasible` and `reference` (rows with a proof `status`) per group (the `gap` column of
/// [`with_gap`] is added when missing).
pub fn summary_frame(frame: &DataFrame, by: &[&str]) -> Result<DataFrame> {
    let keys: Vec<Expr> = by.iter().map(|c| col(*c)).collect();
    let frame = if frame.column("gap").is_ok() {
        frame.clone()
    } else {
        with_gap(frame)?
    };
    Ok(frame
        .lazy()
        .group_by_stable(keys)
        .agg([
            col("effectiveness").count().alias("n"),
            col("effectiveness").mean().alias("mean"),
            col("effectiveness").std(1).alias("std"),
            col("benefit").mean().alias("benefit_mean"),
            col("benefit").std(1).alias("benefit_std"),
            col("seconds").mean().alias("seconds"),
            col("gap").mean().alias("gap_mean"),
            col("gap").std(1).alias("gap_std"),
            col("gap").max().alias("gap_max"),
            col("feasible")
                .not()
                .cast(DataType::UInt32)
                .sum()
                .alias("infeasible"),
            col("status")
                .is_not_null()
                .cast(DataType::UInt32)
                .sum()
                .alias("reference"),
        ])
        .collect()?)
}

/// [`summary_frame`] as plain rows.
pub fn summarize(frame: &DataFrame, by: &[&str]) -> Result<Vec<Summary>> {
    let s = summary_frame(frame, by)?;
    let keys: Vec<Vec<String>> = by
        .iter()
        .map(|c| text_values(&s, c))
        .collect::<Result<_>>()?;
    let num = |name: &str| f64_values(&s, name);
    let (n, mean, std) = (num("n")?, num("mean")?, num("std")?);
    let (bm, bs, secs) = (num("benefit_mean")?, num("benefit_std")?, num("seconds")?);
    let (gm, gs, gx) = (num("gap_mean")?, num("gap_std")?, num("gap_max")?);
    let bad = num("infeasible")?;
    let proven = num("reference")?;
    Ok((0..s.height())
        .map(|i| Summary {
            key: by
                .iter()
                .zip(&keys)
                .map(|(c, k)| (c.to_string(), k[i].clone()))
                .collect(),
            reference: proven[i].unwrap_or(0.0) > 0.0,
            n: n[i].unwrap_or(0.0) as usize,
            mean: mean[i].unwrap_or(f64::NAN),
            std: std[i].unwrap_or(0.0),
            benefit_mean: bm[i].unwrap_or(f64::NAN),
            benefit_std: bs[i].unwrap_or(0.0),
            seconds: secs[i].unwrap_or(0.0),
            gap_mean: gm[i],
            gap_std: gs[i],
            gap_max: gx[i],
            infeasible: bad[i].unwrap_or(0.0) as usize,
        })
        .collect())
}

/// Half the width of a 95% confidence interval of the mean of `n` samples with sample
/// standard deviation `std` (Student's t).
pub fn ci95(std: f64, n: usize) -> f64 {
    if n < 2 {
        return 0.0;
    }
    // Two-sided 97.5% quantiles of Student's t for 1..=30 degrees of freedom.
    const T: [f64; 30] = [
        12.706, 4.303, 3.182, 2.776, 2.571, 2.447, 2.365, 2.306, 2.262, 2.228, 2.201, 2.179, 2.160,
        2.145, 2.131, 2.120, 2.110, 2.101, 2.093, 2.086, 2.080, 2.074, 2.069, 2.064, 2.060, 2.056,
        2.052, 2.048, 2.045, 2.042,
    ];
    let t = T.get(n - 2).copied().unwrap_or(1.96);
    t * std / (n as f64).sqrt()
}

/// Mean and sample standard deviation.
pub fn mean_std(xs: &[f64]) -> (f64, f64) {
    if xs.is_empty() {
        return (f64::NAN, 0.0);
    }
    let m = xs.iter().sum::<f64>() / xs.len() as f64;
    let var = if xs.len() > 1 {
        xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (xs.len() as f64 - 1.0)
    } else {
        0.0
    };
    (m, var.sqrt())
}

/// A duration in s, ms or µs, whichever reads best.
pub fn format_seconds(s: f64) -> String {
    if s >= 1.0 {
        format!("{s:.2} s")
    } else if s >= 1e-3 {
        format!("{:.2} ms", s * 1e3)
    } else {
        format!("{:.1} µs", s * 1e6)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::frames::{SolveRow, solve_frame};

    fn row(method: &str, seed: u64, e: f64) -> SolveRow {
        crate::frames::tests::row(method, 10, seed, e)
    }

    #[test]
    fn groups_means_and_gaps() {
        let rows = vec![
            row("exact", 1, 100.0),
            row("greedy", 1, 90.0),
            row("exact", 2, 200.0),
            row("greedy", 2, 190.0),
            row("bad", 2, 300.0),
        ];
        let frame = with_gap(&solve_frame(&rows).unwrap()).unwrap();
        let s = summarize(&frame, &["scale", "method"]).unwrap();
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].get("scale"), s[0].get("method")), ("10x3", "exact"));
        assert_eq!(s[1].get("method"), "greedy");
        assert!(s[0].reference && !s[1].reference);
        assert_eq!(s[1].n, 2);
        assert_eq!(s[1].mean, 140.0);
        assert!((s[1].std - 70.710678).abs() < 1e-5);
        assert!((s[1].gap_mean.unwrap() - 7.5).abs() < 1e-12);
        assert!((s[1].gap_max.unwrap() - 10.0).abs() < 1e-12);
        assert_eq!(s[0].gap_mean, Some(0.0));
        assert_eq!(s[2].infeasible, 1);
        assert_eq!(s[2].gap_mean, Some(-50.0));
    }

    #[test]
    fn past_its_time_limit_the_exact_row_gives_its_bound() {
        let mut exact = row("exact", 1, 100.0);
        exact.status = Some("time_limit".into());
        exact.upper_bound = Some(125.0);
        let frame = with_gap(&solve_frame(&[exact, row("greedy", 1, 100.0)]).unwrap()).unwrap();
        let gap = f64_values(&frame, "gap").unwrap();
        assert_eq!(gap, [Some(20.0), Some(20.0)]);
    }

    #[test]
    fn confidence_interval() {
        assert_eq!(ci95(1.0, 1), 0.0);
        assert!((ci95(2.0, 5) - 2.776 * 2.0 / 5f64.sqrt()).abs() < 1e-12);
        assert!((ci95(1.0, 1000) - 1.96 / 1000f64.sqrt()).abs() < 1e-12);
    }
}
