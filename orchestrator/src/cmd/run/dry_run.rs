//! `orchestrator run FILE --dry-run`: the checked experiment's jobs in words, and the input
//! files its solve jobs would not find; nothing is written.

use std::collections::BTreeMap;
use std::fmt::Write;
use std::path::Path;

use crate::experiment::{Experiment, PolicySource};

/// What a run of `exp` would do, a line each: its jobs, where every named policy comes
/// from, the solve jobs per method, and the instance files that are missing.
pub fn describe(exp: &Experiment) -> String {
    let mut out = String::new();
    let reports: Vec<&str> = exp.reports.iter().map(|r| r.name()).collect();
    let _ = writeln!(
        out,
        "{} ({}): {} training jobs, {} solve jobs; reports: {}",
        exp.name,
        exp.file.display(),
        exp.train.len(),
        exp.solve.len(),
        if reports.is_empty() {
            "none".to_string()
        } else {
            reports.join(", ")
        }
    );
    for (name, source) in &exp.policies {
        let from = match source {
            PolicySource::Checkpoint(path) => format!("checkpoint {}", path.display()),
            PolicySource::Train { file, train } => match &train.checkpoint {
                Some(c) if c.exists() => {
                    format!("{} (its checkpoint {})", file.display(), c.display())
                }
                _ => format!(
                    "{} (trained in the run: {} episodes)",
                    file.display(),
                    train.episodes
                ),
            },
        };
        let _ = writeln!(out, "policy `{name}`: {from}");
    }
    for job in &exp.train {
        let _ = writeln!(out, "train {}: {} episodes", job.id, job.train.episodes);
    }
    let mut per_method: BTreeMap<String, usize> = BTreeMap::new();
    for job in &exp.solve {
        let name = match job.policy() {
            Some(p) => format!("{} [{p}]", job.method()),
            None => job.method().to_string(),
        };
        *per_method.entry(name).or_default() += 1;
    }
    for (method, n) in &per_method {
        let _ = writeln!(out, "solve {method}: {n} jobs");
    }
    let mut missing: Vec<&str> = exp
        .solve
        .iter()
        .filter_map(|j| j.point.file.as_deref())
        .filter(|f| !Path::new(f).exists())
        .collect();
    missing.sort_unstable();
    missing.dedup();
    if let Some(first) = missing.first() {
        let _ = writeln!(
            out,
            "warning: {} instance files are missing (first: {first}); their solve jobs would fail",
            missing.len()
        );
    }
    out
}
