//! REINFORCE and REINFORCE with a critic baseline (Sec. 3.2, Algorithm 1), in one process.
//!
//! Each update plays its tasks ([`crate::rollout`]: `episodes_per_update` episodes on fresh
//! instances of the training scales, sampled from the current policy, `play_chunk` tasks at
//! a time as one batch) and learns from their records ([`crate::learn`]): for every step t,
//! G_t = sum_{k>=t} gamma^(k-t) r_k and delta = G_t - v(s_t) (delta = G_t without the
//! critic); the critic descends (G_t - v(s_t))^2 and the actor ascends
//! gamma^t * delta * grad log pi(a_t | s_t), plus `entropy` times the policy's entropy.
//! Adam for both. The fleet (`worker` and `learner`)
//! runs the same two halves in separate processes.
//!
//! Beyond the paper, `Baseline::Shared` plays `samples_per_instance` rollouts of every
//! instance and uses each rollout's E minus the mean E of its instance's rollouts as the
//! advantage of all its steps (the shared baseline of POMO-style training), which needs no
//! critic and suits an episode whose return is the objective itself.
//!
//! Every `validate_every` episodes the greedy decoder is scored on a fixed validation set
//! (`validation_instances` per validation scale): its mean E, and its mean ratio to greedy
//! marginal return's E on the same instances, which `keep = "best"` selects the exported
//! policy by.
//! Same seed, same configuration, one thread: the same curve, whether the run went in one
//! go or was stopped and resumed from its checkpoint.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{Record, RecordBuf};
use uav_model::{Scenario, effectiveness};
use uav_plan::{
    CurvePoint, Keep, TrainConfig, chunk_tasks, chunks_before, episodes_per_update,
    tasks_per_update,
};

use crate::decode::{Decoding, decode};
use crate::learn::{self, UpdateStats};
use crate::policy::{Policy, PolicyError, Precision};
use crate::rollout::play_chunk;
use crate::state::TrainState;

/// Seeds of validation instances are far from the training stream's.
const VALIDATION_SEED: u64 = 1 << 40;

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

/// The single-process trainer's rollouts: every chunk of tasks played here, in order.
pub struct PlayHere<'a> {
    config: &'a TrainConfig,
    /// Called after every update with the number of updates made so far.
    each_update: Option<Box<dyn FnMut(u64) + 'a>>,
}

impl<'a> PlayHere<'a> {
    pub fn new(config: &'a TrainConfig) -> Self {
        PlayHere {
            config,
            each_update: None,
        }
    }

    /// Calls `f` after every update with the number of updates made so far (a progress
    /// line).
    pub fn each_update(self, f: impl FnMut(u64) + 'a) -> Self {
        PlayHere {
            each_update: Some(Box::new(f)),
            ..self
        }
    }
}

impl Rollouts for PlayHere<'_> {
    type Held = RecordBuf;

    fn gather(
        &mut self,
        policy: &Policy,
        first: u64,
        count: usize,
        _stop: &AtomicBool,
    ) -> Result<Option<Vec<RecordBuf>>, PolicyError> {
        let end = first + count as u64;
        let mut held = Vec::with_capacity(count);
        let mut chunk = chunks_before(self.config, first);
        loop {
            let tasks = chunk_tasks(self.config, chunk);
            if tasks.start >= end {
                break;
            }
            held.extend(play_chunk(
                policy,
                self.config,
                tasks.start..tasks.end.min(end),
            ));
            chunk += 1;
        }
        Ok(Some(held))
    }

    fn updated(
        &mut self,
        _policy: &Policy,
        updates: u64,
        _stats: &UpdateStats,
    ) -> Result<(), PolicyError> {
        if let Some(f) = &mut self.each_update {
            f(updates);
        }
        Ok(())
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
) -> Result<Vec<CurvePoint>, PolicyError> {
    train_with(
        policy,
        config,
        state,
        curve,
        stop,
        &mut PlayHere::new(config),
    )
}

/// [`train`] with the records from `rollouts` (the fleet's learner passes its workers').
pub fn train_with<R: Rollouts>(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
    rollouts: &mut R,
) -> Result<Vec<CurvePoint>, PolicyError> {
    let first_episode = state.episode;
    let validation = Validation::new(config);
    let tasks = tasks_per_update(config);
    let per_update = episodes_per_update(config);
    // The tasks are played in the training precision, from a copy made after each update.
    let play = Policy::play_precision(config.precision);
    policy.set_precision(play)?;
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
        policy.set_precision(play)?;
        let scales = stats.scales.iter().copied();
        for (e, scale) in stats.returns.iter().zip(scales) {
            state.episode += 1;
            let episode = state.episode;
            let validate =
                config.validate_every > 0 && episode.is_multiple_of(config.validate_every);
            // Validation decodes in f32 whatever the training precision, so that curves of
            // both precisions are scored alike.
            let (validation_greedy, validation_ratio) = if validate {
                policy.set_precision(Precision::F32)?;
                let (e, ratio) = validation.score(policy);
                policy.set_precision(play)?;
                (Some(e), Some(ratio))
            } else {
                (None, None)
            };
            let row = CurvePoint {
                episode,
                scale,
                sampled_effectiveness: *e,
                loss: stats.loss,
                critic_loss: stats.critic_loss,
                entropy: stats.entropy,
                validation_greedy,
                validation_ratio,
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

/// The validation instances and greedy marginal return's E on each.
pub struct Validation {
    instances: Vec<Scenario>,
    greedy: Vec<f64>,
}

impl Validation {
    /// `validation_instances` per validation scale, in the paper's formations with p per
    /// pair, from seeds far from the training stream's.
    pub fn new(config: &TrainConfig) -> Self {
        let instances: Vec<Scenario> = config
            .validation_scales()
            .into_iter()
            .flat_map(|(u, v)| {
                (0..config.validation_instances as u64)
                    .map(move |k| generate(&GeneratorConfig::paper(u, v), VALIDATION_SEED + k))
            })
            .collect();
        let greedy = instances
            .iter()
            .map(|s| {
                let mut env = uav_model::sim::Env::new(s);
                uav_solvers::greedy_episode(&mut env)
            })
            .collect();
        Validation { instances, greedy }
    }

    /// The greedy decoder's mean E and its mean ratio to greedy marginal return's.
    pub fn score(&self, policy: &Policy) -> (f64, f64) {
        let n = self.instances.len().max(1) as f64;
        let (total, ratio) =
            self.instances
                .iter()
                .zip(&self.greedy)
                .fold((0.0, 0.0), |(total, ratio), (s, &g)| {
                    let e = effectiveness(s, &decode(policy, s, Decoding::Greedy, 0));
                    (total + e, ratio + if g > 0.0 { e / g } else { 1.0 })
                });
        (total / n, ratio / n)
    }
}

/// Where `keep = "best"` saves the best validated policy: `best.safetensors` beside the
/// checkpoint (the run folder's [`uav_plan::RunFolder::best`]).
pub fn best_beside(checkpoint: &Path) -> std::path::PathBuf {
    uav_plan::RunFolder::new(checkpoint.parent().unwrap_or(Path::new("."))).best()
}

/// [`train_with`] in chunks of about `validate_every` episodes, saving `policy` with its
/// state to `checkpoint` after each chunk and when stopped: a crash loses at most one chunk,
/// Ctrl-C nothing. With `keep = "best"`, a chunk whose validation ratio beats every earlier
/// one also saves the policy (without state) to `best.safetensors` beside the checkpoint.
pub fn train_checkpointed<R: Rollouts>(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
    rollouts: &mut R,
    checkpoint: &Path,
) -> Result<Vec<CurvePoint>, PolicyError> {
    let per_update = episodes_per_update(config);
    let chunk = config.validate_every.max(per_update).div_ceil(per_update) * per_update;
    let target = state.episode + config.episodes;
    let mut rows = Vec::new();
    while state.episode < target && !stop.load(Ordering::Relaxed) {
        // Chunks end on multiples of `chunk`, also after a resume from a Ctrl-C mid-chunk,
        // so that every validation falls on a chunk's last update and can be kept.
        let end = (state.episode / chunk + 1) * chunk;
        let part = TrainConfig {
            episodes: end.min(target) - state.episode,
            ..config.clone()
        };
        let chunk_rows = train_with(policy, &part, state, curve, stop, rollouts)?;
        // A validation of the chunk's last update scored the policy about to be saved.
        let last_ratio = chunk_rows
            .iter()
            .rev()
            .take_while(|r| r.episode + per_update > state.episode)
            .find_map(|r| r.validation_ratio);
        if config.keep == Keep::Best
            && let Some(ratio) = last_ratio
            && state.best_ratio.is_none_or(|best| ratio > best)
        {
            policy.save(best_beside(checkpoint))?;
            state.best_ratio = Some(ratio);
        }
        rows.extend(chunk_rows);
        state.save(policy, checkpoint)?;
    }
    Ok(rows)
}
