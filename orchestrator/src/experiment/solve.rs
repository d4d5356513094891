//! The `[solve]` section: points of instance and method parameters, each expanded into one
//! job per generated instance (`repeats` seeds) and method.
//!
//! A job's identity is derived from its serialized point: every key of [`SolvePoint`] is
//! part of the instance's id, except the method and the parameters methods read
//! ([`Param`]); those join the job's id where its method reads them. So a new key of the
//! grid can never merge two jobs, nor mix two instances' optima in the gap join.

use std::collections::{BTreeMap, HashSet};

use anyhow::bail;
use serde::{Deserialize, Serialize};
use std::path::Path;
use std::time::Duration;

use uav_model::generator::{GeneratorConfig, Layout, PMode, generate};
use uav_model::io::read_any_instance;
use uav_model::{DistanceModel, Scenario};
use uav_solvers::{ExactConfig, GaConfig, Method, Param, SolverOptions, tangent_error_in_range};

use super::grid::{Reader, Section};
use super::policies::PolicySource;

/// One point of the `[solve]` grid.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolvePoint {
    pub method: Method,
    #[serde(default)]
    pub scale: Option<String>,
    #[serde(default)]
    pub uavs: Option<usize>,
    #[serde(default)]
    pub targets: Option<usize>,
    /// `formation` (the paper's, 3, 6 or 10 targets) or `uniform` (any number).
    #[serde(default)]
    pub layout: Layout,
    /// The first instance seed; a job's point holds its own instance's seed.
    #[serde(default = "default_seed")]
    pub seed: u64,
    #[serde(default = "default_repeats")]
    pub repeats: u64,
    #[serde(default)]
    pub p_mode: PMode,
    #[serde(default)]
    pub distance_model: DistanceModel,
    #[serde(default = "default_time_limit")]
    pub time_limit_h: f64,
    #[serde(default = "default_generations")]
    pub generations: usize,
    #[serde(default = "default_population")]
    pub population: usize,
    #[serde(default)]
    pub policy: Option<String>,
    /// An instance file instead of a generated instance: a public WTA file (`.txt`) or an
    /// instance file (`.json`). Its size comes from the file; the generator's keys are not
    /// allowed beside it.
    #[serde(default)]
    pub file: Option<String>,
    /// The exact solver's time limit, s (default: the solver's own).
    #[serde(default)]
    pub exact_seconds: Option<f64>,
    /// The exact solver stops when its bounds on the surviving value sum_j v_j - E are this
    /// close, relative to it (the WTA convention); unset, when (UB - LB) / LB of E is 1e-6.
    /// On WTA instances, whose surviving value is a small share of E, a gap in E of 1e-6 can
    /// be a percent of the surviving value.
    #[serde(default)]
    pub exact_surviving_gap: Option<f64>,
    /// How far the exact solver's starting tangents may lie above the curve they bound, per
    /// unit of a target's value (default 1e-3): a finer grid means fewer, slower MILP solves.
    #[serde(default)]
    pub exact_tangent_error: Option<f64>,
    /// The time budget of `vlsn` and `+polish`, s (default: 10).
    #[serde(default)]
    pub search_seconds: Option<f64>,
}

fn default_seed() -> u64 {
    1000
}
fn default_repeats() -> u64 {
    20
}
fn default_time_limit() -> f64 {
    GeneratorConfig::default().time_limit_h
}
fn default_generations() -> usize {
    GaConfig::default().generations
}
fn default_population() -> usize {
    GaConfig::default().population
}

/// Keys of a point that are not parameters of a job: how many instances, and the scale's
/// short form (resolved into `uavs` and `targets`).
const NOT_PARAMETERS: &[&str] = &["repeats", "scale", "method"];

/// Keys that only describe a generated instance: an instance `file` brings its own.
const GENERATOR_KEYS: &[&str] = &[
    "scale",
    "uavs",
    "targets",
    "layout",
    "p_mode",
    "distance_model",
    "time_limit_h",
];

/// One solve: one generated instance, one method.
#[derive(Debug, Clone, Serialize)]
pub struct SolveJob {
    /// The instance's id and the method with the parameters it reads.
    pub id: String,
    /// Unique per generated instance: every instance parameter, the seed included.
    pub instance: String,
    /// The method and the parameters it reads: jobs with the same one share a solver.
    pub solver: String,
    /// The instance's parameters but its seed: the repeats of one grid point, which the RL
    /// decoders solve as one batch.
    pub group: String,
    /// The point, resolved: `uavs` and `targets` set, `seed` this instance's.
    pub point: SolvePoint,
}

impl SolveJob {
    pub fn new(point: SolvePoint) -> SolveJob {
        let (instance, solver) = identity(&point);
        let group = identity(&SolvePoint {
            seed: 0,
            ..point.clone()
        })
        .0;
        SolveJob {
            id: format!("{instance}/{solver}"),
            instance,
            solver,
            group,
            point,
        }
    }

    pub fn method(&self) -> Method {
        self.point.method
    }

    pub fn uavs(&self) -> usize {
        self.point.uavs.expect("resolved")
    }

    pub fn targets(&self) -> usize {
        self.point.targets.expect("resolved")
    }

    fn reads(&self, param: Param) -> bool {
        self.point.method.reads().contains(&param)
    }

    /// The named policy, for the methods that read one.
    pub fn policy(&self) -> Option<&str> {
        self.reads(Param::Policy)
            .then_some(self.point.policy.as_deref())
            .flatten()
    }

    /// The GA's (generations, population), for the methods that read them.
    pub fn ga(&self) -> Option<(usize, usize)> {
        self.reads(Param::Generations)
            .then_some((self.point.generations, self.point.population))
    }

    pub fn generator(&self) -> GeneratorConfig {
        let p = &self.point;
        GeneratorConfig {
            n_uavs: self.uavs(),
            formation: p.layout.formation(self.targets()).expect("checked"),
            p_mode: p.p_mode,
            distance_model: p.distance_model,
            time_limit_h: p.time_limit_h,
            ..GeneratorConfig::default()
        }
    }

    pub fn solver_options(&self) -> SolverOptions {
        let defaults = SolverOptions::default();
        SolverOptions {
            ga: GaConfig {
                generations: self.point.generations,
                population: self.point.population,
                ..GaConfig::default()
            },
            exact: ExactConfig {
                time_limit_s: self
                    .point
                    .exact_seconds
                    .unwrap_or(defaults.exact.time_limit_s),
                rel_gap: self
                    .point
                    .exact_surviving_gap
                    .unwrap_or(defaults.exact.rel_gap),
                gap_on_surviving: self.point.exact_surviving_gap.is_some(),
                tangent_error: self
                    .point
                    .exact_tangent_error
                    .unwrap_or(defaults.exact.tangent_error),
                ..defaults.exact.clone()
            },
            polish_budget: self
                .point
                .search_seconds
                .map_or(defaults.polish_budget, Duration::from_secs_f64),
            // A grid's jobs already run side by side on the cores: one search each.
            search_chains: 1,
        }
    }

    /// The job's instance: read from its file, or generated from its seed.
    pub fn scenario(&self) -> anyhow::Result<Scenario> {
        match &self.point.file {
            Some(file) => read_instance_file(Path::new(file)),
            None => Ok(generate(&self.generator(), self.point.seed)),
        }
    }
}

/// The ids of a resolved point's instance and solver: `key=value` pairs in key order, the
/// method's unread parameters left out.
fn identity(point: &SolvePoint) -> (String, String) {
    let serde_json::Value::Object(map) = serde_json::to_value(point).expect("serializable") else {
        unreachable!("a struct serializes to an object")
    };
    let map: BTreeMap<String, serde_json::Value> = map.into_iter().collect();
    let param = |k: &str| Param::ALL.iter().find(|p| p.key() == k).copied();
    let text = |k: &str, v: &serde_json::Value| match v {
        serde_json::Value::String(s) => format!("{k}={s}"),
        other => format!("{k}={other}"),
    };
    let mut instance = Vec::new();
    let mut job = vec![format!("method={}", point.method)];
    for (k, v) in &map {
        let generated = point.file.is_some() && GENERATOR_KEYS.contains(&k.as_str());
        if NOT_PARAMETERS.contains(&k.as_str()) || v.is_null() || generated {
            continue;
        }
        match param(k) {
            Some(p) if point.method.reads().contains(&p) => job.push(text(k, v)),
            Some(_) => {}
            None => instance.push(text(k, v)),
        }
    }
    (instance.join(","), job.join(","))
}

/// The solve jobs of the section's points, each once, in grid order; and the points.
pub fn solve_jobs(
    r: &Reader,
    section: &Section,
    policies: &BTreeMap<String, PolicySource>,
) -> anyhow::Result<(Vec<SolvePoint>, Vec<SolveJob>)> {
    let mut points = Vec::new();
    let mut jobs = Vec::new();
    let mut seen = HashSet::new();
    for raw in section.points() {
        let mut p: SolvePoint = r.typed(section, &raw)?;
        let at = |key: &str| section.line_of(key).unwrap_or(0);
        let from_file = match &p.file {
            Some(file) => {
                let generator_keys = [
                    "scale",
                    "uavs",
                    "targets",
                    "layout",
                    "p_mode",
                    "distance_model",
                    "time_limit_h",
                ];
                if let Some(key) = generator_keys.iter().find(|k| section.line_of(k).is_some()) {
                    return Err(r.fail(
                        at(key),
                        &format!("solve.{key}"),
                        "an instance `file` brings its own instance: leave out the generator's keys",
                    ));
                }
                let s = read_instance_file(Path::new(file))
                    .map_err(|e| r.fail(at("file"), "solve.file", e.to_string()))?;
                Some((s.n_uavs(), s.n_targets()))
            }
            None => None,
        };
        let (uavs, targets) =
            match (&p.scale, p.uavs, p.targets) {
                _ if from_file.is_some() => from_file.expect("checked"),
                (Some(s), None, None) => p.layout.parse_scale(s).ok_or_else(|| {
                    r.fail(
                    at("scale"),
                    "solve.scale",
                    format!(
                        "`{s}` is not a scale like \"10x3\" (UAVs x targets, targets 3, 6 or 10, \
                         or any number with layout = \"uniform\")"
                    ),
                )
                })?,
                (None, Some(m), Some(n)) => {
                    if m == 0 || p.layout.formation(n).is_none() {
                        return Err(r.fail(
                        at(if m == 0 { "uavs" } else { "targets" }),
                        if m == 0 { "solve.uavs" } else { "solve.targets" },
                        format!(
                            "{m} UAVs x {n} targets: needs at least 1 UAV, and 3, 6 or 10 targets \
                             (any number with layout = \"uniform\")"
                        ),
                    ));
                    }
                    (m, n)
                }
                _ => bail!(
                    "{}: [solve]: give either `scale` or both `uavs` and `targets`",
                    r.path.display()
                ),
            };
        let checks = [
            (p.repeats == 0, "repeats", "must be at least 1"),
            (
                !(p.time_limit_h.is_finite() && p.time_limit_h >= 0.0),
                "time_limit_h",
                "must be a non-negative number of hours",
            ),
            (p.population == 0, "population", "must be at least 1"),
            (
                p.exact_seconds.is_some_and(|t| !(t.is_finite() && t > 0.0)),
                "exact_seconds",
                "must be a positive number of seconds",
            ),
            (
                p.exact_surviving_gap
                    .is_some_and(|g| !(g.is_finite() && g >= 0.0)),
                "exact_surviving_gap",
                "must be a non-negative number",
            ),
            (
                p.exact_tangent_error
                    .is_some_and(|e| !tangent_error_in_range(e)),
                "exact_tangent_error",
                "must lie between 0 and 1 (exclusive)",
            ),
            (
                p.search_seconds
                    .is_some_and(|t| !(t.is_finite() && t >= 0.0)),
                "search_seconds",
                "must be a non-negative number of seconds",
            ),
        ];
        if let Some((_, key, why)) = checks.iter().find(|c| c.0) {
            return Err(r.fail(at(key), &format!("solve.{key}"), why));
        }
        if p.method.needs_policy() {
            if p.policy.is_none() && policies.len() == 1 {
                p.policy = policies.keys().next().cloned();
            }
            match &p.policy {
                None => {
                    return Err(r.fail(
                        at("method"),
                        "solve.policy",
                        format!(
                            "method `{}` needs a policy: name one of [policies]",
                            p.method
                        ),
                    ));
                }
                Some(name) if !policies.contains_key(name) => {
                    return Err(r.fail(
                        at("policy"),
                        "solve.policy",
                        format!(
                            "no policy `{name}` in [policies] (there: {})",
                            policies.keys().cloned().collect::<Vec<_>>().join(", ")
                        ),
                    ));
                }
                Some(_) => {}
            }
        }
        for k in 0..p.repeats {
            let job = SolveJob::new(SolvePoint {
                scale: None,
                uavs: Some(uavs),
                targets: Some(targets),
                seed: p.seed + k,
                ..p.clone()
            });
            if seen.insert(job.id.clone()) {
                jobs.push(job);
            }
        }
        points.push(p);
    }
    Ok((points, jobs))
}

/// An instance file: a public WTA file (`.txt`) or an instance file (`.json`).
pub fn read_instance_file(path: &Path) -> anyhow::Result<Scenario> {
    Ok(read_any_instance(path)?)
}

pub fn p_mode_name(p: PMode) -> &'static str {
    match p {
        PMode::Pair => "pair",
        PMode::Uav => "uav",
        PMode::Constant => "constant",
    }
}
