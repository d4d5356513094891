//! `manifest.json` of a run folder: the resolved configuration, the experiment file's
//! text, the git revision, the seeds, the machine, and the paragraph every report opens
//! with (so `orchestrator report` redraws the same text).

use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use serde_json::json;
use uav_report::ReportKind;

use crate::experiment::Experiment;

/// What `report` needs back from a manifest.
#[derive(Debug, Deserialize)]
pub struct Manifest {
    pub experiment: String,
    pub source: String,
    pub reports: Vec<ReportKind>,
    #[serde(default)]
    pub wall_seconds: f64,
    #[serde(default)]
    pub finished: bool,
    /// The experiment file, as given, and its `--set` overrides.
    #[serde(default)]
    pub config_file: Option<std::path::PathBuf>,
    #[serde(default)]
    pub overrides: Vec<crate::experiment::Override>,
}

/// The libtorch version the binary was built against (from the build's `LIBTORCH`).
pub const TORCH_VERSION: &str = env!("UAV_TORCH_VERSION");

fn git_revision() -> Option<String> {
    std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
}

fn cpu_model() -> Option<String> {
    std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    })
}

#[derive(Serialize)]
struct Seeds {
    /// The instances' generator seeds, first and last.
    instances: Option<(u64, u64)>,
    /// The training jobs' seeds.
    training: Vec<u64>,
}

/// Writes the manifest (again at the end of the run, with `finished`) and returns it.
pub fn write(exp: &Experiment, dir: &Path, wall: f64, finished: bool) -> anyhow::Result<Manifest> {
    let git = git_revision();
    let cores = crate::training::cores();
    let threads = rayon::current_num_threads();
    let cpu = cpu_model();
    let seeds = Seeds {
        instances: exp
            .solve
            .iter()
            .map(|j| j.point.seed)
            .min()
            .zip(exp.solve.iter().map(|j| j.point.seed).max()),
        training: {
            let mut s: Vec<u64> = exp.train.iter().map(|j| j.train.seed).collect();
            s.sort();
            s.dedup();
            s
        },
    };
    let sets: String = exp
        .overrides
        .iter()
        .map(|o| {
            format!(
                " --set {}.{}{}={}",
                o.section,
                if o.grid { "grid." } else { "" },
                o.key,
                o.value
            )
        })
        .collect();
    let mut source = format!(
        "From `orchestrator run {}{sets}` (git {}): ",
        exp.file.display(),
        git.as_deref().map_or("unknown", |g| &g[..g.len().min(10)])
    );
    if !exp.solve.is_empty() {
        let (a, b) = seeds.instances.unwrap_or((0, 0));
        source.push_str(&format!(
            "{} solve jobs, instance seeds {a}..={b}; ",
            exp.solve.len()
        ));
    }
    if !exp.train.is_empty() {
        source.push_str(&format!(
            "{} training jobs, seeds {:?}; ",
            exp.train.len(),
            seeds.training
        ));
    }
    let bf16 = uav_policy::native_bf16(tch::Device::Cpu);
    source.push_str(&format!(
        "{wall:.1} s wall on {cores} cores ({}, bfloat16 {}), libtorch {TORCH_VERSION} on CPU. \
         The resolved configuration, seeds and machine are in `manifest.json`.",
        cpu.as_deref().unwrap_or("unknown CPU"),
        if bf16 {
            "native"
        } else {
            "emulated: RL decodes in f32"
        }
    ));
    let text = std::fs::read_to_string(&exp.file).unwrap_or_default();
    let value = json!({
        "experiment": exp.name,
        "finished": finished,
        "source": source,
        "reports": exp.reports,
        "config_file": exp.file.display().to_string(),
        "config_text": text,
        "overrides": exp.overrides,
        "resolved": {
            "policies": exp.policies,
            "train": exp.train,
            "solve_points": exp.solve_points,
            "solve_jobs": exp.solve.len(),
        },
        "seeds": seeds,
        "git_revision": git,
        "wall_seconds": wall,
        "machine": {
            "cores": cores,
            "threads": threads,
            "cpu": cpu,
            "torch": TORCH_VERSION,
            "device": "cpu",
            // Whether the automatic precision decodes large states in bfloat16 here.
            "native_bf16": bf16,
        },
    });
    let path = dir.join("manifest.json");
    std::fs::write(&path, serde_json::to_string_pretty(&value)? + "\n")
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(Manifest {
        experiment: exp.name.clone(),
        source,
        reports: exp.reports.clone(),
        wall_seconds: wall,
        finished,
        config_file: Some(exp.file.clone()),
        overrides: exp.overrides.clone(),
    })
}

/// A run folder's manifest.
pub fn read(dir: &Path) -> anyhow::Result<Manifest> {
    let path = dir.join("manifest.json");
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: not a run manifest", path.display()))
}

/// The wall time an earlier, interrupted invocation of this run already spent.
pub fn read_wall(dir: &Path) -> f64 {
    read(dir).map_or(0.0, |m| m.wall_seconds)
}
