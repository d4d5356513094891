//! Training files (`experiments/train-*.toml`): their keys, their `base` files, and the
//! checked configuration they resolve to.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};
use uav_model::DistanceModel;
use uav_model::generator::{Layout, PMode};
use uav_plan::{
    Advantage, Baseline, BatchNormStats, ImitationLoss, ImitationOrder, Keep, LrSchedule,
    NetworkConfig, TrainConfig, TrainPrecision,
};

/// The `[fleet]` section of a training file.
#[derive(Debug, Clone, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FleetSection {
    pub workers: Option<usize>,
    pub max_policy_lag: Option<usize>,
}

/// A training file (`experiments/train-*.toml`).
#[derive(Debug, Clone, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TrainFile {
    pub episodes: usize,
    pub episodes_per_update: usize,
    pub seed: u64,
    pub gamma: f64,
    pub lr_policy: f64,
    pub lr_critic: f64,
    /// "constant" (default) or "cosine": both rates decayed from their values at the first
    /// update towards 0 at the run's last episode (the file's `episodes` or `--episodes`).
    #[serde(default = "constant")]
    pub lr_schedule: String,
    /// none, critic or shared.
    pub baseline: Baseline,
    /// The shared baseline's advantages: raw (E minus its task's mean), per-task (divided by
    /// the std of the task's E and by its UAVs, so every scale of a mixed update weighs
    /// alike), to-go (per step: the return from the step on minus its task's mean) or best
    /// (self-labeling: each task's best rollout weighs 1, the others 0).
    #[serde(default)]
    pub advantage: Advantage,
    #[serde(default = "one")]
    pub samples_per_instance: usize,
    #[serde(default)]
    pub entropy: f64,
    /// `MxN` (UAVs x targets): the paper's formation for 3, 6 or 10 targets, a uniform
    /// layout for any other count.
    pub scales: Vec<String>,
    /// How p is drawn: pair, uav or constant, taken in turn (default: pair).
    #[serde(default = "pair")]
    pub p_modes: Vec<PMode>,
    /// sequential or from-start, taken in turn (default: sequential).
    #[serde(default = "sequential")]
    pub distance_models: Vec<DistanceModel>,
    /// Validation instances per validation scale.
    pub validation_instances: usize,
    pub validate_every: usize,
    /// Scales the greedy decoder is validated on, `MxN` (paper formations, p per pair);
    /// default: the first of `scales`.
    #[serde(default)]
    pub validation_scales: Vec<String>,
    /// The policy the run exports: "last" (default) or "best", the one of the validation
    /// with the highest mean ratio to greedy marginal return.
    #[serde(default)]
    pub keep: Keep,
    /// Tasks played together as one batch (and what a fleet worker plays at a time).
    #[serde(default = "default_play_chunk")]
    pub play_chunk: usize,
    /// The learning pass's number format: "f32" or "bf16".
    #[serde(default)]
    pub precision: TrainPrecision,
    /// The share of each update's steps the learning pass takes (drawn at random, weighted
    /// by the inverse: unbiased), in (0, 1].
    #[serde(default = "one_f64")]
    pub step_fraction: f64,
    /// A policy checkpoint the run starts from instead of random weights (fresh optimizers
    /// and episode count): a curriculum stage. Its network must be the file's. "" means
    /// random weights (to undo a `base` file's).
    #[serde(default)]
    pub init_from: Option<PathBuf>,
    /// A classical method (`greedy+polish`, ...) whose solutions the rollouts play and the
    /// actor learns to reproduce (behaviour cloning); default: none, Algorithm 1.
    #[serde(default)]
    pub imitate: Option<String>,
    /// With `imitate`: which of the teacher's next steps a rollout takes, "gain" (default:
    /// the largest marginal return) or "policy" (the policy's favourite).
    #[serde(default)]
    pub imitate_order: ImitationOrder,
    /// With `imitate`: what the actor learns, "step" (default: the step taken) or "plans"
    /// (any of the teacher's next steps).
    #[serde(default)]
    pub imitate_loss: ImitationLoss,
    /// The statistics of the policy's batch norm in the learning pass: "batch" (default:
    /// each pass chunk's own, training mode) or "running" (the running statistics, frozen,
    /// as in play: the pass learns exactly the policy that played; needs `init_from`).
    #[serde(default)]
    pub batch_norm: BatchNormStats,
    /// Output folder for the curve and the checkpoint (`train --out` or the experiment's
    /// run folder otherwise).
    #[serde(default)]
    pub out: Option<PathBuf>,
    /// Where the final policy is also written (where `solve` looks by default).
    #[serde(default)]
    pub checkpoint: Option<PathBuf>,
    #[serde(default)]
    pub network: NetworkConfig,
    #[serde(default)]
    pub fleet: FleetSection,
}

fn constant() -> String {
    LrSchedule::Constant.name().into()
}

fn one() -> usize {
    1
}

fn pair() -> Vec<PMode> {
    vec![PMode::Pair]
}

fn sequential() -> Vec<DistanceModel> {
    vec![DistanceModel::Sequential]
}

fn one_f64() -> f64 {
    1.0
}

fn default_play_chunk() -> usize {
    TrainConfig::default().play_chunk
}

/// The keys a training file never takes from its `base`: where its own results go.
pub const OWN_KEYS: &[&str] = &["out", "checkpoint"];

/// `table`'s keys over `base`'s, less `base`'s [`OWN_KEYS`].
pub fn over_base(mut base: toml::Table, table: toml::Table) -> toml::Table {
    for key in OWN_KEYS {
        base.remove(*key);
    }
    base.extend(table);
    base
}

/// A training file's keys as a table, its `base` file's first (for experiments that
/// override some of them). `base = "other.toml"` names a training file whose keys this one
/// starts from, all but `out` and `checkpoint`, so a variant never writes over the
/// original's results.
pub fn read_table(path: &Path) -> anyhow::Result<toml::Table> {
    read_table_from(path, &mut Vec::new())
}

fn read_table_from(path: &Path, seen: &mut Vec<PathBuf>) -> anyhow::Result<toml::Table> {
    if seen.iter().any(|p| p == path) {
        bail!(
            "{}: key `base`: the files' bases form a cycle",
            path.display()
        );
    }
    seen.push(path.to_path_buf());
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut table: toml::Table =
        toml::from_str(&text).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))?;
    let Some(base) = table.remove("base") else {
        return Ok(table);
    };
    let Some(base) = base.as_str() else {
        bail!(
            "{}: key `base`: must be the path of a training file",
            path.display()
        );
    };
    let base = read_table_from(Path::new(base), seen)
        .with_context(|| format!("{}: key `base`", path.display()))?;
    Ok(over_base(base, table))
}

impl TrainFile {
    pub fn read(path: &Path) -> anyhow::Result<TrainFile> {
        let table = read_table(path)?;
        TrainFile::from_table(table).map_err(|e| anyhow::anyhow!("{}: {e}", path.display()))
    }

    /// From a table (a training file with an experiment's overrides); errors name the key.
    pub fn from_table(table: toml::Table) -> Result<TrainFile, String> {
        let file: TrainFile = serde_path_to_error::deserialize(toml::Value::Table(table))
            .map_err(|e| format!("key `{}`: {}", e.path(), e.inner()))?;
        file.config()?;
        Ok(file)
    }

    /// The checkpoint the run starts from: `init_from`, where it names one (`""` starts from
    /// random weights, also over a base file's start).
    fn start(&self) -> Option<&Path> {
        self.init_from
            .as_deref()
            .filter(|p| !p.as_os_str().is_empty())
    }

    /// The trainer's configuration and the network's shape, checked.
    pub fn config(&self) -> Result<(TrainConfig, NetworkConfig), String> {
        let parse = |key: &str, list: &[String]| {
            list.iter()
                .map(|s| {
                    Layout::Uniform.parse_scale(s).ok_or_else(|| {
                        format!("key `{key}`: `{s}` is not a scale like \"10x3\" (UAVs x targets, both at least 1)")
                    })
                })
                .collect::<Result<Vec<_>, _>>()
        };
        let scales = parse("scales", &self.scales)?;
        let validation_scales = parse("validation_scales", &self.validation_scales)?;
        let lr_schedule = LrSchedule::named(&self.lr_schedule, self.episodes).ok_or_else(|| {
            format!(
                "key `lr_schedule`: unknown schedule `{}` (expected {})",
                self.lr_schedule,
                LrSchedule::NAMES.join(" or ")
            )
        })?;
        // "" trains by Algorithm 1, also over a base file's teacher.
        let imitate = self.imitate.clone().filter(|m| !m.is_empty());
        if let Some(name) = &imitate {
            // Any method teaches: a classical one, or an RL one over the weights in training.
            name.parse::<uav_solvers::Method>()
                .map_err(|e| format!("key `imitate`: {e}"))?;
        }
        let n = &self.network;
        let checks = [
            (scales.is_empty(), "scales", "must name at least one scale"),
            (
                self.p_modes.is_empty(),
                "p_modes",
                "must name at least one p mode",
            ),
            (
                self.distance_models.is_empty(),
                "distance_models",
                "must name at least one distance model",
            ),
            (self.episodes == 0, "episodes", "must be at least 1"),
            (
                self.episodes_per_update == 0,
                "episodes_per_update",
                "must be at least 1",
            ),
            (
                self.samples_per_instance == 0,
                "samples_per_instance",
                "must be at least 1",
            ),
            (self.play_chunk == 0, "play_chunk", "must be at least 1"),
            (
                self.batch_norm == BatchNormStats::Running && self.start().is_none(),
                "batch_norm",
                "\"running\" freezes the start's statistics: it needs `init_from` (trained \
                 weights)",
            ),
            (
                imitate.is_some() && self.samples_per_instance != 1,
                "samples_per_instance",
                "must be 1 with `imitate`: every rollout of a task plays the same teacher steps",
            ),
            (
                self.advantage != Advantage::Raw && self.baseline != Baseline::Shared,
                "advantage",
                "scales the shared baseline's advantages: it needs baseline = \"shared\"",
            ),
            (
                self.advantage == Advantage::Best && self.samples_per_instance < 2,
                "advantage",
                "\"best\" learns each task's best rollout: it needs samples_per_instance >= 2",
            ),
            (
                !(self.step_fraction > 0.0 && self.step_fraction <= 1.0),
                "step_fraction",
                "must be in (0, 1]",
            ),
            (
                n.heads <= 0 || n.hidden <= 0 || n.hidden % n.heads != 0,
                "network.hidden",
                "must be a positive multiple of network.heads",
            ),
        ];
        if let Some((_, key, why)) = checks.iter().find(|c| c.0) {
            return Err(format!("key `{key}`: {why}"));
        }
        let config = TrainConfig {
            episodes: self.episodes,
            episodes_per_update: self.episodes_per_update,
            lr_policy: self.lr_policy,
            lr_critic: self.lr_critic,
            lr_schedule,
            gamma: self.gamma,
            baseline: self.baseline,
            advantage: self.advantage,
            samples_per_instance: self.samples_per_instance,
            entropy: self.entropy,
            seed: self.seed,
            scales,
            p_modes: self.p_modes.clone(),
            distance_models: self.distance_models.clone(),
            validation_instances: self.validation_instances,
            validate_every: self.validate_every,
            validation_scales,
            keep: self.keep,
            play_chunk: self.play_chunk,
            precision: self.precision,
            step_fraction: self.step_fraction,
            // "" starts from random weights, also over a base file's checkpoint.
            init_from: self.start().map(Path::to_path_buf),
            imitate,
            imitate_order: self.imitate_order,
            imitate_loss: self.imitate_loss,
            batch_norm: self.batch_norm,
        };
        Ok((config, self.network))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn write(dir: &Path, name: &str, text: &str) -> PathBuf {
        let path = dir.join(name);
        std::fs::write(&path, text).unwrap();
        path
    }

    /// A small training file's keys with this baseline, then `more`.
    fn small(baseline: &str, more: &str) -> String {
        format!(
            "episodes = 64\nepisodes_per_update = 8\nseed = 3\ngamma = 0.98\n\
             lr_policy = 2e-4\nlr_critic = 1e-3\nbaseline = \"{baseline}\"\n\
             samples_per_instance = 8\nvalidation_instances = 4\nvalidate_every = 32\n{more}"
        )
    }

    #[test]
    fn a_file_starts_from_its_base_but_never_takes_its_results() {
        let dir = tempfile::tempdir().unwrap();
        let base = write(
            dir.path(),
            "base.toml",
            &small(
                "shared",
                "scales = [\"10x3\", \"20x6\"]\nout = \"results/base\"\n\
                 checkpoint = \"checkpoints/base.safetensors\"\n",
            ),
        );
        let variant = write(
            dir.path(),
            "variant.toml",
            &format!(
                "base = {:?}\nadvantage = \"per-task\"\nseed = 4\n",
                base.display().to_string()
            ),
        );
        let file = TrainFile::read(&variant).unwrap();
        assert_eq!((file.seed, file.episodes), (4, 64));
        assert_eq!(file.advantage, Advantage::PerTask);
        assert_eq!(file.scales, ["10x3", "20x6"]);
        assert_eq!((file.out, file.checkpoint), (None, None));
        // A variant can undo its base's curriculum start with an empty path.
        let started = write(
            dir.path(),
            "started.toml",
            &format!(
                "base = {:?}\ninit_from = \"checkpoints/p.safetensors\"\n",
                base.display().to_string()
            ),
        );
        let (config, _) = TrainFile::read(&started).unwrap().config().unwrap();
        assert_eq!(config.init_from, Some("checkpoints/p.safetensors".into()));
        let scratch = write(
            dir.path(),
            "scratch.toml",
            &format!(
                "base = {:?}\ninit_from = \"\"\n",
                started.display().to_string()
            ),
        );
        let (config, _) = TrainFile::read(&scratch).unwrap().config().unwrap();
        assert_eq!(config.init_from, None);

        let bad = write(dir.path(), "bad.toml", "base = \"no/such.toml\"\n");
        let err = format!("{:#}", TrainFile::read(&bad).unwrap_err());
        assert!(err.contains("bad.toml") && err.contains("base"), "{err}");
        let cycle = dir.path().join("cycle.toml");
        std::fs::write(
            &cycle,
            format!("base = {:?}\n", cycle.display().to_string()),
        )
        .unwrap();
        let err = format!("{:#}", TrainFile::read(&cycle).unwrap_err());
        assert!(err.contains("cycle"), "{err}");
    }

    #[test]
    fn running_batch_norm_statistics_need_a_trained_start() {
        let dir = tempfile::tempdir().unwrap();
        let running = |start: &str| {
            let text = small(
                "shared",
                &format!("scales = [\"10x3\"]\nbatch_norm = \"running\"\n{start}"),
            );
            TrainFile::read(&write(dir.path(), "running.toml", &text))
        };
        let file = running("init_from = \"checkpoints/p.safetensors\"\n").unwrap();
        assert_eq!(file.batch_norm, BatchNormStats::Running);
        let err = format!("{:#}", running("").unwrap_err());
        assert!(
            err.contains("running.toml") && err.contains("key `batch_norm`"),
            "{err}"
        );
        let text = small("shared", "scales = [\"10x3\"]\nbatch_norm = \"frozen\"\n");
        let err = format!(
            "{:#}",
            TrainFile::read(&write(dir.path(), "typo.toml", &text)).unwrap_err()
        );
        assert!(err.contains("typo.toml") && err.contains("frozen"), "{err}");
    }

    #[test]
    fn the_best_rollout_needs_rollouts_to_choose_from() {
        let dir = tempfile::tempdir().unwrap();
        let base = write(
            dir.path(),
            "base.toml",
            &small("shared", "scales = [\"10x3\"]\n"),
        );
        let best = |samples: usize| {
            let text = format!(
                "base = {:?}\nadvantage = \"best\"\nsamples_per_instance = {samples}\n",
                base.display().to_string()
            );
            let path = write(dir.path(), "best.toml", &text);
            TrainFile::read(&path)
        };
        assert_eq!(best(4).unwrap().advantage, Advantage::Best);
        let err = format!("{:#}", best(1).unwrap_err());
        assert!(
            err.contains("best.toml") && err.contains("key `advantage`"),
            "{err}"
        );
    }

    #[test]
    fn per_task_advantages_need_the_shared_baseline() {
        let dir = tempfile::tempdir().unwrap();
        let path = write(
            dir.path(),
            "critic.toml",
            &small("critic", "advantage = \"per-task\"\nscales = [\"10x3\"]\n"),
        );
        let err = format!("{:#}", TrainFile::read(&path).unwrap_err());
        assert!(
            err.contains("critic.toml") && err.contains("key `advantage`"),
            "{err}"
        );
    }

    #[test]
    fn validation_scales_and_the_kept_policy_are_read_and_checked() {
        let dir = tempfile::tempdir().unwrap();
        let path = write(
            dir.path(),
            "best.toml",
            &small(
                "shared",
                "scales = [\"10x3\"]\nvalidation_scales = [\"10x10\", \"50x6\"]\nkeep = \"best\"\n",
            ),
        );
        let (config, _) = TrainFile::read(&path).unwrap().config().unwrap();
        assert_eq!(config.validation_scales(), [(10, 10), (50, 6)]);
        assert_eq!(config.keep, Keep::Best);
        let plain = write(
            dir.path(),
            "plain.toml",
            &small("shared", "scales = [\"20x6\"]\n"),
        );
        let (config, _) = TrainFile::read(&plain).unwrap().config().unwrap();
        assert_eq!(
            (config.validation_scales(), config.keep),
            (vec![(20, 6)], Keep::Last)
        );
        for (name, more, key) in [
            (
                "scale.toml",
                "validation_scales = [\"10by3\"]\n",
                "validation_scales",
            ),
            ("keep.toml", "keep = \"first\"\n", "keep"),
        ] {
            let path = write(
                dir.path(),
                name,
                &small("shared", &format!("scales = [\"10x3\"]\n{more}")),
            );
            let err = format!("{:#}", TrainFile::read(&path).unwrap_err());
            assert!(
                err.contains(name) && err.contains(&format!("`{key}`")),
                "{err}"
            );
        }
    }

    #[test]
    fn the_learning_rate_schedule_spans_the_file_s_episodes() {
        let dir = tempfile::tempdir().unwrap();
        let read = |name: &str, more: &str| {
            let path = write(
                dir.path(),
                name,
                &small("shared", &format!("scales = [\"10x3\"]\n{more}")),
            );
            TrainFile::read(&path).map(|f| f.config().unwrap().0.lr_schedule)
        };
        assert_eq!(read("plain.toml", "").unwrap(), LrSchedule::Constant);
        assert_eq!(
            read("cosine.toml", "lr_schedule = \"cosine\"\n").unwrap(),
            LrSchedule::Cosine { episodes: 64 }
        );
        let err = format!(
            "{:#}",
            read("linear.toml", "lr_schedule = \"linear\"\n").unwrap_err()
        );
        assert!(
            err.contains("linear.toml")
                && err.contains("key `lr_schedule`")
                && err.contains("constant or cosine"),
            "{err}"
        );
    }

    #[test]
    fn a_teacher_is_a_known_method_and_plays_one_rollout_per_task() {
        let dir = tempfile::tempdir().unwrap();
        let read = |name: &str, samples: usize, imitate: &str| {
            let text = small("none", &format!("scales = [\"10x3\"]\n{imitate}")).replace(
                "samples_per_instance = 8",
                &format!("samples_per_instance = {samples}"),
            );
            TrainFile::read(&write(dir.path(), name, &text)).map(|f| f.config().unwrap().0)
        };
        let taught = read("taught.toml", 1, "imitate = \"greedy+polish\"\n").unwrap();
        assert_eq!(taught.imitate.as_deref(), Some("greedy+polish"));
        // An RL method is decoded by the learning policy itself.
        let own = read("own.toml", 1, "imitate = \"rl-greedy+polish\"\n").unwrap();
        assert_eq!(own.imitate.as_deref(), Some("rl-greedy+polish"));
        assert_eq!(own.imitate_loss, ImitationLoss::Step);
        let set = "imitate = \"greedy+polish\"\nimitate_loss = \"plans\"\n";
        assert_eq!(
            read("plans.toml", 1, set).unwrap().imitate_loss,
            ImitationLoss::Plans
        );
        assert_eq!(read("plain.toml", 8, "").unwrap().imitate, None);
        // "" trains by Algorithm 1, also over a base file's teacher.
        assert_eq!(
            read("undone.toml", 8, "imitate = \"\"\n").unwrap().imitate,
            None
        );
        for (name, samples, imitate, key) in [
            (
                "typo.toml",
                1,
                "imitate = \"greedy+polsh\"\n",
                "key `imitate`",
            ),
            (
                "eight.toml",
                8,
                "imitate = \"greedy\"\n",
                "key `samples_per_instance`",
            ),
            (
                "loss.toml",
                1,
                "imitate = \"greedy\"\nimitate_loss = \"set\"\n",
                "key `imitate_loss`",
            ),
        ] {
            let err = format!("{:#}", read(name, samples, imitate).unwrap_err());
            assert!(err.contains(name) && err.contains(key), "{err}");
        }
    }
}
