//! How fast training runs: one update's two halves timed apart, the network's FLOPs counted
//! from its shapes, and the machine's matrix-product rate to hold them against. What
//! `orchestrator bench update` and the criterion benchmarks report.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use tch::{Device, Kind, Tensor};
use uav_model::sim::{FEATURES, Record};
use uav_plan::{NetworkConfig, TrainConfig, tasks_per_update};

use crate::learn;
use crate::policy::{Policy, PolicyError};
use crate::state::TrainState;
use crate::train::{HoldsRecord, PlayHere, Rollouts};

/// Floating-point operations of one forward pass of the policy over `states` states of
/// N_U x N_V = `u` x `v` (a multiply-add counts two): the embedding, each communication
/// layer's q/k/v and output projections, attention scores and mixing, feed-forward layer,
/// and the head. Batch norms, activations and softmax are left out (they are not matrix
/// products). A backward pass costs about twice this.
pub fn forward_flops(c: &NetworkConfig, states: i64, u: i64, v: i64) -> f64 {
    let (h, ff, p) = (c.hidden as f64, c.ff as f64, (u * v) as f64);
    let (u, v) = (u as f64, v as f64);
    let projections = 4.0 * p * h * h;
    let feed_forward = 2.0 * p * h * ff;
    // q k^T and the mixing with v: two products of set x set x hidden per set.
    let agent_wise = projections + feed_forward + 2.0 * v * u * u * h;
    let task_wise = projections + feed_forward + 2.0 * u * v * v * h;
    let per_state = p * FEATURES as f64 * h + c.stacks as f64 * (agent_wise + task_wise) + p * h;
    2.0 * states as f64 * per_state
}

/// GFLOP/s of an `n` x `n` matrix product in `kind` on this process's libtorch threads
/// (the best of `reps`).
pub fn matmul_gflops(kind: Kind, n: i64, reps: usize) -> f64 {
    let a = Tensor::rand([n, n], (kind, Device::Cpu));
    let b = Tensor::rand([n, n], (kind, Device::Cpu));
    let _ = a.matmul(&b);
    let best = (0..reps.max(1))
        .map(|_| {
            let t = Instant::now();
            let _ = std::hint::black_box(a.matmul(&b));
            t.elapsed().as_secs_f64()
        })
        .fold(f64::INFINITY, f64::min);
    2.0 * (n * n * n) as f64 / best / 1e9
}

/// One timed update.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct UpdateTiming {
    /// Playing the update's tasks (all chunks), seconds.
    pub play_s: f64,
    /// The learning pass: forward, backward and both optimizer steps, seconds.
    pub learn_s: f64,
    pub episodes: usize,
    /// Live states learned from (rows of the learning pass; a share of the played ones
    /// with `step_fraction` < 1).
    pub states: usize,
}

/// Runs `warmup + updates` updates of `config` from a fresh policy (or `init_from`'s), as the single-process
/// trainer does (play in the training precision, learn, refresh the playing copy), and
/// times the last `updates` of them.
pub fn time_updates(
    config: &TrainConfig,
    network: NetworkConfig,
    warmup: usize,
    updates: usize,
) -> Result<Vec<UpdateTiming>, PolicyError> {
    let (mut policy, mut state) = TrainState::start(config, network, Device::Cpu, None)?;
    let play = Policy::play_precision(config.precision);
    policy.set_precision(play)?;
    let stop = AtomicBool::new(false);
    let mut here = PlayHere::new(config);
    let tasks = tasks_per_update(config);
    let mut out = Vec::new();
    for u in 0..warmup + updates {
        let t0 = Instant::now();
        let held = here
            .gather(&policy, (u * tasks) as u64, tasks, &stop)?
            .expect("playing here never stops");
        let play_s = t0.elapsed().as_secs_f64();
        let views: Vec<Record> = held.iter().map(HoldsRecord::record).collect();
        let t1 = Instant::now();
        let stats = learn::update(&policy, config, &mut state, &views);
        policy.set_precision(play)?;
        let learn_s = t1.elapsed().as_secs_f64();
        state.episode += stats.returns.len();
        if u >= warmup {
            out.push(UpdateTiming {
                play_s,
                learn_s,
                episodes: stats.returns.len(),
                states: stats.steps,
            });
        }
    }
    Ok(out)
}
