//! f32 against bfloat16 inference: forward time by batch and scale, and RL greedy and
//! sampling (10) with the committed 10x3 policy on fresh instances of three scales, E and
//! time per method. `cargo run --release -p uav-policy --example precision [CHECKPOINT]`.
//! The instances are generated from seeds 7000.., apart from Table 5's.

use std::time::Instant;

use tch::{Device, Kind, Tensor};
use uav_model::effectiveness;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::FEATURES;
use uav_policy::{Decoding, Policy, Precision, decode};

fn main() {
    let checkpoint = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "checkpoints/policy-10x3.safetensors".into());
    let mut policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
    println!("threads: {}", tch::get_num_threads());
    println!("| B x U x V | f32 ms | bf16 ms |");
    for (b, u, v) in [
        (1i64, 10i64, 3i64),
        (1, 20, 6),
        (10, 10, 3),
        (1, 50, 6),
        (1, 50, 10),
        (5, 20, 6),
        (10, 50, 10),
    ] {
        let x = Tensor::rand([b, u, v, FEATURES as i64], (Kind::Float, Device::Cpu));
        let mask = Tensor::ones([b, u * v], (Kind::Bool, Device::Cpu));
        let mut ms = Vec::new();
        for precision in [Precision::F32, Precision::Bf16] {
            policy.set_precision(precision).unwrap();
            for _ in 0..5 {
                let _ = policy.infer_log_probs(&x, &mask);
            }
            let n = 40;
            let t = Instant::now();
            for _ in 0..n {
                let _ = policy.infer_log_probs(&x, &mask);
            }
            ms.push(t.elapsed().as_secs_f64() * 1e3 / n as f64);
        }
        println!("| {b}x{u}x{v} | {:.3} | {:.3} |", ms[0], ms[1]);
    }
    println!("\n| scale | decoding | precision | mean E | mean s |");
    for (u, v) in [(10, 3), (20, 6), (50, 10)] {
        let instances: Vec<_> = (0..10)
            .map(|k| generate(&GeneratorConfig::paper(u, v), 7000 + k))
            .collect();
        for decoding in [Decoding::Greedy, Decoding::Sample(10)] {
            for precision in [Precision::F32, Precision::Bf16, Precision::Auto] {
                policy.set_precision(precision).unwrap();
                let t = Instant::now();
                let e: f64 = instances
                    .iter()
                    .map(|s| effectiveness(s, &decode(&policy, s, decoding, 1)))
                    .sum::<f64>()
                    / instances.len() as f64;
                let secs = t.elapsed().as_secs_f64() / instances.len() as f64;
                println!("| {u}x{v} | {decoding:?} | {precision:?} | {e:.3} | {secs:.3} |");
            }
        }
    }
}
