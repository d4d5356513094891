//! Algorithm 1's configuration (Sec. 3.2) and the network's shape: plain data, what a
//! training file resolves to and what every process of a run agrees on.

use serde::{Deserialize, Serialize};
use uav_model::DistanceModel;
use uav_model::generator::PMode;

/// Everything Algorithm 1 is configured by.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrainConfig {
    pub episodes: usize,
    pub episodes_per_update: usize,
    pub lr_policy: f64,
    pub lr_critic: f64,
    /// How both learning rates change over the run.
    #[serde(default)]
    pub lr_schedule: LrSchedule,
    pub gamma: f64,
    pub baseline: Baseline,
    /// How the shared baseline's advantages are scaled.
    pub advantage: Advantage,
    /// Rollouts per instance in an update (the group of the shared baseline).
    pub samples_per_instance: usize,
    pub entropy: f64,
    pub seed: u64,
    /// Training scales (UAVs, targets), taken in turn by the tasks. Targets in the paper's
    /// formation where it has one of that size (3, 6 or 10), uniform otherwise.
    pub scales: Vec<(usize, usize)>,
    /// How p is drawn, taken in turn after each round of the scales.
    pub p_modes: Vec<PMode>,
    /// Distance models, taken in turn after each round of scales and p modes.
    pub distance_models: Vec<DistanceModel>,
    /// Validation instances per validation scale.
    pub validation_instances: usize,
    pub validate_every: usize,
    /// The scales the greedy decoder is validated on (paper formations, p per pair); empty:
    /// the first training scale.
    #[serde(default)]
    pub validation_scales: Vec<(usize, usize)>,
    /// Which policy the run exports: its last, or its best validated one.
    #[serde(default)]
    pub keep: Keep,
    /// Tasks played together as one batch: one forward pass per step for all their live
    /// rollouts. Chunks never span two updates, and the fleet's workers play whole chunks,
    /// so the curve depends on this number, never on how many workers there are.
    pub play_chunk: usize,
    /// The number format of the learning pass.
    pub precision: TrainPrecision,
    /// The share of an update's played steps its learning pass takes, in (0, 1]: each live
    /// step is drawn with this probability from the update's own stream and its loss
    /// weighted by the inverse, so the gradient stays an unbiased estimate of the full one
    /// at this share of the learning pass's compute. 1 learns from every step.
    pub step_fraction: f64,
    /// A policy checkpoint whose weights (policy, critic and batch-norm statistics) a fresh
    /// run starts from instead of random ones, with fresh optimizers and episode count: a
    /// stage of a curriculum. Its network sizes are the run's.
    pub init_from: Option<std::path::PathBuf>,
    /// A classical method (`greedy+polish`, ...) whose solutions the rollouts play instead
    /// of sampling from the policy, and which the actor learns to reproduce: its loss is the
    /// cross-entropy of the teacher's steps (behaviour cloning), whatever the baseline (a
    /// critic still learns their returns). `None`: Algorithm 1 as configured.
    #[serde(default)]
    pub imitate: Option<String>,
    /// How a teacher's solution's steps are ordered (its UAVs' steps interleave freely).
    #[serde(default)]
    pub imitate_order: ImitationOrder,
    /// What the actor learns of a teacher's steps.
    #[serde(default)]
    pub imitate_loss: ImitationLoss,
    /// Which statistics the policy's batch norm normalizes with in the learning pass.
    #[serde(default)]
    pub batch_norm: BatchNormStats,
}

/// The statistics a learning pass's batch norm normalizes the policy's activations with.
/// Play, validation and decoding always use the running statistics.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BatchNormStats {
    /// Each pass chunk's own (training-mode batch norm, which also updates the running
    /// statistics): the paper's network. The function that learns is then not quite the
    /// one that played: on the default mixed policy, the played actions' log-probability
    /// is 0.4 (10x3) to 3.2 (50x10) lower per step in the pass than in play.
    #[default]
    Batch,
    /// The running statistics, frozen (the scales and shifts still learn): the pass learns
    /// exactly the policy that plays, as in fine-tuning a network with batch norm. For a
    /// run that starts from trained weights (`init_from`): from random weights the
    /// statistics would stay at their start.
    Running,
}

impl BatchNormStats {
    pub const ALL: [BatchNormStats; 2] = [BatchNormStats::Batch, BatchNormStats::Running];

    /// Its name in training files and the run's summary.
    pub fn as_str(self) -> &'static str {
        match self {
            BatchNormStats::Batch => "batch",
            BatchNormStats::Running => "running",
        }
    }
}

/// Which of the next steps of a teacher's solution (one per UAV with a planned target left,
/// see `uav_solvers::teacher`) an imitating rollout takes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImitationOrder {
    /// The largest marginal return, as greedy marginal return orders its own steps: the
    /// policy learns the teacher's solution and this order.
    #[default]
    Gain,
    /// The one the policy rates most likely: the policy learns which pairs to take and
    /// keeps its own order (the cross-entropy of its favourite among them).
    Policy,
}

impl ImitationOrder {
    /// Its name in training files.
    pub fn as_str(self) -> &'static str {
        match self {
            ImitationOrder::Gain => "gain",
            ImitationOrder::Policy => "policy",
        }
    }
}

/// What an imitating actor learns of a teacher's steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ImitationLoss {
    /// The step the rollout took: the cross-entropy -log pi(a_t | s_t).
    #[default]
    Step,
    /// Any of the teacher's next steps, one per UAV with a planned target left (read from
    /// the record: each UAV's next step in it, the rollout carrying out the plans in some
    /// order): -log sum over them of pi(a | s_t). The policy learns which pairs the plans
    /// take, never an order among the UAVs.
    Plans,
}

/// The number format a learning pass computes in.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TrainPrecision {
    /// Everything in f32.
    #[default]
    F32,
    /// The forward and backward passes in bfloat16 (AMX on CPUs that have it) from a
    /// bfloat16 copy of the weights, batch norm in f32; gradients, master weights and Adam's
    /// moments in f32.
    Bf16,
}

impl TrainPrecision {
    pub const ALL: [TrainPrecision; 2] = [TrainPrecision::F32, TrainPrecision::Bf16];

    /// Its name in training files, curves and flags.
    pub fn as_str(self) -> &'static str {
        match self {
            TrainPrecision::F32 => "f32",
            TrainPrecision::Bf16 => "bf16",
        }
    }
}

impl std::str::FromStr for TrainPrecision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        TrainPrecision::ALL
            .into_iter()
            .find(|p| p.as_str() == s)
            .ok_or_else(|| format!("unknown precision `{s}` (expected f32 or bf16)"))
    }
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 1000,
            episodes_per_update: 1,
            lr_policy: 1e-5,
            lr_critic: 1e-5,
            lr_schedule: LrSchedule::Constant,
            gamma: 0.98,
            baseline: Baseline::Critic,
            advantage: Advantage::Raw,
            samples_per_instance: 1,
            entropy: 0.0,
            seed: 0,
            scales: vec![(10, 3)],
            p_modes: vec![PMode::Pair],
            distance_models: vec![DistanceModel::Sequential],
            validation_instances: 20,
            validate_every: 100,
            validation_scales: Vec::new(),
            keep: Keep::Last,
            play_chunk: 8,
            precision: TrainPrecision::F32,
            step_fraction: 1.0,
            init_from: None,
            imitate: None,
            imitate_order: ImitationOrder::Gain,
            imitate_loss: ImitationLoss::Step,
            batch_norm: BatchNormStats::Batch,
        }
    }
}

impl TrainConfig {
    /// The scales validated on: `validation_scales`, or the first training scale.
    pub fn validation_scales(&self) -> Vec<(usize, usize)> {
        if self.validation_scales.is_empty() {
            self.scales.iter().take(1).copied().collect()
        } else {
            self.validation_scales.clone()
        }
    }
}

/// How the learning rates change over a run. The schedule spans the run's total episodes,
/// held here because a resumed run's `episodes` counts only those it lacks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LrSchedule {
    /// `lr_policy` and `lr_critic` throughout.
    #[default]
    Constant,
    /// Cosine decay: the rates times (1 + cos(pi e / episodes)) / 2 for the update that starts
    /// at episode e, from the full rates at the first update down towards 0 at the end.
    Cosine { episodes: usize },
}

impl LrSchedule {
    /// The names a training file's `lr_schedule` takes.
    pub const NAMES: [&str; 2] = ["constant", "cosine"];

    /// The schedule `name` over a run of `episodes` in all.
    pub fn named(name: &str, episodes: usize) -> Option<LrSchedule> {
        match name {
            "constant" => Some(LrSchedule::Constant),
            "cosine" => Some(LrSchedule::Cosine { episodes }),
            _ => None,
        }
    }

    /// Its name in training files.
    pub fn name(self) -> &'static str {
        match self {
            LrSchedule::Constant => "constant",
            LrSchedule::Cosine { .. } => "cosine",
        }
    }

    /// The same schedule over a run of `episodes` in all.
    pub fn over(self, episodes: usize) -> LrSchedule {
        match self {
            LrSchedule::Constant => LrSchedule::Constant,
            LrSchedule::Cosine { .. } => LrSchedule::Cosine { episodes },
        }
    }

    /// The factor of the learning rates for the update that starts at `episode`, in [0, 1].
    pub fn factor(self, episode: usize) -> f64 {
        match self {
            LrSchedule::Constant => 1.0,
            LrSchedule::Cosine { episodes } => {
                let done = episode.min(episodes) as f64 / episodes.max(1) as f64;
                0.5 * (1.0 + (std::f64::consts::PI * done).cos())
            }
        }
    }
}

/// Which of a run's policies it exports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Keep {
    /// The policy at the end of the run.
    #[default]
    Last,
    /// The policy of the validation with the highest ratio to greedy marginal return (the
    /// run folder's `best.safetensors`); the last one where nothing was validated.
    Best,
}

/// What REINFORCE subtracts from the return.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Baseline {
    /// Plain REINFORCE: delta = G_t.
    None,
    /// delta = G_t - v(s_t), the critic trained alongside (Algorithm 1).
    Critic,
    /// delta = E(rollout) - mean E of the instance's rollouts, for every step.
    Shared,
}

impl Baseline {
    pub const ALL: [Baseline; 3] = [Baseline::None, Baseline::Critic, Baseline::Shared];

    /// Its name in training files and curves.
    pub fn as_str(self) -> &'static str {
        match self {
            Baseline::None => "none",
            Baseline::Critic => "critic",
            Baseline::Shared => "shared",
        }
    }
}

impl std::str::FromStr for Baseline {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        Baseline::ALL
            .into_iter()
            .find(|b| b.as_str() == s)
            .ok_or_else(|| format!("unknown baseline `{s}` (expected none, critic or shared)"))
    }
}

/// The network's sizes (Table 4): hidden width H, communication stacks N, attention heads h
/// and the feed-forward layer's width.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NetworkConfig {
    pub hidden: i64,
    pub stacks: i64,
    pub heads: i64,
    pub ff: i64,
}

impl Default for NetworkConfig {
    fn default() -> Self {
        NetworkConfig {
            hidden: 128,
            stacks: 2,
            heads: 4,
            ff: 512,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cosine_schedule_falls_from_one_to_zero_over_the_run() {
        let s = LrSchedule::named("cosine", 100).unwrap();
        assert_eq!(s.factor(0), 1.0);
        assert!((s.factor(50) - 0.5).abs() < 1e-12);
        assert!(s.factor(100).abs() < 1e-12);
        assert!(s.factor(1000).abs() < 1e-12, "past the end it stays at 0");
        let f: Vec<f64> = (0..=100).map(|e| s.factor(e)).collect();
        assert!(f.windows(2).all(|w| w[1] <= w[0]), "it never rises");
        assert_eq!(s.over(40), LrSchedule::Cosine { episodes: 40 });
        assert_eq!(LrSchedule::Constant.over(40), LrSchedule::Constant);
        assert!((0..1000).all(|e| LrSchedule::Constant.factor(e) == 1.0));
        for name in LrSchedule::NAMES {
            assert_eq!(LrSchedule::named(name, 7).unwrap().name(), name);
        }
        assert_eq!(LrSchedule::named("linear", 7), None);
    }

    /// Files (serde) write `x` as `name`.
    fn assert_serde_name(x: &impl Serialize, name: &str) {
        assert_eq!(serde_json::to_string(x).unwrap(), format!("\"{name}\""));
    }

    #[test]
    fn a_baseline_has_one_name_in_files_curves_and_flags() {
        for b in Baseline::ALL {
            assert_serde_name(&b, b.as_str());
            assert_eq!(b.as_str().parse::<Baseline>(), Ok(b));
        }
        assert!("oracle".parse::<Baseline>().unwrap_err().contains("oracle"));
    }

    #[test]
    fn an_advantage_and_a_batch_norm_have_one_name_in_files_and_summaries() {
        for a in Advantage::ALL {
            assert_serde_name(&a, a.as_str());
        }
        for b in BatchNormStats::ALL {
            assert_serde_name(&b, b.as_str());
        }
    }

    #[test]
    fn a_precision_has_one_name_in_files_curves_and_flags() {
        for p in TrainPrecision::ALL {
            assert_serde_name(&p, p.as_str());
            assert_eq!(p.as_str().parse::<TrainPrecision>(), Ok(p));
        }
        assert!("f16".parse::<TrainPrecision>().unwrap_err().contains("f16"));
    }
}

/// How the shared baseline's advantages are scaled before they weigh a rollout's steps.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Advantage {
    /// E(rollout) minus its task's mean E, as it is: a task's weight in the update grows
    /// with the spread of its E and with its steps, so in a mixed-scale update the largest
    /// scales dominate.
    #[default]
    Raw,
    /// Divided by the standard deviation of its task's E and by the task's UAVs (its
    /// steps): every task of an update weighs alike, whatever its scale. A task whose
    /// rollouts all score the same teaches nothing either way.
    PerTask,
    /// Per step: the rollout's return from that step on (undiscounted, the E it still
    /// adds) minus the mean of its task's rollouts' returns from the same step index on. A
    /// step's advantage then leaves out the rewards before it, which its action cannot
    /// change (pure noise in its gradient), and still has a baseline that its action does
    /// not change but through its own share of the mean, as the raw one.
    ToGo,
    /// Self-labeling: the task's best rollout (the largest E, the first of a tie) weighs 1
    /// and the others 0, so the actor descends the cross-entropy of the best of its own
    /// samples (Corsini et al. 2024, "self-labeling"), and the learning pass skips the
    /// other rollouts' steps. It sharpens the policy towards its best sample: the loss has
    /// no negative weights, and with more rollouts per task the label is better while the
    /// pass costs the same.
    Best,
}

impl Advantage {
    pub const ALL: [Advantage; 4] = [
        Advantage::Raw,
        Advantage::PerTask,
        Advantage::ToGo,
        Advantage::Best,
    ];

    /// Its name in training files and curves.
    pub fn as_str(self) -> &'static str {
        match self {
            Advantage::Raw => "raw",
            Advantage::PerTask => "per-task",
            Advantage::ToGo => "to-go",
            Advantage::Best => "best",
        }
    }
}
