//! Training tasks and playing them.
//!
//! Training is a sequence of tasks 0, 1, 2, ...; update u learns from tasks
//! u*G .. u*G + G - 1, G = episodes_per_update / samples_per_instance. A task is R =
//! samples_per_instance rollouts of one scenario: the scenario, its scale and the random
//! stream its actions are drawn from all follow from (seed, task index) alone. So whoever
//! plays a task (the single-process trainer, or any worker of the fleet) records the same
//! episodes from the same weights, and a fleet run with policy lag 0 is the single-process
//! run.
//!
//! The behaviour policy runs with batch norm in evaluation mode and no gradient; the
//! learner recomputes the log-probabilities with gradient in training mode (see
//! [`crate::learn`]).

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};
use uav_model::Scenario;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{EnvBatch, FEATURES, Record, RecordBuf, RecordMut, RecordShape};

use crate::policy::{Policy, sample_pairs};
use crate::train::TrainConfig;

/// What a task index stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub index: u64,
    /// (UAVs, targets): the training scales take turns by task.
    pub scale: (usize, usize),
    pub scenario_seed: u64,
    pub rollouts: usize,
}

impl Task {
    pub fn new(config: &TrainConfig, index: u64) -> Self {
        Task {
            index,
            scale: config.scales[index as usize % config.scales.len()],
            scenario_seed: config.seed.wrapping_mul(1_000_003).wrapping_add(index),
            rollouts: config.samples_per_instance.max(1),
        }
    }

    pub fn scenario(&self) -> Scenario {
        generate(
            &GeneratorConfig::paper(self.scale.0, self.scale.1),
            self.scenario_seed,
        )
    }

    /// The stream the task's actions are drawn from.
    pub fn rng(&self, seed: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(self.index);
        rng
    }
}

/// Tasks per update.
pub fn tasks_per_update(config: &TrainConfig) -> usize {
    config
        .episodes_per_update
        .max(1)
        .div_ceil(config.samples_per_instance.max(1))
}

/// Episodes per update: its tasks times their rollouts.
pub fn episodes_per_update(config: &TrainConfig) -> usize {
    tasks_per_update(config) * config.samples_per_instance.max(1)
}

/// A read-only tensor over `data` without copying it.
///
/// # Safety
/// The tensor, and every view of it, must be dropped before `data` is; operations that
/// produce new tensors (arithmetic, `cat`, `to_kind`) are safe to keep.
pub unsafe fn borrow_tensor<T: bytemuck::Pod>(data: &[T], shape: &[i64], kind: Kind) -> Tensor {
    assert_eq!(
        shape.iter().product::<i64>() as usize * kind.elt_size_in_bytes(),
        std::mem::size_of_val(data),
        "tensor shape and data size"
    );
    let mut strides = vec![1i64; shape.len()];
    for d in (0..shape.len().saturating_sub(1)).rev() {
        strides[d] = strides[d + 1] * shape[d + 1];
    }
    // SAFETY: the pointer covers `shape` elements of `kind` (asserted above) and the caller
    // keeps `data` alive while the tensor lives; the tensor is never written to.
    unsafe { Tensor::from_blob(data.as_ptr().cast(), shape, &strides, kind, Device::Cpu) }
}

/// Plays `rollouts` rollouts of `scenario` in lockstep from `policy` (sampling, evaluation
/// mode, no gradient), writing every step into `out` as it goes; returns the finished record.
pub fn play<'a>(
    policy: &Policy,
    scenario: &Scenario,
    rng: &mut ChaCha8Rng,
    out: RecordMut<'a>,
) -> Record<'a> {
    play_observed(policy, scenario, rng, out, &mut || {})
}

/// [`play`], calling `each_step` after every step (a worker's heartbeat).
pub fn play_observed<'a>(
    policy: &Policy,
    scenario: &Scenario,
    rng: &mut ChaCha8Rng,
    mut out: RecordMut<'a>,
    each_step: &mut dyn FnMut(),
) -> Record<'a> {
    let shape = out.shape;
    let (r, u, v) = (shape.rollouts, shape.n_uavs, shape.n_targets);
    let mut batch = EnvBatch::repeat(scenario, r);
    let mut rewards = vec![0.0; r];
    let mut t = 0;
    tch::no_grad(|| {
        while !batch.all_done() {
            out.write_state(t, &batch);
            // SAFETY: the record outlives `x`, which is dropped at the end of this step.
            let x = unsafe {
                borrow_tensor(
                    out.features_mut(t),
                    &[r as i64, u as i64, v as i64, FEATURES as i64],
                    Kind::Float,
                )
            };
            let x = x.to_device(policy.device);
            // SAFETY: as above; bytes of 0 and 1 are valid booleans.
            let m =
                unsafe { borrow_tensor(out.mask_mut(t), &[r as i64, (u * v) as i64], Kind::Bool) };
            let m = m.to_device(policy.device);
            let log_p = policy.net.log_probs(&x, &m, false);
            let actions = sample_pairs(&log_p.exp(), v, rng);
            let flat: Vec<i64> = actions
                .iter()
                .map(|a| (a.uav * v + a.target) as i64)
                .collect();
            let chosen = log_p
                .gather(
                    1,
                    &Tensor::from_slice(&flat)
                        .view([-1, 1])
                        .to_device(policy.device),
                    false,
                )
                .to_device(Device::Cpu);
            let chosen = Vec::<f32>::try_from(chosen.view([-1])).expect("f32 log-probabilities");
            let live: Vec<bool> = batch.envs().iter().map(|e| !e.is_done()).collect();
            batch
                .step(&actions, &mut rewards)
                .expect("sampled pairs are feasible");
            let (a, rw, lp) = out.step_mut(t);
            for k in 0..r {
                a[k] = if live[k] { flat[k] as i32 } else { -1 };
                rw[k] = rewards[k] as f32;
                lp[k] = if live[k] { chosen[k] } else { 0.0 };
            }
            t += 1;
            each_step();
        }
    });
    for (e, env) in out.effectiveness_mut().iter_mut().zip(batch.envs()) {
        *e = env.effectiveness();
    }
    out.finish(t)
}

/// Plays task `index` of `config` into a buffer of its own.
pub fn play_task(policy: &Policy, config: &TrainConfig, index: u64) -> RecordBuf {
    let task = Task::new(config, index);
    let scenario = task.scenario();
    let mut buf = RecordBuf::new(RecordShape::of(&scenario, task.rollouts));
    let mut rng = task.rng(config.seed);
    let steps = play(policy, &scenario, &mut rng, buf.writer()).steps;
    buf.steps = steps;
    buf
}

/// The largest record any task of `config` can produce, in words (every UAV with the most
/// attacks of any type): what the fleet sizes its shared-memory samples by.
pub fn max_record_words(config: &TrainConfig) -> usize {
    config
        .scales
        .iter()
        .map(|&(u, v)| {
            let generator = GeneratorConfig::paper(u, v);
            let most = generator
                .uav_types
                .iter()
                .map(|t| t.attacks)
                .max()
                .unwrap_or(1);
            RecordShape {
                steps_cap: (u * most as usize).max(1),
                rollouts: config.samples_per_instance.max(1),
                n_uavs: u,
                n_targets: v,
            }
            .words()
        })
        .max()
        .unwrap_or(1)
}
