//! Experiment files: what `orchestrator run` reads, expanded into jobs.
//!
//! ```toml
//! name = "fig5"
//! reports = ["fig5"]            # table5, fig3, fig4, fig5, heatmap
//!
//! [policies]                    # named policies for the RL methods
//! "10x3" = "experiments/train-10x3.toml"   # a training file: its checkpoint, trained if missing
//! "mine" = "checkpoints/mine.safetensors"  # or a checkpoint
//!
//! [train]                       # training jobs (learning curves): a training file's keys
//! base = "experiments/train-10x3.toml"     # the keys not given here come from it
//! episodes = 1000
//! [train.grid]                  # every combination is a job
//! seed = { from = 0, to = 4 }   # a range: from, to (inclusive), step (default 1)
//! baseline = ["none", "critic"] # a list
//! scale = ["10x10", "50x10"]    # short for scales = ["10x10"], ...
//!
//! [solve]                       # solve jobs: instances x methods
//! repeats = 20                  # instances per grid point, seeds seed .. seed + repeats - 1
//! seed = 1000
//! p_mode = "pair"               # pair | uav | constant
//! [solve.grid]
//! uavs = { from = 5, to = 80, step = 5 }   # or scale = ["10x3", ...]
//! targets = [3, 6, 10]
//! method = ["greedy", "rl-greedy"]
//! ```
//!
//! Any key of a section can be a fixed value or a grid axis. Unknown keys and bad values
//! are errors that name the file, the key and its line; nothing is run or written before
//! the whole file is checked.

use std::collections::{BTreeMap, HashSet};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use toml::{Spanned, Value};
use uav_model::DistanceModel;
use uav_model::generator::{Formation, GeneratorConfig, PMode};
use uav_report::ReportKind;
use uav_solvers::{GaConfig, SolverOptions};

use crate::training::{self, TrainFile};

/// A checked experiment, expanded into its jobs.
#[derive(Debug, Clone, Serialize)]
pub struct Experiment {
    pub name: String,
    pub file: PathBuf,
    /// The `--set` overrides it was read with.
    pub overrides: Vec<Override>,
    pub reports: Vec<ReportKind>,
    pub policies: BTreeMap<String, PolicySource>,
    /// The training jobs, in grid order.
    pub train: Vec<TrainJob>,
    /// The solve grid's points (before repeats), for the manifest.
    pub solve_points: Vec<SolvePoint>,
    /// The solve jobs, in grid order, each once.
    pub solve: Vec<SolveJob>,
}

/// Where a named policy comes from.
#[derive(Debug, Clone, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum PolicySource {
    /// A training file: its `checkpoint` when that exists, else trained in the run.
    Train {
        file: PathBuf,
        train: Box<TrainFile>,
    },
    /// A checkpoint file.
    Checkpoint(PathBuf),
}

/// One training job of the `[train]` grid.
#[derive(Debug, Clone, Serialize)]
pub struct TrainJob {
    /// The grid values that name it, e.g. `baseline=critic,scale=10x10,seed=0`.
    pub id: String,
    pub train: TrainFile,
}

/// One point of the `[solve]` grid, resolved.
#[derive(Debug, Clone, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SolvePoint {
    pub method: String,
    #[serde(default)]
    pub scale: Option<String>,
    #[serde(default)]
    pub uavs: Option<usize>,
    #[serde(default)]
    pub targets: Option<usize>,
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

const SOLVE_KEYS: &[&str] = &[
    "method",
    "scale",
    "uavs",
    "targets",
    "seed",
    "repeats",
    "p_mode",
    "distance_model",
    "time_limit_h",
    "generations",
    "population",
    "policy",
];

/// One solve: one generated instance, one method.
#[derive(Debug, Clone, Serialize)]
pub struct SolveJob {
    /// Every parameter that decides the result.
    pub id: String,
    /// Unique per generated instance.
    pub instance: String,
    pub uavs: usize,
    pub targets: usize,
    pub p_mode: PMode,
    pub distance_model: DistanceModel,
    pub time_limit_h: f64,
    pub seed: u64,
    pub method: String,
    /// For RL methods only.
    pub policy: Option<String>,
    /// For the GA only: (generations, population).
    pub ga: Option<(usize, usize)>,
}

impl SolveJob {
    pub fn generator(&self) -> GeneratorConfig {
        GeneratorConfig {
            n_uavs: self.uavs,
            formation: Formation::for_targets(self.targets),
            p_mode: self.p_mode,
            distance_model: self.distance_model,
            time_limit_h: self.time_limit_h,
            ..GeneratorConfig::default()
        }
    }

    pub fn solver_options(&self) -> SolverOptions {
        let (generations, population) = self.ga.unwrap_or((
            GaConfig::default().generations,
            GaConfig::default().population,
        ));
        SolverOptions {
            ga: GaConfig {
                generations,
                population,
                ..GaConfig::default()
            },
            ..SolverOptions::default()
        }
    }
}

/// Whether a method name is an RL decoder (reads a policy).
pub fn is_rl(method: &str) -> bool {
    method.starts_with("rl-")
}

/// Whether a method reads the GA's settings.
fn is_ga(method: &str) -> bool {
    method.strip_suffix("+polish").unwrap_or(method) == "ga"
}

/// A grid axis: a key and its values.
struct Axis {
    key: String,
    values: Vec<Value>,
    line: usize,
}

/// A section's fixed keys and axes, with their lines.
struct Section {
    name: &'static str,
    fixed: Vec<(String, Value, usize)>,
    axes: Vec<Axis>,
}

/// One point: every key of the section with its value and line.
type Point = Vec<(String, Value, usize)>;

impl Section {
    /// Every combination of the axes (the first axis outermost), over the fixed keys.
    fn points(&self) -> Vec<Point> {
        let mut points: Vec<Point> = vec![self.fixed.clone()];
        for axis in &self.axes {
            points = points
                .into_iter()
                .flat_map(|p| {
                    axis.values.iter().map(move |v| {
                        let mut q = p.clone();
                        q.push((axis.key.clone(), v.clone(), axis.line));
                        q
                    })
                })
                .collect();
        }
        points
    }

    fn line_of(&self, key: &str) -> Option<usize> {
        self.fixed
            .iter()
            .map(|(k, _, l)| (k, *l))
            .chain(self.axes.iter().map(|a| (&a.key, a.line)))
            .find(|(k, _)| *k == key)
            .map(|(_, l)| l)
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The sections' keys with their spans, and the grids' keys with theirs.
#[derive(Deserialize)]
struct Spans {
    #[serde(default)]
    train: Option<BTreeMap<String, Spanned<Value>>>,
    #[serde(default)]
    solve: Option<BTreeMap<String, Spanned<Value>>>,
}

#[derive(Deserialize)]
struct GridSpans {
    #[serde(default)]
    train: Option<GridHolder>,
    #[serde(default)]
    solve: Option<GridHolder>,
}

#[derive(Deserialize)]
struct GridHolder {
    #[serde(default)]
    grid: BTreeMap<String, Spanned<Value>>,
}

const TOP_KEYS: &[&str] = &[
    "name",
    "description",
    "reports",
    "policies",
    "train",
    "solve",
];

/// The most jobs one grid may expand to.
const MAX_POINTS: usize = 1_000_000;

/// `--set SECTION.KEY=VALUE` or `--set SECTION.grid.KEY=VALUE`: a key of `[train]` or
/// `[solve]` replaced, or added, before the file is checked (the manifest records it).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Override {
    pub section: String,
    /// Whether it sets a grid axis.
    pub grid: bool,
    pub key: String,
    pub value: Value,
}

impl std::str::FromStr for Override {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (path, value) = s
            .split_once('=')
            .ok_or_else(|| format!("`{s}`: expected SECTION.KEY=VALUE"))?;
        let parts: Vec<&str> = path.trim().split('.').collect();
        let (section, grid, key) = match parts[..] {
            [section, key] => (section, false, key),
            [section, "grid", key] => (section, true, key),
            _ => {
                return Err(format!(
                    "`{path}`: expected train.KEY, train.grid.KEY, solve.KEY or solve.grid.KEY"
                ));
            }
        };
        if !["train", "solve"].contains(&section) {
            return Err(format!(
                "`{path}`: only [train] and [solve] keys can be set"
            ));
        }
        // A TOML value; a bare word is a string (`--set solve.p_mode=constant`).
        let value = toml::from_str::<toml::Table>(&format!("v = {value}"))
            .ok()
            .and_then(|mut t| t.remove("v"))
            .unwrap_or_else(|| Value::String(value.trim().to_string()));
        Ok(Override {
            section: section.into(),
            grid,
            key: key.into(),
            value,
        })
    }
}

/// The line number of a key given by `--set`.
const SET_LINE: usize = 0;

struct Reader<'a> {
    path: &'a Path,
    text: &'a str,
    overrides: &'a [Override],
}

impl Reader<'_> {
    fn fail(&self, line: usize, key: &str, why: impl std::fmt::Display) -> anyhow::Error {
        if line == SET_LINE {
            anyhow::anyhow!("{}: --set: key `{key}`: {why}", self.path.display())
        } else {
            anyhow::anyhow!("{}: line {line}: key `{key}`: {why}", self.path.display())
        }
    }

    fn line(&self, span: std::ops::Range<usize>) -> usize {
        line_of(self.text, span.start)
    }

    /// The values of an axis: a list, or a range table `{ from, to, step }`.
    fn axis_values(&self, key: &str, value: &Value, line: usize) -> anyhow::Result<Vec<Value>> {
        match value {
            Value::Array(items) if items.is_empty() => {
                Err(self.fail(line, key, "an empty list gives no jobs"))
            }
            Value::Array(items) => Ok(items.clone()),
            Value::Table(t) => {
                let unknown: Vec<&String> = t
                    .keys()
                    .filter(|k| !["from", "to", "step"].contains(&k.as_str()))
                    .collect();
                if !unknown.is_empty() || !t.contains_key("from") || !t.contains_key("to") {
                    return Err(self.fail(
                        line,
                        key,
                        "a range is written { from = A, to = B } or { from = A, to = B, step = S }",
                    ));
                }
                let ints = t.values().all(|v| v.is_integer());
                let num = |k: &str| -> anyhow::Result<Option<f64>> {
                    match t.get(k) {
                        None => Ok(None),
                        Some(Value::Integer(i)) => Ok(Some(*i as f64)),
                        Some(Value::Float(f)) => Ok(Some(*f)),
                        Some(other) => Err(self.fail(
                            line,
                            &format!("{key}.{k}"),
                            format!("`{other}` is not a number"),
                        )),
                    }
                };
                let (from, to) = (num("from")?.unwrap(), num("to")?.unwrap());
                let step = num("step")?.unwrap_or(1.0);
                if !(step > 0.0 && step.is_finite() && from <= to) {
                    return Err(self.fail(
                        line,
                        key,
                        "a range needs from <= to and a positive step",
                    ));
                }
                let n = ((to - from) / step + 1e-9).floor() as usize + 1;
                if n > MAX_POINTS {
                    return Err(self.fail(line, key, format!("a range of {n} values is too long")));
                }
                Ok((0..n)
                    .map(|i| {
                        let x = from + step * i as f64;
                        if ints {
                            Value::Integer(x.round() as i64)
                        } else {
                            Value::Float(x)
                        }
                    })
                    .collect())
            }
            other => Ok(vec![other.clone()]),
        }
    }

    fn section(
        &self,
        name: &'static str,
        keys: Option<BTreeMap<String, Spanned<Value>>>,
        grid: Option<GridHolder>,
        allowed: &[&str],
    ) -> anyhow::Result<Option<Section>> {
        let mine: Vec<&Override> = self
            .overrides
            .iter()
            .filter(|o| o.section == name)
            .collect();
        let keys = match keys {
            Some(k) => k,
            None if mine.is_empty() => return Ok(None),
            None => BTreeMap::new(),
        };
        let mut fixed = Vec::new();
        for (k, v) in keys {
            if k == "grid" {
                continue;
            }
            let line = self.line(v.span());
            if !allowed.contains(&k.as_str()) {
                return Err(self.fail(
                    line,
                    &format!("{name}.{k}"),
                    format!("unknown key (known: {}, grid)", allowed.join(", ")),
                ));
            }
            fixed.push((k, v.into_inner(), line));
        }
        let mut axes = Vec::new();
        for (k, v) in grid.map(|g| g.grid).unwrap_or_default() {
            let line = self.line(v.span());
            let full = format!("{name}.grid.{k}");
            if !allowed.contains(&k.as_str()) || k == "base" {
                return Err(self.fail(
                    line,
                    &full,
                    format!("unknown key (known: {})", allowed.join(", ")),
                ));
            }
            if fixed.iter().any(|(f, ..)| *f == k) {
                return Err(self.fail(
                    line,
                    &full,
                    format!("`{k}` is also given as a fixed value in [{name}]"),
                ));
            }
            let values = self.axis_values(&full, v.get_ref(), line)?;
            axes.push(Axis {
                key: k,
                values,
                line,
            });
        }
        for o in mine {
            let full = if o.grid {
                format!("{name}.grid.{}", o.key)
            } else {
                format!("{name}.{}", o.key)
            };
            if !allowed.contains(&o.key.as_str()) || (o.grid && o.key == "base") {
                return Err(self.fail(
                    SET_LINE,
                    &full,
                    format!("unknown key (known: {})", allowed.join(", ")),
                ));
            }
            // The key leaves wherever it was, fixed or axis, and takes its new place.
            fixed.retain(|(k, ..)| *k != o.key);
            let at = axes.iter().position(|a| a.key == o.key);
            let line = at.map_or(usize::MAX, |i| axes[i].line);
            axes.retain(|a| a.key != o.key);
            if o.grid {
                let values = self.axis_values(&full, &o.value, SET_LINE)?;
                // In the place of the axis it replaces, else the innermost loop.
                axes.push(Axis {
                    key: o.key.clone(),
                    values,
                    line,
                });
            } else {
                fixed.push((o.key.clone(), o.value.clone(), SET_LINE));
            }
        }
        // Axes in the file's order: the first is the outermost loop.
        axes.sort_by_key(|a| a.line);
        let n: usize = axes.iter().map(|a| a.values.len()).product();
        if n > MAX_POINTS {
            bail!(
                "{}: [{name}.grid] expands to {n} points, more than {MAX_POINTS}",
                self.path.display()
            );
        }
        Ok(Some(Section { name, fixed, axes }))
    }

    /// A point's keys as a table.
    fn table(point: &Point) -> toml::Table {
        point
            .iter()
            .map(|(k, v, _)| (k.clone(), v.clone()))
            .collect()
    }

    /// The point's typed form; a bad value names its key and line.
    fn typed<T: serde::de::DeserializeOwned>(
        &self,
        section: &Section,
        point: &Point,
    ) -> anyhow::Result<T> {
        serde_path_to_error::deserialize(Value::Table(Self::table(point))).map_err(|e| {
            let key = e.path().to_string();
            let top = key.split('.').next().unwrap_or(&key).to_string();
            let line = section.line_of(&top).unwrap_or(0);
            self.fail(line, &format!("{}.{key}", section.name), e.inner())
        })
    }
}

/// A readable id of a point: its axis values.
fn point_id(section: &Section, point: &Point) -> String {
    let axes: HashSet<&str> = section.axes.iter().map(|a| a.key.as_str()).collect();
    let parts: Vec<String> = point
        .iter()
        .filter(|(k, ..)| axes.contains(k.as_str()))
        .map(|(k, v, _)| {
            let v = match v {
                Value::String(s) => s.clone(),
                other => other.to_string(),
            };
            format!("{k}={v}")
        })
        .collect();
    if parts.is_empty() {
        "default".into()
    } else {
        parts.join(",")
    }
}

/// A path written in an experiment file: as given (relative to the working directory).
fn path_value(v: &Value) -> Option<PathBuf> {
    v.as_str().map(PathBuf::from)
}

impl Experiment {
    /// Reads, checks and expands an experiment file.
    #[cfg(test)]
    pub fn read(path: &Path) -> anyhow::Result<Experiment> {
        Self::read_with(path, &[])
    }

    /// Reads an experiment file with `--set` overrides, checks and expands it.
    pub fn read_with(path: &Path, overrides: &[Override]) -> anyhow::Result<Experiment> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let r = Reader {
            path,
            text: &text,
            overrides,
        };
        let top: BTreeMap<String, Spanned<Value>> =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        for (k, v) in &top {
            if !TOP_KEYS.contains(&k.as_str()) {
                return Err(r.fail(
                    r.line(v.span()),
                    k,
                    format!("unknown key (known: {})", TOP_KEYS.join(", ")),
                ));
            }
        }
        let name = match top.get("name") {
            Some(v) => match v.get_ref().as_str() {
                Some(s) if !s.is_empty() && !s.contains(['/', '\\']) => s.to_string(),
                _ => {
                    return Err(r.fail(
                        r.line(v.span()),
                        "name",
                        "must be a non-empty string without slashes",
                    ));
                }
            },
            None => bail!("{}: key `name` is missing", path.display()),
        };
        let mut reports = Vec::new();
        if let Some(v) = top.get("reports") {
            let line = r.line(v.span());
            let items = v
                .get_ref()
                .as_array()
                .ok_or_else(|| r.fail(line, "reports", "must be a list"))?;
            for item in items {
                let kind = item.as_str().and_then(ReportKind::parse).ok_or_else(|| {
                    r.fail(
                        line,
                        "reports",
                        format!(
                            "unknown report `{item}` (known: {})",
                            ReportKind::ALL.map(|k| k.name()).join(", ")
                        ),
                    )
                })?;
                reports.push(kind);
            }
        }
        let policies = Self::policies(&r, top.get("policies"))?;
        let spans: Spans =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let grids: GridSpans =
            toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
        let mut train_keys: Vec<&str> = training::KEYS
            .iter()
            .copied()
            .filter(|k| !["out", "checkpoint"].contains(k))
            .collect();
        train_keys.extend(["base", "scale"]);
        let train_section = r.section("train", spans.train, grids.train, &train_keys)?;
        let solve_section = r.section("solve", spans.solve, grids.solve, SOLVE_KEYS)?;
        if train_section.is_none() && solve_section.is_none() {
            bail!(
                "{}: nothing to run: add a [train] or a [solve] section",
                path.display()
            );
        }
        let train = match &train_section {
            Some(s) => Self::train_jobs(&r, s)?,
            None => Vec::new(),
        };
        let (solve_points, solve) = match &solve_section {
            Some(s) => Self::solve_jobs(&r, s, &policies)?,
            None => (Vec::new(), Vec::new()),
        };
        Ok(Experiment {
            name,
            file: path.to_path_buf(),
            overrides: overrides.to_vec(),
            reports,
            policies,
            train,
            solve_points,
            solve,
        })
    }

    fn policies(
        r: &Reader,
        value: Option<&Spanned<Value>>,
    ) -> anyhow::Result<BTreeMap<String, PolicySource>> {
        let Some(value) = value else {
            return Ok(BTreeMap::new());
        };
        let line = r.line(value.span());
        let table = value.get_ref().as_table().ok_or_else(|| {
            r.fail(
                line,
                "policies",
                "must be a table of name = \"file\" entries",
            )
        })?;
        let mut out = BTreeMap::new();
        for (name, v) in table {
            let key = format!("policies.{name}");
            let file = path_value(v).ok_or_else(|| {
                r.fail(
                    line,
                    &key,
                    "must be the path of a .toml or .safetensors file",
                )
            })?;
            let source = if file.extension().is_some_and(|e| e == "toml") {
                let train =
                    TrainFile::read(&file).map_err(|e| r.fail(line, &key, format!("{e:#}")))?;
                PolicySource::Train {
                    file,
                    train: Box::new(train),
                }
            } else {
                if !file.exists() {
                    return Err(r.fail(line, &key, format!("no checkpoint at {}", file.display())));
                }
                PolicySource::Checkpoint(file)
            };
            out.insert(name.clone(), source);
        }
        Ok(out)
    }

    fn train_jobs(r: &Reader, section: &Section) -> anyhow::Result<Vec<TrainJob>> {
        let mut jobs = Vec::new();
        let mut seen = HashSet::new();
        for point in section.points() {
            let mut table = Reader::table(&point);
            let base = match table.remove("base") {
                Some(v) => {
                    let line = section.line_of("base").unwrap_or(0);
                    let file = path_value(&v)
                        .ok_or_else(|| r.fail(line, "train.base", "must be a path"))?;
                    training::read_table(&file)
                        .map_err(|e| r.fail(line, "train.base", format!("{e:#}")))?
                }
                None => toml::Table::new(),
            };
            if let Some(scale) = table.remove("scale") {
                table.insert("scales".into(), Value::Array(vec![scale]));
            }
            let mut merged = base;
            merged.remove("out");
            merged.remove("checkpoint");
            merged.extend(table);
            let train = TrainFile::from_table(merged).map_err(|e| {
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

    fn solve_jobs(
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
            if !crate::methods::known(&p.method) {
                return Err(r.fail(
                    at("method"),
                    "solve.method",
                    format!(
                        "unknown method `{}` (known: {})",
                        p.method,
                        crate::methods::names()
                    ),
                ));
            }
            let (uavs, targets) = match (&p.scale, p.uavs, p.targets) {
                (Some(s), None, None) => uav_model::generator::parse_scale(s).ok_or_else(|| {
                    r.fail(
                        at("scale"),
                        "solve.scale",
                        format!("`{s}` is not a scale like \"10x3\" (UAVs x targets, targets 3, 6 or 10)"),
                    )
                })?,
                (None, Some(m), Some(n)) => {
                    if m == 0 || Formation::paper(n).is_none() {
                        return Err(r.fail(
                            at(if m == 0 { "uavs" } else { "targets" }),
                            if m == 0 { "solve.uavs" } else { "solve.targets" },
                            format!("{m} UAVs x {n} targets: needs at least 1 UAV and 3, 6 or 10 targets"),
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
            ];
            if let Some((_, key, why)) = checks.iter().find(|c| c.0) {
                return Err(r.fail(at(key), &format!("solve.{key}"), why));
            }
            let rl = is_rl(p.method.strip_suffix("+polish").unwrap_or(&p.method));
            if rl {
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
            let policy = if rl { p.policy.clone() } else { None };
            let ga = is_ga(&p.method).then_some((p.generations, p.population));
            for k in 0..p.repeats {
                let seed = p.seed + k;
                let instance = format!(
                    "{uavs}x{targets}-{}-{}-T{}-s{seed}",
                    p_mode_name(p.p_mode),
                    p.distance_model.as_str(),
                    p.time_limit_h
                );
                let mut id = format!("{instance}/{}", p.method);
                if let Some(policy) = &policy {
                    id.push_str(&format!("/policy={policy}"));
                }
                if let Some((g, n)) = ga {
                    id.push_str(&format!("/ga={g}x{n}"));
                }
                if seen.insert(id.clone()) {
                    jobs.push(SolveJob {
                        id,
                        instance,
                        uavs,
                        targets,
                        p_mode: p.p_mode,
                        distance_model: p.distance_model,
                        time_limit_h: p.time_limit_h,
                        seed,
                        method: p.method.clone(),
                        policy: policy.clone(),
                        ga,
                    });
                }
            }
            points.push(p);
        }
        Ok((points, jobs))
    }
}

pub fn p_mode_name(p: PMode) -> &'static str {
    match p {
        PMode::Pair => "pair",
        PMode::Uav => "uav",
        PMode::Constant => "constant",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn read(text: &str) -> anyhow::Result<Experiment> {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, text).unwrap();
        Experiment::read(&path)
    }

    const GOOD: &str = "name = \"t\"\nreports = [\"table5\"]\n\n[solve]\nrepeats = 2\nseed = 7\n\n[solve.grid]\nscale = [\"10x3\", \"20x6\"]\nmethod = [\"rsa\", \"greedy\"]\n";

    #[test]
    fn expands_lists_in_file_order_with_repeats() {
        let e = read(GOOD).unwrap();
        let ids: Vec<&str> = e.solve.iter().map(|j| j.id.as_str()).collect();
        assert_eq!(ids.len(), 8);
        assert_eq!(ids[0], "10x3-pair-sequential-T0.1-s7/rsa");
        assert_eq!(ids[1], "10x3-pair-sequential-T0.1-s8/rsa");
        assert_eq!(ids[2], "10x3-pair-sequential-T0.1-s7/greedy");
        assert_eq!(ids[4], "20x6-pair-sequential-T0.1-s7/rsa");
        assert_eq!(e.reports, [ReportKind::Table5]);
    }

    #[test]
    fn expands_ranges_and_drops_duplicate_jobs() {
        let e = read(
            "name = \"r\"\n[solve]\nrepeats = 1\n[solve.grid]\nuavs = { from = 5, to = 20, step = 5 }\ntargets = [3]\nmethod = [\"greedy\"]\ngenerations = [10, 20]\n",
        )
        .unwrap();
        // generations does not change what greedy computes: one job per size.
        let uavs: Vec<usize> = e.solve.iter().map(|j| j.uavs).collect();
        assert_eq!(uavs, [5, 10, 15, 20]);
        assert!(e.solve.iter().all(|j| j.ga.is_none()));
        let e = read("name = \"r\"\n[solve]\nrepeats = 1\nmethod = \"ga\"\nscale = \"10x3\"\n[solve.grid]\ngenerations = { from = 10, to = 30, step = 10 }\n").unwrap();
        let ga: Vec<_> = e.solve.iter().map(|j| j.ga).collect();
        assert_eq!(ga, [Some((10, 60)), Some((20, 60)), Some((30, 60))]);
    }

    #[test]
    fn bad_input_names_the_key_and_the_line() {
        let cases: Vec<(String, &[&str])> = vec![
            (
                GOOD.replace("\"greedy\"", "\"magic\""),
                &["line 10", "magic", "method"],
            ),
            (
                GOOD.replace("\"20x6\"", "\"20x7\""),
                &["line 9", "scale", "20x7"],
            ),
            (format!("{GOOD}colour = 3\n"), &["line 11", "colour"]),
            (
                GOOD.replace("seed = 7", "seed = \"x\""),
                &["line 6", "solve.seed"],
            ),
            (
                GOOD.replace("repeats = 2", "repeats = 2\np_mode = \"always\""),
                &["line 6", "p_mode", "always"],
            ),
            (
                GOOD.replace("[\"table5\"]", "[\"fig9\"]"),
                &["line 2", "reports", "fig9"],
            ),
            (format!("colour = 1\n{GOOD}"), &["line 1", "colour"]),
            (
                GOOD.replace("scale = [\"10x3\", \"20x6\"]", "scale = { from = 1 }"),
                &["line 9", "range"],
            ),
            (
                GOOD.replace("method = [\"rsa\", \"greedy\"]", "method = [\"rl-greedy\"]"),
                &["line 10", "policy"],
            ),
            (
                GOOD.replace("seed = 7", "seed = 7\nmethod = \"rsa\""),
                &["line 11", "fixed value"],
            ),
            (GOOD.replace("seed = 7", "seed = 7 7"), &["line 6"]),
        ];
        for (text, wanted) in cases {
            let e = format!("{:#}", read(&text).unwrap_err());
            for w in wanted {
                assert!(e.contains(w), "`{w}` not in: {e}\n--- for:\n{text}");
            }
        }
    }

    #[test]
    fn set_replaces_fixed_keys_and_axes() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("e.toml");
        std::fs::write(&path, GOOD).unwrap();
        let set = |s: &[&str]| -> anyhow::Result<Experiment> {
            let o: Vec<Override> = s.iter().map(|x| x.parse().unwrap()).collect();
            Experiment::read_with(&path, &o)
        };
        let e = set(&["solve.grid.scale=[\"10x3\"]", "solve.repeats=1"]).unwrap();
        assert_eq!(e.solve.len(), 2);
        // An axis becomes a fixed value; a bare word is a string.
        let e = set(&["solve.method=greedy", "solve.p_mode=constant"]).unwrap();
        assert!(
            e.solve
                .iter()
                .all(|j| j.method == "greedy" && j.p_mode == PMode::Constant)
        );
        assert_eq!(e.solve.len(), 4);
        let err = format!("{:#}", set(&["solve.colour=3"]).unwrap_err());
        assert!(
            err.contains("--set") && err.contains("solve.colour"),
            "{err}"
        );
        let err = format!("{:#}", set(&["solve.p_mode=always"]).unwrap_err());
        assert!(err.contains("--set") && err.contains("always"), "{err}");
        assert!("name=x".parse::<Override>().is_err());
        assert!("fleet.workers=1".parse::<Override>().is_err());
    }

    #[test]
    fn train_grid_overrides_a_base_file() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("base.toml");
        std::fs::write(
            &base,
            "episodes = 100\nepisodes_per_update = 8\nseed = 0\ngamma = 0.98\nlr_policy = 1e-4\nlr_critic = 1e-3\nbaseline = \"shared\"\nscales = [\"10x3\"]\nvalidation_instances = 4\nvalidate_every = 50\nout = \"somewhere\"\n",
        )
        .unwrap();
        let text = format!(
            "name = \"f\"\n[train]\nbase = \"{}\"\nepisodes = 30\n[train.grid]\nseed = {{ from = 0, to = 2 }}\nbaseline = [\"none\", \"critic\"]\nscale = [\"10x10\"]\n",
            base.display()
        );
        let e = read(&text).unwrap();
        assert_eq!(e.train.len(), 6);
        assert_eq!(e.train[0].id, "seed=0,baseline=none,scale=10x10");
        assert_eq!(e.train[5].id, "seed=2,baseline=critic,scale=10x10");
        assert!(
            e.train
                .iter()
                .all(|j| j.train.episodes == 30 && j.train.out.is_none())
        );
        assert_eq!(e.train[0].train.scales, ["10x10"]);
        let e = format!(
            "{:#}",
            read(&text.replace("\"critic\"", "\"magic\"")).unwrap_err()
        );
        assert!(
            e.contains("line 7") && e.contains("baseline") && e.contains("magic"),
            "{e}"
        );
        let e = format!(
            "{:#}",
            read(&text.replace("\"10x10\"", "\"10x11\"")).unwrap_err()
        );
        assert!(e.contains("line 8") && e.contains("10x11"), "{e}");
    }
}
