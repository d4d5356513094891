//! One Algorithm 1 update from recorded tasks (docs/model.md §5), wherever they were played.
//!
//! For every played step t of every rollout: G_t = sum_{k>=t} gamma^(k-t) r_k, and
//! delta = G_t - v(s_t) with the critic, G_t without a baseline, or E(rollout) minus the
//! mean E of its task's rollouts with the shared baseline. The actor descends
//! -sum gamma^t delta log pi(a_t | s_t) / episodes minus `entropy` times the mean entropy of
//! the policy over the steps; the critic descends sum (G_t - v(s_t))^2 / episodes.
//!
//! The log-probabilities are recomputed here with gradient, batch norm in training mode,
//! over all the update's states of one scale at once (in chunks of at most
//! [`CHUNK_PAIRS`] state-pairs, whose gradients add up). The records are read where they
//! lie: each becomes a tensor over its own memory without a copy (shared memory, in the
//! fleet); the one copy is libtorch's `cat` that joins the records of a scale into one batch.

use tch::{Kind, Tensor};
use uav_model::sim::{FEATURES, Record};

use uav_plan::{Baseline, TrainConfig};

use crate::policy::Policy;
use crate::state::TrainState;
use crate::tensor::borrow_tensor;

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
}

/// Per (step, rollout) row of a scale's batch: what the loss needs besides the network.
struct Rows {
    actions: Vec<i64>,
    alive: Vec<f32>,
    returns: Vec<f32>,
    discount: Vec<f32>,
    advantage: Vec<f32>,
    behaviour: Vec<f32>,
}

fn rows_of(records: &[&Record], config: &TrainConfig) -> Rows {
    let mut out = Rows {
        actions: Vec::new(),
        alive: Vec::new(),
        returns: Vec::new(),
        discount: Vec::new(),
        advantage: Vec::new(),
        behaviour: Vec::new(),
    };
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
        let e = rec.effectiveness();
        let mean = e.iter().sum::<f64>() / r as f64;
        for t in 0..rec.steps {
            for k in 0..r {
                let a = actions[t * r + k];
                out.actions.push(a.max(0) as i64);
                out.alive.push(if a >= 0 { 1.0 } else { 0.0 });
                out.returns.push(g[t * r + k]);
                out.discount.push(config.gamma.powi(t as i32) as f32);
                out.advantage.push((e[k] - mean) as f32);
                out.behaviour.push(behaviour[t * r + k]);
            }
        }
    }
    out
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
    let mut scales: Vec<(usize, usize)> = Vec::new();
    for r in records {
        let s = (r.shape.n_uavs, r.shape.n_targets);
        if !scales.contains(&s) {
            scales.push(s);
        }
    }
    // The entropy bonus is averaged over all the update's live steps.
    let live_steps = records
        .iter()
        .map(|r| r.actions().iter().filter(|&&a| a >= 0).count())
        .sum::<usize>()
        .max(1) as f64;
    state.opt_policy.zero_grad();
    state.opt_critic.zero_grad();
    let (mut loss_sum, mut critic_sum, mut entropy_sum, mut gap_sum, mut steps) =
        (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(u, v) in &scales {
        let group: Vec<&Record> = records
            .iter()
            .filter(|r| (r.shape.n_uavs, r.shape.n_targets) == (u, v))
            .collect();
        let rows = rows_of(&group, config);
        let total = rows.actions.len();
        // SAFETY: the borrowed tensors are consumed by `cat` (a copy) within this scope,
        // while `records` is borrowed.
        let (x, mask) = unsafe {
            let xs: Vec<Tensor> = group
                .iter()
                .map(|r| {
                    let b = (r.steps * r.shape.rollouts) as i64;
                    borrow_tensor(
                        r.features(),
                        &[b, u as i64, v as i64, FEATURES as i64],
                        Kind::Float,
                    )
                })
                .collect();
            let ms: Vec<Tensor> = group
                .iter()
                .map(|r| {
                    let b = (r.steps * r.shape.rollouts) as i64;
                    borrow_tensor(r.mask(), &[b, (u * v) as i64], Kind::Bool)
                })
                .collect();
            (
                Tensor::cat(&xs, 0).to_device(policy.device),
                Tensor::cat(&ms, 0).to_device(policy.device),
            )
        };
        let device = policy.device;
        let t = |v: &[f32]| Tensor::from_slice(v).to_device(device);
        let (alive, g, discount, adv, behaviour) = (
            t(&rows.alive),
            t(&rows.returns),
            t(&rows.discount),
            t(&rows.advantage),
            t(&rows.behaviour),
        );
        let actions = Tensor::from_slice(&rows.actions).to_device(device);
        let chunk = (CHUNK_PAIRS / (u * v)).max(1);
        let mut start = 0;
        while start < total {
            let len = chunk.min(total - start) as i64;
            let s = start as i64;
            let part = |t: &Tensor| t.narrow(0, s, len);
            let lp = policy.net.log_probs(&part(&x), &part(&mask), true);
            let log_pi = lp
                .gather(1, &part(&actions).view([-1, 1]), false)
                .squeeze_dim(1);
            let alive = part(&alive);
            let p = lp.exp();
            let entropy =
                -(&p * lp.masked_fill(&lp.isinf(), 0.0)).sum_dim_intlist(1, false, Kind::Float);
            let coef = match config.baseline {
                Baseline::None => part(&discount) * part(&g),
                Baseline::Critic => {
                    let value = policy.critic.value(&part(&x), true);
                    let critic_loss = ((part(&g) - &value).square() * &alive).sum(Kind::Float) / n;
                    critic_loss.backward();
                    critic_sum += critic_loss.double_value(&[]);
                    part(&discount) * (part(&g) - value.detach())
                }
                Baseline::Shared => part(&adv),
            };
            let actor = -(coef * &log_pi * &alive).sum(Kind::Float) / n;
            let ent = (&entropy * &alive).sum(Kind::Float) / live_steps;
            let loss = &actor - &ent * config.entropy;
            loss.backward();
            loss_sum += loss.double_value(&[]);
            entropy_sum += ent.double_value(&[]);
            gap_sum += ((part(&behaviour) - log_pi.detach()) * &alive)
                .sum(Kind::Float)
                .double_value(&[]);
            steps += alive.sum(Kind::Float).double_value(&[]);
            start += len as usize;
        }
    }
    state.opt_policy.step();
    if config.baseline == Baseline::Critic {
        state.opt_critic.step();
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
        behaviour_gap: gap_sum / steps.max(1.0),
    }
}
