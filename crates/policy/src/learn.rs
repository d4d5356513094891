//! One Algorithm 1 update from recorded tasks (docs/model.md §5), wherever they were played.
//!
//! For every played step t of every rollout: G_t = sum_{k>=t} gamma^(k-t) r_k, and
//! delta = G_t - v(s_t) with the critic, G_t without a baseline, or E(rollout) minus the
//! mean E of its task's rollouts with the shared baseline (with `advantage = "per-task"`
//! divided by the std of the task's E and by its UAVs, so that every task weighs alike;
//! with `"to-go"`, per step, the rollout's return from the step on minus the mean of its
//! task's rollouts' returns from the same step on; with `"best"`, 1 for the task's best
//! rollout and 0 for the others, whose steps the pass then skips: self-labeling, the
//! cross-entropy of the best of the policy's own samples).
//! The actor descends -sum gamma^t delta log pi(a_t | s_t) / episodes minus `entropy`
//! times the mean entropy of the policy over the steps; the critic descends
//! sum (G_t - v(s_t))^2 / episodes.
//!
//! With `imitate` (behaviour cloning from a teacher's steps, see [`crate::rollout`]) every
//! step's delta is 1: the actor descends the teacher's steps' cross-entropy,
//! -sum log pi(a_t | s_t) / episodes, and the behaviour gap is that cross-entropy per step
//! (the records hold a log-probability of 0 for the teacher's steps). With `imitate_loss =
//! "plans"` it is the cross-entropy of the set of the plans' next steps instead,
//! -sum log sum_{a in H_t} pi(a | s_t) / episodes, where H_t holds, per UAV, its next step in
//! the rollout from t on ([`plan_heads`]): a rollout carries out the teacher's plans, so
//! these are the plans' next steps, and any of them carries them on.
//!
//! The log-probabilities are recomputed here with gradient, batch norm in training mode
//! (with `batch_norm = "running"`: on the running statistics, as in play, so that the pass
//! learns exactly the policy that played), over all the update's live states of one scale
//! at once (in chunks of at most [`CHUNK_PAIRS`] state-pairs, whose gradients add up). The
//! records are read where they lie (shared memory, in the fleet) and copied once, live rows
//! only, into the batch ([`stack_states`]).
//!
//! With `step_fraction` q < 1 the pass learns from a random share of the live steps: each is
//! kept with probability q, drawn from the update's own stream ([`kept_rows`]), and the
//! actor's and critic's sums are divided by q, so their gradients are unbiased estimates of
//! the full pass's at about q of its compute. The entropy and the behaviour gap are means
//! over the kept steps.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};
use uav_model::sim::{FEATURES, Record};

use uav_plan::{
    Advantage, Baseline, BatchNormStats, ImitationLoss, TrainConfig, episodes_per_update,
};

use crate::policy::{Policy, sizes_in_order};
use crate::state::TrainState;

/// At most this many (state, pair) rows go through the network at once, which bounds the
/// memory of the activations kept for the backward pass (about 1 GB at the Table 4 sizes).
pub const CHUNK_PAIRS: usize = 1 << 17;

/// What an update reports.
#[derive(Debug, Clone, PartialEq)]
pub struct UpdateStats {
    /// E of every rollout, in record order, and its scale.
    pub returns: Vec<f64>,
    pub scales: Vec<(usize, usize)>,
    pub loss: f64,
    pub critic_loss: f64,
    pub entropy: f64,
    /// Mean over the played steps of (behaviour log pi - learner log pi) of the chosen
    /// actions: how far the policy that played the records is from the one learning.
    pub behaviour_gap: f64,
    /// Live steps the learning pass took (all of them with `step_fraction` 1).
    pub steps: usize,
}

/// Per live (step, rollout) row of a scale's batch: what the loss needs besides the network.
struct Rows {
    actions: Vec<i64>,
    returns: Vec<f32>,
    discount: Vec<f32>,
    advantage: Vec<f32>,
    behaviour: Vec<f32>,
    /// With `imitate_loss = "plans"`: each row's plans' next steps ([`plan_heads`]).
    heads: Vec<Vec<i64>>,
}

/// Per (step t, rollout k) of `rec`, at `t * R + k`: the step each UAV takes next in rollout
/// k from step t on (the step at t among them), as flat pairs in UAV order.
fn plan_heads(rec: &Record) -> Vec<Vec<i64>> {
    let (r, v) = (rec.shape.rollouts, rec.shape.n_targets as i32);
    let actions = rec.actions();
    let mut out = vec![Vec::new(); rec.steps * r];
    for k in 0..r {
        let mut next: Vec<Option<i64>> = vec![None; rec.shape.n_uavs];
        for t in (0..rec.steps).rev() {
            let a = actions[t * r + k];
            if a < 0 {
                continue;
            }
            next[(a / v) as usize] = Some(a as i64);
            out[t * r + k] = next.iter().flatten().copied().collect();
        }
    }
    out
}

/// The rows of `records` where the rollout still had a choice to make (action >= 0) and
/// `keep` (one flag per such row) is set, in record, step, rollout order: the same order as
/// [`stack_states`].
fn rows_of(records: &[&Record], keep: &[bool], config: &TrainConfig) -> Rows {
    let mut out = Rows {
        actions: Vec::new(),
        returns: Vec::new(),
        discount: Vec::new(),
        advantage: Vec::new(),
        behaviour: Vec::new(),
        heads: Vec::new(),
    };
    let plans = config.imitate.is_some() && config.imitate_loss == ImitationLoss::Plans;
    let mut live = 0;
    for rec in records {
        let r = rec.shape.rollouts;
        let (actions, rewards, behaviour) = (rec.actions(), rec.rewards(), rec.log_probs());
        let mut g = vec![0f32; rec.steps * r];
        let mut next = vec![0f64; r];
        for t in (0..rec.steps).rev() {
            for k in 0..r {
                next[k] = rewards[t * r + k] as f64 + config.gamma * next[k];
                g[t * r + k] = next[k] as f32;
            }
        }
        let advantage = match config.advantage {
            Advantage::ToGo => to_go_advantages(rewards, rec.steps, r),
            how => {
                let per_rollout = advantages(rec.effectiveness(), rec.shape.n_uavs, how);
                (0..rec.steps * r).map(|i| per_rollout[i % r]).collect()
            }
        };
        let mut heads = if plans { plan_heads(rec) } else { Vec::new() };
        for t in 0..rec.steps {
            for k in 0..r {
                let a = actions[t * r + k];
                if a < 0 {
                    continue;
                }
                live += 1;
                if !keep[live - 1] {
                    continue;
                }
                if plans {
                    out.heads.push(std::mem::take(&mut heads[t * r + k]));
                }
                out.actions.push(a as i64);
                out.returns.push(g[t * r + k]);
                out.discount.push(config.gamma.powi(t as i32) as f32);
                out.advantage.push(advantage[t * r + k] as f32);
                out.behaviour.push(behaviour[t * r + k]);
            }
        }
    }
    out
}

/// The shared baseline's advantage of each of a task's rollouts, whose E are `e`, in a
/// task of `n_uavs` UAVs: E minus the task's mean E, scaled as `how` says.
fn advantages(e: &[f64], n_uavs: usize, how: Advantage) -> Vec<f64> {
    let r = e.len() as f64;
    let mean = e.iter().sum::<f64>() / r;
    let scale = match how {
        // To-go advantages are per step (`to_go_advantages`); per rollout they are the raw.
        Advantage::Raw | Advantage::ToGo => 1.0,
        Advantage::Best => {
            let best = best_rollout(e);
            return (0..e.len()).map(|k| f64::from(k == best)).collect();
        }
        Advantage::PerTask => {
            let std = (e.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / r).sqrt();
            // Rollouts that all score the same (up to rounding) teach nothing.
            if std <= 1e-9 * mean.abs().max(1.0) {
                0.0
            } else {
                1.0 / (std * n_uavs as f64)
            }
        }
    };
    e.iter().map(|x| (x - mean) * scale).collect()
}

/// The rollout with the largest of the E `e`, the first of a tie.
fn best_rollout(e: &[f64]) -> usize {
    (0..e.len()).fold(0, |best, k| if e[k] > e[best] { k } else { best })
}

/// Per live row of `records` (record, step, rollout order), whether it is a step of its
/// task's best rollout ([`best_rollout`]): the rows `advantage = "best"` learns from.
fn best_rows(records: &[&Record]) -> Vec<bool> {
    let mut out = Vec::new();
    for rec in records {
        let (r, best) = (rec.shape.rollouts, best_rollout(rec.effectiveness()));
        for (i, &a) in rec.actions().iter().enumerate() {
            if a >= 0 {
                out.push(i % r == best);
            }
        }
    }
    out
}

/// The to-go advantage of every (step t, rollout k) of a task with `r` rollouts whose
/// rewards are `rewards` (step-major): k's undiscounted return from t on minus the mean of
/// the task's rollouts' returns from t on (a finished rollout adds nothing from there).
fn to_go_advantages(rewards: &[f32], steps: usize, r: usize) -> Vec<f64> {
    let mut out = vec![0.0; steps * r];
    let mut to_go = vec![0f64; r];
    for t in (0..steps).rev() {
        for k in 0..r {
            to_go[k] += rewards[t * r + k] as f64;
        }
        let mean = to_go.iter().sum::<f64>() / r as f64;
        for k in 0..r {
            out[t * r + k] = to_go[k] - mean;
        }
    }
    out
}

/// Live steps (rows with an action) of `records`.
fn live_rows(records: &[&Record]) -> usize {
    records
        .iter()
        .map(|r| r.actions().iter().filter(|&&a| a >= 0).count())
        .sum()
}

/// Which of the live rows of `records` the learning pass takes: all with `step_fraction` 1,
/// else each with probability `step_fraction`, drawn from `rng`; with `advantage = "best"`
/// only those of each task's best rollout ([`best_rows`]: the others weigh 0).
fn kept_rows(records: &[&Record], config: &TrainConfig, rng: &mut ChaCha8Rng) -> Vec<bool> {
    let live = live_rows(records);
    let mut keep = if config.step_fraction >= 1.0 {
        vec![true; live]
    } else {
        (0..live)
            .map(|_| rng.random::<f64>() < config.step_fraction)
            .collect()
    };
    if config.advantage == Advantage::Best {
        for (k, b) in keep.iter_mut().zip(best_rows(records)) {
            *k &= b;
        }
    }
    keep
}

/// The stream update `update` draws its kept rows from: it follows from the seed and the
/// update alone, so a resumed run and the fleet keep the same rows.
fn update_stream(config: &TrainConfig, update: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(config.seed ^ 0x5354_4550_5f53_414d);
    rng.set_stream(update);
    rng
}

/// The live states of `records` (all of one N_U x N_V) that `keep` (one flag per live row)
/// selects, as one batch: features `[L, N_U, N_V, 12]` and masks `[L, N_U * N_V]`, copied
/// once from where the records lie (shared memory, in the fleet; a remote episode's
/// compact words, expanded a step at a time) into the batch. A finished
/// rollout's rows are left out: they carry no action, so they add nothing to the loss, and
/// leaving them out keeps them from the batch-norm statistics and the compute.
pub fn stack_states(records: &[&Record], keep: &[bool], device: Device) -> (Tensor, Tensor) {
    let shape = records[0].shape;
    let (u, v) = (shape.n_uavs as i64, shape.n_targets as i64);
    assert_eq!(keep.len(), live_rows(records));
    let live = keep.iter().filter(|&&k| k).count();
    let mut x = Tensor::empty(
        [live as i64, u, v, FEATURES as i64],
        (Kind::Float, Device::Cpu),
    );
    let mut mask = Tensor::empty([live as i64, u * v], (Kind::Bool, Device::Cpu));
    let (f, p) = (shape.features_per_row(), shape.pairs());
    // SAFETY: both tensors are fresh, contiguous and of exactly these sizes; bool is one
    // byte, and the records' masks hold only 0 and 1.
    let (xs, ms) = unsafe {
        (
            std::slice::from_raw_parts_mut(x.data_ptr().cast::<f32>(), live * f),
            std::slice::from_raw_parts_mut(mask.data_ptr().cast::<u8>(), live * p),
        )
    };
    let (mut row, mut seen) = (0, 0);
    for rec in records {
        assert_eq!(
            (rec.shape.n_uavs, rec.shape.n_targets),
            (shape.n_uavs, shape.n_targets)
        );
        let (actions, r) = (rec.actions(), rec.shape.rollouts);
        rec.states(|t, features, masks| {
            for (j, &a) in actions[t * r..(t + 1) * r].iter().enumerate() {
                if a < 0 {
                    continue;
                }
                seen += 1;
                if !keep[seen - 1] {
                    continue;
                }
                xs[row * f..(row + 1) * f].copy_from_slice(&features[j * f..(j + 1) * f]);
                ms[row * p..(row + 1) * p].copy_from_slice(&masks[j * p..(j + 1) * p]);
                row += 1;
            }
        });
    }
    if device != Device::Cpu {
        x = x.to_device(device);
        mask = mask.to_device(device);
    }
    (x, mask)
}

/// Every live state of `records` (all of one N_U x N_V) as one batch: [`stack_states`] with
/// every row kept.
pub fn stack_live_states(records: &[&Record], device: Device) -> (Tensor, Tensor) {
    stack_states(records, &vec![true; live_rows(records)], device)
}

/// The entropy of each row's distribution, given its log-probabilities `lp` (`[rows,
/// pairs]`, -inf where masked, which adds 0).
pub fn entropy_per_row(lp: &Tensor) -> Tensor {
    -(lp.exp() * lp.masked_fill(&lp.isinf(), 0.0)).sum_dim_intlist(1, false, Kind::Float)
}

/// Computes the update's losses from `records`, back-propagates them and steps both
/// optimizers.
pub fn update(
    policy: &Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    records: &[Record],
) -> UpdateStats {
    let episodes: usize = records.iter().map(|r| r.shape.rollouts).sum();
    let n = episodes.max(1) as f64;
    // Records of one scale form one batch; the scales in order of first appearance.
    let scales = sizes_in_order(records.iter().map(|r| (r.shape.n_uavs, r.shape.n_targets)));
    let groups: Vec<Vec<&Record>> = scales
        .iter()
        .map(|&s| {
            records
                .iter()
                .filter(|r| (r.shape.n_uavs, r.shape.n_targets) == s)
                .collect()
        })
        .collect();
    // The rows each scale's pass takes, drawn scale by scale from the update's stream.
    let mut rng = update_stream(config, (state.episode / episodes_per_update(config)) as u64);
    let keeps: Vec<Vec<bool>> = groups
        .iter()
        .map(|g| kept_rows(g, config, &mut rng))
        .collect();
    // The entropy bonus and the behaviour gap are averaged over the kept steps; the sums
    // of the actor and the critic are weighted by 1 / step_fraction.
    let kept = keeps.iter().flatten().filter(|&&k| k).count();
    let live_steps = kept.max(1) as f64;
    let n = n * config.step_fraction.min(1.0);
    state.opt_policy.zero_grad();
    state.opt_critic.zero_grad();
    // In bfloat16 the passes run on the state's copy, loaded with the current weights.
    let copy = state.bf16.as_ref();
    if let Some(c) = copy {
        c.load_from(policy);
        c.zero_grad();
    }
    let (net, critic) = match copy {
        Some(c) => (&c.net, &c.critic),
        None => (&policy.net, &policy.critic),
    };
    // Batch norm on each chunk's statistics (training mode), or on the running ones.
    let batch_stats = config.batch_norm == BatchNormStats::Batch;
    let (mut loss_sum, mut critic_sum, mut entropy_sum, mut gap_sum) = (0.0, 0.0, 0.0, 0.0);
    for ((&(u, v), group), keep) in scales.iter().zip(&groups).zip(&keeps) {
        let rows = rows_of(group, keep, config);
        let total = rows.actions.len();
        if total == 0 {
            continue;
        }
        let (x, mask) = stack_states(group, keep, policy.device);
        let x = match copy {
            Some(_) => x.to_kind(Kind::BFloat16),
            None => x,
        };
        let device = policy.device;
        let t = |v: &[f32]| Tensor::from_slice(v).to_device(device);
        let (g, discount, adv, behaviour) = (
            t(&rows.returns),
            t(&rows.discount),
            t(&rows.advantage),
            t(&rows.behaviour),
        );
        let actions = Tensor::from_slice(&rows.actions).to_device(device);
        // With `imitate_loss = "plans"`, each row's plans' next steps as a mask.
        let heads = (!rows.heads.is_empty()).then(|| {
            let mut dense = vec![0u8; total * u * v];
            for (row, heads) in rows.heads.iter().enumerate() {
                for &a in heads {
                    dense[row * u * v + a as usize] = 1;
                }
            }
            Tensor::from_slice(&dense)
                .view([total as i64, (u * v) as i64])
                .to_kind(Kind::Bool)
                .to_device(device)
        });
        let chunk = (CHUNK_PAIRS / (u * v)).max(1);
        let mut start = 0;
        while start < total {
            let len = chunk.min(total - start) as i64;
            let s = start as i64;
            let part = |t: &Tensor| t.narrow(0, s, len);
            let lp = net.log_probs(&part(&x), &part(&mask), batch_stats);
            let log_pi = lp
                .gather(1, &part(&actions).view([-1, 1]), false)
                .squeeze_dim(1);
            // What the actor raises: the step's log-probability, or the plans' next steps'.
            let log_target = match &heads {
                Some(h) => lp
                    .masked_fill(&part(h).logical_not(), f64::NEG_INFINITY)
                    .logsumexp([1], false),
                None => log_pi.shallow_clone(),
            };
            let entropy = entropy_per_row(&lp);
            let value = (config.baseline == Baseline::Critic).then(|| {
                let value = critic.value(&part(&x), true).to_kind(Kind::Float);
                let critic_loss = (part(&g) - &value).square().sum(Kind::Float) / n;
                critic_loss.backward();
                critic_sum += critic_loss.double_value(&[]);
                value.detach()
            });
            let coef = match (&config.imitate, config.baseline, value) {
                // Behaviour cloning: every teacher step weighs 1.
                (Some(_), ..) => log_target.ones_like().detach(),
                (None, Baseline::None, _) => part(&discount) * part(&g),
                (None, Baseline::Critic, Some(value)) => part(&discount) * (part(&g) - value),
                (None, Baseline::Shared, _) => part(&adv),
                (None, Baseline::Critic, None) => unreachable!("the critic's value"),
            };
            let actor = -(coef * &log_target).sum(Kind::Float) / n;
            let ent = entropy.sum(Kind::Float) / live_steps;
            let loss = &actor - &ent * config.entropy;
            loss.backward();
            loss_sum += loss.double_value(&[]);
            entropy_sum += ent.double_value(&[]);
            gap_sum += (part(&behaviour) - log_target.detach())
                .sum(Kind::Float)
                .double_value(&[]);
            start += len as usize;
        }
    }
    // The learning rates of this update, on the run's schedule.
    let factor = config.lr_schedule.factor(state.episode);
    state.opt_policy.lr = config.lr_policy * factor;
    state.opt_critic.lr = config.lr_critic * factor;
    match &state.bf16 {
        Some(c) => {
            c.store_statistics(policy);
            let [policy_grads, critic_grads] = c.gradients();
            state.opt_policy.step_from(&policy_grads);
            if config.baseline == Baseline::Critic {
                state.opt_critic.step_from(&critic_grads);
            }
        }
        None => {
            state.opt_policy.step();
            if config.baseline == Baseline::Critic {
                state.opt_critic.step();
            }
        }
    }
    UpdateStats {
        returns: records
            .iter()
            .flat_map(|r| r.effectiveness().iter().copied())
            .collect(),
        scales: records
            .iter()
            .flat_map(|r| {
                std::iter::repeat_n((r.shape.n_uavs, r.shape.n_targets), r.shape.rollouts)
            })
            .collect(),
        loss: loss_sum,
        critic_loss: critic_sum,
        entropy: entropy_sum,
        behaviour_gap: gap_sum / live_steps,
        steps: kept,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_steps_plan_heads_are_each_uavs_next_step_from_it_on() {
        use uav_model::generator::{GeneratorConfig, generate};
        use uav_model::sim::RecordBuf;
        for seed in 0..4 {
            let s = generate(&GeneratorConfig::paper(6, 4), seed);
            let buf = RecordBuf::played_at_random(&s, 3, seed);
            let rec = buf.record();
            let (r, v) = (3, 4);
            let heads = plan_heads(&rec);
            let actions = rec.actions();
            for t in 0..rec.steps {
                for k in 0..r {
                    let a = actions[t * r + k];
                    let h = &heads[t * r + k];
                    if a < 0 {
                        assert!(h.is_empty());
                        continue;
                    }
                    // By brute force: each UAV's first step in the rollout from t on.
                    let mut want: Vec<i64> = (0..6)
                        .filter_map(|i| {
                            (t..rec.steps)
                                .map(|u| actions[u * r + k])
                                .find(|&b| b >= 0 && b / v == i)
                                .map(i64::from)
                        })
                        .collect();
                    want.sort();
                    assert_eq!(h, &want, "seed {seed}, step {t}, rollout {k}");
                    assert!(h.contains(&i64::from(a)));
                }
            }
        }
    }

    #[test]
    fn to_go_advantages_leave_out_the_rewards_before_the_step() {
        // Two rollouts, three steps: rewards (step-major) 1 | 4, 2 | 0, 3 | 1.
        let a = to_go_advantages(&[1.0, 4.0, 2.0, 0.0, 3.0, 1.0], 3, 2);
        // From step 2: 3 and 1; from step 1: 5 and 1; from step 0: 6 and 5.
        assert_eq!(a, [0.5, -0.5, 2.0, -2.0, 1.0, -1.0]);
        // At the first step it is the raw advantage (E minus the mean E).
        assert_eq!(
            &a[..2],
            advantages(&[6.0, 5.0], 2, Advantage::Raw).as_slice()
        );
    }

    #[test]
    fn the_best_advantage_weighs_the_first_best_rollout_alone() {
        let a = advantages(&[1.0, 3.0, 3.0, 2.0], 4, Advantage::Best);
        assert_eq!(a, vec![0.0, 1.0, 0.0, 0.0]);
        assert_eq!(advantages(&[5.0; 3], 3, Advantage::Best), [1.0, 0.0, 0.0]);
    }

    #[test]
    fn raw_advantages_are_e_minus_the_task_mean() {
        let a = advantages(&[1.0, 2.0, 6.0], 4, Advantage::Raw);
        assert_eq!(a, vec![-2.0, -1.0, 3.0]);
    }

    #[test]
    fn per_task_advantages_weigh_every_scale_alike() {
        let e = [110.0, 112.0, 115.0, 119.0];
        let a = advantages(&e, 10, Advantage::PerTask);
        let mean = a.iter().sum::<f64>() / 4.0;
        let std = (a.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / 4.0).sqrt();
        assert!(mean.abs() < 1e-12);
        assert!((std - 0.1).abs() < 1e-12, "std {std}: one over the UAVs");
        // Ten times the spread (a larger scale's E) gives the same advantages.
        let wide: Vec<f64> = e.iter().map(|x| 1000.0 + 10.0 * x).collect();
        for (x, y) in a.iter().zip(advantages(&wide, 10, Advantage::PerTask)) {
            assert!((x - y).abs() < 1e-12);
        }
        assert_eq!(
            advantages(&[5.0, 5.0, 5.0], 3, Advantage::PerTask),
            vec![0.0; 3]
        );
    }
}
