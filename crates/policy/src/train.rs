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
use crate::learn::{self, UpdateStats};
use crate::network::NetworkConfig;
use crate::policy::{Policy, PolicyError};
use crate::rollout::{episodes_per_update, play_task, tasks_per_update};

/// Everything Algorithm 1 is configured by.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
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
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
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

    /// A run's policy and state: resumed from the checkpoint `resume_from`, or fresh (the
    /// initial weights drawn from `config.seed`).
    pub fn start(
        config: &TrainConfig,
        network: NetworkConfig,
        device: tch::Device,
        resume_from: Option<&Path>,
    ) -> Result<(Policy, Self), PolicyError> {
        Ok(match resume_from {
            Some(path) => {
                let policy = Policy::load(path, device)?;
                let state = TrainState::resume(&policy, config, path)?;
                (policy, state)
            }
            None => {
                let policy = Policy::seeded(network, device, config.seed);
                let state = TrainState::new(&policy, config);
                (policy, state)
            }
        })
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

/// A record held for an update: an owned buffer, or a sample in shared memory.
pub trait HoldsRecord {
    fn record(&self) -> Record<'_>;
}

impl HoldsRecord for RecordBuf {
    fn record(&self) -> Record<'_> {
        RecordBuf::record(self)
    }
}

/// Where an update's records come from.
pub trait Rollouts {
    type Held: HoldsRecord;

    /// The records of tasks `first .. first + count`, in task order; `None` when `stop` was
    /// set before they were all there.
    fn gather(
        &mut self,
        policy: &Policy,
        first: u64,
        count: usize,
        stop: &AtomicBool,
    ) -> Result<Option<Vec<Self::Held>>, PolicyError>;

    /// Called after every update with the number of updates made so far.
    fn updated(
        &mut self,
        _policy: &Policy,
        _updates: u64,
        _stats: &UpdateStats,
    ) -> Result<(), PolicyError> {
        Ok(())
    }
}

/// The single-process trainer's rollouts: every task played here, in order.
pub struct PlayHere<'a>(pub &'a TrainConfig);

impl Rollouts for PlayHere<'_> {
    type Held = RecordBuf;

    fn gather(
        &mut self,
        policy: &Policy,
        first: u64,
        count: usize,
        _stop: &AtomicBool,
    ) -> Result<Option<Vec<RecordBuf>>, PolicyError> {
        Ok(Some(
            (first..first + count as u64)
                .map(|k| play_task(policy, self.0, k))
                .collect(),
        ))
    }
}
/// Trains `policy` in place for `config.episodes` more episodes from `state`, playing
/// every task here; every curve row goes to `curve` as it is made. Stops early, between
/// updates, when `stop` is set (Ctrl-C): `state` then says how far it got.
pub fn train(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
) -> Result<Vec<CurveRow>, PolicyError> {
    train_with(policy, config, state, curve, stop, &mut PlayHere(config))
}

/// [`train`] with the records from `rollouts` (the fleet's learner passes its workers').
pub fn train_with<R: Rollouts>(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
    rollouts: &mut R,
) -> Result<Vec<CurveRow>, PolicyError> {
    let first_episode = state.episode;
    let (vu, vv) = config.scales[0];
    let validation: Vec<Scenario> = (0..config.validation_instances as u64)
        .map(|k| generate(&GeneratorConfig::paper(vu, vv), VALIDATION_SEED + k))
        .collect();
    let tasks = tasks_per_update(config);
    let per_update = episodes_per_update(config);
    let mut rows = Vec::new();
    let mut update = first_episode / per_update;
    while state.episode < first_episode + config.episodes && !stop.load(Ordering::Relaxed) {
        let Some(held) = rollouts.gather(policy, (update * tasks) as u64, tasks, stop)? else {
            break;
        };
        let views: Vec<Record> = held.iter().map(HoldsRecord::record).collect();
        let stats = learn::update(policy, config, state, &views);
        drop(views);
        drop(held);
        let scales = stats.scales.iter().copied();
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
        rollouts.updated(policy, update as u64, &stats)?;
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

/// [`train_with`] in chunks of about `validate_every` episodes, saving `policy` with its
/// state to `checkpoint` after each chunk and when stopped: a crash loses at most one chunk,
/// Ctrl-C nothing.
pub fn train_checkpointed<R: Rollouts>(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
    rollouts: &mut R,
    checkpoint: &Path,
) -> Result<Vec<CurveRow>, PolicyError> {
    let per_update = episodes_per_update(config);
    let chunk = config.validate_every.max(per_update).div_ceil(per_update) * per_update;
    let target = state.episode + config.episodes;
    let mut rows = Vec::new();
    while state.episode < target && !stop.load(Ordering::Relaxed) {
        let part = TrainConfig {
            episodes: chunk.min(target - state.episode),
            ..config.clone()
        };
        rows.extend(train_with(policy, &part, state, curve, stop, rollouts)?);
        state.save(policy, checkpoint)?;
    }
    Ok(rows)
}

/// The curve file `path`, ready to append to: a fresh one with its header, or (resuming at
/// `episode` > 0) the existing one cut back to the rows up to `episode`, so a curve that ran
/// ahead of its last checkpoint never holds an episode twice.
pub fn open_curve(
    path: &Path,
    episode: usize,
) -> Result<std::io::BufWriter<std::fs::File>, PolicyError> {
    let err = |message: String| PolicyError::Checkpoint {
        path: path.display().to_string(),
        message,
    };
    let mut text = format!("{CURVE_HEADER}\n");
    if episode > 0 {
        let old = std::fs::read_to_string(path)
            .map_err(|e| err(format!("reading it to continue it: {e}")))?;
        for line in old.lines().skip(1) {
            let n: usize = line
                .split(',')
                .next()
                .and_then(|e| e.parse().ok())
                .ok_or_else(|| err(format!("a row without an episode number: `{line}`")))?;
            if n <= episode {
                text.push_str(line);
                text.push('\n');
            }
        }
    }
    std::fs::write(path, &text).map_err(|e| err(e.to_string()))?;
    let file = std::fs::OpenOptions::new()
        .append(true)
        .open(path)
        .map_err(|e| err(e.to_string()))?;
    Ok(std::io::BufWriter::new(file))
}
