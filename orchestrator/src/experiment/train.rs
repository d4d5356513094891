//! The `[train]` section: training jobs, each a training file's keys over an optional
//! `base` file, one job per grid point.

use std::collections::HashSet;

use toml::Value;

use super::grid::{Reader, Section, fields_of, path_value, point_id};
use crate::training::{self, TrainFile};

/// One training job of the `[train]` grid.
#[derive(Debug, Clone, serde::Serialize)]
pub struct TrainJob {
    /// The grid values that name it, e.g. `baseline=critic,scale=10x10,seed=0`.
    pub id: String,
    pub train: TrainFile,
}

/// Keys of a training file that a run sets itself (the job's folder, and no export), which
/// a job takes neither from `[train]` nor from its base.
const SET_BY_THE_RUN: &[&str] = training::OWN_KEYS;

/// The keys of `[train]`: a training file's, less those the run sets, plus `base` (the file
/// the others come from) and `scale` (short for `scales = [..]`).
pub fn keys() -> Vec<&'static str> {
    let mut keys: Vec<&str> = fields_of::<TrainFile>()
        .iter()
        .copied()
        .filter(|k| !SET_BY_THE_RUN.contains(k))
        .collect();
    keys.extend(["base", "scale"]);
    keys
}

/// Every job of the section, each once, in grid order.
pub fn train_jobs(r: &Reader, section: &Section) -> anyhow::Result<Vec<TrainJob>> {
    let mut jobs = Vec::new();
    let mut seen = HashSet::new();
    for point in section.points() {
        let mut table = Reader::table(&point);
        let base = match table.remove("base") {
            Some(v) => {
                let line = section.line_of("base").unwrap_or(0);
                let file =
                    path_value(&v).ok_or_else(|| r.fail(line, "train.base", "must be a path"))?;
                training::read_table(&file)
                    .map_err(|e| r.fail(line, "train.base", format!("{e:#}")))?
            }
            None => toml::Table::new(),
        };
        if let Some(scale) = table.remove("scale") {
            table.insert("scales".into(), Value::Array(vec![scale]));
        }
        let train = TrainFile::from_table(training::over_base(base, table)).map_err(|e| {
            let key = e
                .split('`')
                .nth(1)
                .and_then(|k| k.split('.').next())
                .unwrap_or("");
            let key = if key == "scales" && section.line_of("scales").is_none() {
                "scale"
            } else {
                key
            };
            let line = section.line_of(key).unwrap_or(0);
            anyhow::anyhow!("{}: line {line}: [train]: {e}", r.path.display())
        })?;
        let id = point_id(section, &point);
        if seen.insert(id.clone()) {
            jobs.push(TrainJob { id, train });
        }
    }
    Ok(jobs)
}
