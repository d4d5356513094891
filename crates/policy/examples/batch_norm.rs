//! What a policy's batch-norm running statistics cost at each scale: greedy E with the
//! checkpoint's statistics, then with statistics re-estimated from states of that scale
//! alone (train-mode passes without gradient over the policy's own sampled rollouts).
//! `cargo run --release -p uav-policy --example batch_norm [CHECKPOINT]`.
//! The instances are generated from seeds 7000.., apart from Table 5's.

use tch::Device;
use uav_model::effectiveness;
use uav_model::generator::{GeneratorConfig, generate};
use uav_policy::learn::stack_live_states;
use uav_policy::rollout::play_chunk;
use uav_policy::{Decoding, Policy, Precision, TrainConfig, decode};

fn main() {
    let checkpoint = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "checkpoints/policy-mixed.safetensors".into());
    println!("| scale | checkpoint statistics | this scale's statistics |");
    println!("|---|---|---|");
    for (u, v) in [(10, 3), (10, 10), (20, 6), (50, 10)] {
        let mut policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
        policy.set_precision(Precision::F32).unwrap();
        let instances: Vec<_> = (0..20)
            .map(|k| generate(&GeneratorConfig::paper(u, v), 7000 + k))
            .collect();
        let mean_greedy = |p: &Policy| {
            instances
                .iter()
                .map(|s| effectiveness(s, &decode(p, s, Decoding::Greedy, 1)))
                .sum::<f64>()
                / instances.len() as f64
        };
        let before = mean_greedy(&policy);
        let config = TrainConfig {
            scales: vec![(u, v)],
            samples_per_instance: 8,
            seed: 99,
            ..TrainConfig::default()
        };
        tch::no_grad(|| {
            for round in 0..40u64 {
                let bufs = play_chunk(&policy, &config, round * 4..round * 4 + 4);
                let records: Vec<_> = bufs.iter().map(|b| b.record()).collect();
                let refs: Vec<_> = records.iter().collect();
                let (x, mask) = stack_live_states(&refs, Device::Cpu);
                let _ = policy.net.log_probs(&x, &mask, true);
            }
        });
        let after = mean_greedy(&policy);
        println!("| {u}x{v} | {before:.3} | {after:.3} |");
    }
}
