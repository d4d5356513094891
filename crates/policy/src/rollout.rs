//! Playing training tasks ([`uav_plan::task`]) with the policy into records.
//!
//! Whoever plays a task (the single-process trainer, or any worker of the fleet) records the
//! same episodes from the same weights, so a fleet run with policy lag 0 is the
//! single-process run.
//!
//! The behaviour policy runs with batch norm in evaluation mode and no gradient; the
//! learner recomputes the log-probabilities with gradient in training mode (see
//! [`crate::learn`]).

use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};
use uav_model::Scenario;
use uav_model::sim::{EnvBatch, FEATURES, Record, RecordBuf, RecordMut, RecordShape};
use uav_plan::{Task, TrainConfig};

use crate::policy::{Policy, sample_pairs};
use crate::tensor::borrow_tensor;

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
