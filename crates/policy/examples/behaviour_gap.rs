//! How far the learning pass's policy (batch norm on the pass's own statistics) is from the
//! one that plays (batch norm on its running statistics), per scale: the mean over the
//! played steps of (played log pi - learner log pi) of the action taken, at the same weights.
//! `cargo run --release -p uav-policy --example behaviour_gap [CHECKPOINT]`

use tch::{Device, Tensor};
use uav_model::DistanceModel;
use uav_model::generator::PMode;
use uav_policy::learn::{stack_live_states, update};
use uav_policy::rollout::play_chunk;
use uav_policy::{Baseline, Policy, Precision, TrainConfig, TrainState};

fn main() {
    let checkpoint = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "checkpoints/policy-mixed-balanced-lr5e-5.safetensors".into());
    tch::set_num_threads(2);
    println!(
        "| scale | rollouts | steps | played - learner log pi per step | the same, running statistics | batch statistics |"
    );
    println!("|---|---|---|---|---|---|");
    for (u, v) in [(10, 3), (10, 10), (20, 6), (50, 10)] {
        let mut policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
        policy.set_precision(Precision::F32).unwrap();
        let config = TrainConfig {
            episodes_per_update: 64,
            samples_per_instance: 8,
            scales: vec![(u, v)],
            p_modes: vec![PMode::Pair],
            distance_models: vec![DistanceModel::Sequential],
            baseline: Baseline::Shared,
            lr_policy: 0.0,
            seed: 9000,
            ..TrainConfig::default()
        };
        let records = play_chunk(&policy, &config, 0..8);
        let views: Vec<_> = records.iter().map(|r| r.record()).collect();
        // The played log pi and the action of every live row, in the learner's row order.
        let (mut played, mut actions) = (Vec::new(), Vec::new());
        for rec in &views {
            for (&a, &lp) in rec.actions().iter().zip(rec.log_probs()) {
                if a >= 0 {
                    played.push(lp as f64);
                    actions.push(a as i64);
                }
            }
        }
        let refs: Vec<_> = views.iter().collect();
        let (x, mask) = stack_live_states(&refs, Device::Cpu);
        let index = Tensor::from_slice(&actions).view([-1, 1]);
        let gap = |train: bool| {
            let lp = tch::no_grad(|| policy.net.log_probs(&x, &mask, train))
                .gather(1, &index, false)
                .squeeze_dim(1);
            let lp = Vec::<f64>::try_from(lp.to_kind(tch::Kind::Double)).unwrap();
            played.iter().zip(&lp).map(|(a, b)| a - b).sum::<f64>() / lp.len() as f64
        };
        let (eval, train) = (gap(false), gap(true));
        let mut state = TrainState::new(&policy, &config);
        let stats = update(&policy, &config, &mut state, &views);
        println!(
            "| {u}x{v} | 64 | {} | {:.4} | {eval:.4} | {train:.4} |",
            stats.steps, stats.behaviour_gap
        );
    }
}
