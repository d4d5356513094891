//! What a policy's batch-norm running statistics cost at each scale: greedy E with the
//! checkpoint's statistics, then with that scale's own ([`uav_policy::statistics`], the
//! default calibration, as `orchestrator calibrate` estimates them).
//! `cargo run --release -p uav-policy --example batch_norm [CHECKPOINT]`.
//! The instances are generated from seeds 7000.., apart from Table 5's and from the
//! calibration's.

use tch::Device;
use uav_model::effectiveness;
use uav_model::generator::{GeneratorConfig, generate};
use uav_policy::calibrate::{Calibration, calibrate};
use uav_policy::{Decoding, Policy, Precision, decode};

fn main() {
    let checkpoint = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "checkpoints/policy-mixed.safetensors".into());
    let mut policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
    policy.set_precision(Precision::F32).unwrap();
    policy.scale_statistics.clear();
    println!("| scale | checkpoint statistics | this scale's statistics |");
    println!("|---|---|---|");
    for (u, v) in [(10, 3), (10, 10), (20, 6), (50, 10)] {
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
        let stats = calibrate(&policy, (u, v), &Calibration::default());
        policy.scale_statistics.insert((u, v), stats);
        let after = mean_greedy(&policy);
        println!("| {u}x{v} | {before:.3} | {after:.3} |");
    }
}
