//! REINFORCE and REINFORCE with a critic baseline (Sec. 3.2, Algorithm 1), in one process.
//!
//! Each update plays its tasks ([`crate::rollout`]: `episodes_per_update` episodes on fresh
//! instances of the training scales, sampled from the current policy) and learns from their
//! records ([`crate::learn`]): for every step t, G_t = sum_{k>=t} gamma^(k-t) r_k and
//! delta = G_t - v(s_t) (delta = G_t without the critic); the critic descends
//! (G_t - v(s_t))^2 and the actor ascends gamma^t * delta * grad log pi(a_t | s_t), plus
//! `entropy` times the policy's entropy. Adam for both. The fleet (`worker` and `learner`)
//! runs the same two halves in separate processes.
//!
//! Beyond the paper, `Baseline::Shared` plays `samples_per_instance` rollouts of every
//! instance and uses each rollout's E minus the mean E of its instance's rollouts as the
//! advantage of all its steps (the shared baseline of POMO-style training), which needs no
//! critic and suits an episode whose return is the objective itself.
//!
//! Every `validate_every` episodes the greedy decoder is scored on a fixed validation set.
//! Same seed, same configuration, one thread: the same curve, whether the run went in one
//! go or was stopped and resumed from its checkpoint.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use tch::Tensor;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{Record, RecordBuf};
use uav_model::{Scenario, effectiveness};

use crate::decode::{Decoding, decode};

use crate::adam::Adam;
use crate::learn;
use crate::policy::{Policy, PolicyError};
use crate::rollout::{play_task, tasks_per_update};

/// Everything Algorithm 1 is configured by.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    pub episodes: usize,
    pub episodes_per_update: usize,
    pub lr_policy: f64,
    pub lr_critic: f64,
    pub gamma: f64,
    pub baseline: Baseline,
    /// Rollouts per instance in an update (the group of the shared baseline).
    pub samples_per_instance: usize,
    pub entropy: f64,
    pub seed: u64,
    /// Training scales (UAVs, targets), taken in turn by the updates.
    pub scales: Vec<(usize, usize)>,
    pub validation_instances: usize,
    pub validate_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 1000,
            episodes_per_update: 1,
            lr_policy: 1e-5,
            lr_critic: 1e-5,
            gamma: 0.98,
            baseline: Baseline::Critic,
            samples_per_instance: 1,
            entropy: 0.0,
            seed: 0,
            scales: vec![(10, 3)],
            validation_instances: 20,
            validate_every: 100,
        }
    }
}

/// What REINFORCE subtracts from the return.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// Plain REINFORCE: delta = G_t.
    None,
    /// delta = G_t - v(s_t), the critic trained alongside (Algorithm 1).
    Critic,
    /// delta = E(rollout) - mean E of the instance's rollouts, for every step.
    Shared,
}

impl std::str::FromStr for Baseline {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Baseline::None),
            "critic" => Ok(Baseline::Critic),
            "shared" => Ok(Baseline::Shared),
            other => Err(format!(
                "unknown baseline `{other}` (expected none, critic or shared)"
            )),
        }
    }
}

/// One row of the training curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRow {
    pub episode: usize,
    pub scale: (usize, usize),
    pub sampled_effectiveness: f64,
    pub loss: f64,
    pub critic_loss: f64,
    pub entropy: f64,
    /// Mean greedy E on the validation set, on the episodes where it is measured.
    pub validation_greedy: Option<f64>,
}

pub const CURVE_HEADER: &str =
    "episode,scale,sampled_effectiveness,loss,critic_loss,entropy,validation_greedy";

impl CurveRow {
    pub fn csv(&self) -> String {
        format!(
            "{},{}x{},{},{},{},{},{}",
            self.episode,
            self.scale.0,
            self.scale.1,
            self.sampled_effectiveness,
            self.loss,
            self.critic_loss,
            self.entropy,
            self.validation_greedy
                .map_or(String::new(), |v| v.to_string())
        )
    }
}

/// Seeds of validation instances are far from the training stream's.
const VALIDATION_SEED: u64 = 1 << 40;

/// Where a training run stands: episodes done and both optimizers' state. Saved in the
/// checkpoint (`train.episode`, `adam_policy.*`, `adam_critic.*`) beside the weights, so
/// `--resume` continues with the same moments and episode count.
pub struct TrainState {
    pub episode: usize,
    pub opt_policy: Adam,
    pub opt_critic: Adam,
}

impl TrainState {
    pub fn new(policy: &Policy, config: &TrainConfig) -> Self {
        TrainState {
            episode: 0,
            opt_policy: Adam::new(&policy.policy_vs, config.lr_policy),
            opt_critic: Adam::new(&policy.critic_vs, config.lr_critic),
        }
    }

    /// The state saved in the checkpoint at `path` (whose weights `policy` was loaded from).
    /// A checkpoint without one (a policy saved for inference only) is an error.
    pub fn resume(policy: &Policy, config: &TrainConfig, path: &Path) -> Result<Self, PolicyError> {
        let err = |message: String| PolicyError::Checkpoint {
            path: path.display().to_string(),
            message,
        };
        let tensors = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?;
        let get = |name: &str| tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t);
        let episode = get("train.episode")
            .ok_or_else(|| err("no training state (`train.episode`): a policy saved for inference only cannot be resumed".into()))?
            .int64_value(&[0]);
        let mut state = TrainState::new(policy, config);
        state.episode = episode as usize;
        state
            .opt_policy
            .load_state("adam_policy", get)
            .map_err(err)?;
        state
            .opt_critic
            .load_state("adam_critic", get)
            .map_err(err)?;
        Ok(state)
    }

    /// Saves `policy` with this state.
    pub fn save(&self, policy: &Policy, path: &Path) -> Result<(), PolicyError> {
        let mut extra = vec![(
            "train.episode".to_string(),
            Tensor::from_slice(&[self.episode as i64]),
        )];
        extra.extend(self.opt_policy.state("adam_policy"));
        extra.extend(self.opt_critic.state("adam_critic"));
        policy.save_with(path, extra)
    }
}

/// Trains `policy` in place for `config.episodes` more episodes from `state`; every curve
/// row goes to `curve` as it is made. Stops early, between updates, when `stop` is set
/// (Ctrl-C): `state` then says how far it got.
pub fn train(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
) -> Result<Vec<CurveRow>, PolicyError> {
    let first_episode = state.episode;
    let (vu, vv) = config.scales[0];
    let validation: Vec<Scenario> = (0..config.validation_instances as u64)
        .map(|k| generate(&GeneratorConfig::paper(vu, vv), VALIDATION_SEED + k))
        .collect();
    let tasks = tasks_per_update(config);
    let per_update = tasks * config.samples_per_instance.max(1);
    let mut rows = Vec::new();
    let mut update = first_episode / per_update;
    while state.episode < first_episode + config.episodes && !stop.load(Ordering::Relaxed) {
        let records: Vec<RecordBuf> = (0..tasks)
            .map(|g| play_task(policy, config, (update * tasks + g) as u64))
            .collect();
        let views: Vec<Record> = records.iter().map(RecordBuf::record).collect();
        let stats = learn::update(policy, config, state, &views);
        let scales = views.iter().flat_map(|r| {
            std::iter::repeat_n((r.shape.n_uavs, r.shape.n_targets), r.shape.rollouts)
        });
        for (e, scale) in stats.returns.iter().zip(scales) {
            state.episode += 1;
            let episode = state.episode;
            let validate =
                config.validate_every > 0 && episode.is_multiple_of(config.validate_every);
            let row = CurveRow {
                episode,
                scale,
                sampled_effectiveness: *e,
                loss: stats.loss,
                critic_loss: stats.critic_loss,
                entropy: stats.entropy,
                validation_greedy: validate.then(|| mean_greedy(policy, &validation)),
            };
            writeln!(curve, "{}", row.csv()).map_err(|e| PolicyError::Checkpoint {
                path: "training curve".into(),
                message: e.to_string(),
            })?;
            rows.push(row);
        }
        update += 1;
    }
    curve.flush().map_err(|e| PolicyError::Checkpoint {
        path: "training curve".into(),
        message: e.to_string(),
    })?;
    Ok(rows)
}

/// Mean E of the greedy decoder over `instances`.
pub fn mean_greedy(policy: &Policy, instances: &[Scenario]) -> f64 {
    let total: f64 = instances
        .iter()
        .map(|s| effectiveness(s, &decode(policy, s, Decoding::Greedy, 0)))
        .sum();
    total / instances.len().max(1) as f64
}
