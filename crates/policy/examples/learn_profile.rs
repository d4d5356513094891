//! Where a training update's time goes: play, then the learning pass split into forward
//! and backward, per scale. `cargo run --release -p uav-policy --example learn_profile`.

use std::sync::atomic::AtomicBool;
use std::time::Instant;

use tch::{Device, Kind};
use uav_model::sim::RecordBuf;
use uav_policy::train::{PlayHere, Rollouts};
use uav_policy::{Baseline, NetworkConfig, Policy, TrainConfig, TrainPrecision, TrainState, learn};

fn main() {
    uav_policy::allocator::keep_freed_memory();
    let scales: Vec<(usize, usize)> = std::env::args()
        .nth(1)
        .map(|s| {
            s.split(',')
                .map(|p| {
                    let (u, v) = p.split_once('x').unwrap();
                    (u.parse().unwrap(), v.parse().unwrap())
                })
                .collect()
        })
        .unwrap_or(vec![(10, 3), (10, 10)]);
    println!("threads {}", tch::get_num_threads());
    let precision = match std::env::args().nth(2).as_deref() {
        Some("bf16") => TrainPrecision::Bf16,
        _ => TrainPrecision::F32,
    };
    for scale in scales {
        let config = TrainConfig {
            episodes: 64,
            episodes_per_update: 64,
            samples_per_instance: 8,
            baseline: Baseline::Shared,
            lr_policy: 2e-4,
            validate_every: 0,
            scales: vec![scale],
            precision,
            ..TrainConfig::default()
        };
        let policy = Policy::seeded(NetworkConfig::default(), Device::Cpu, 0);
        let mut state = TrainState::new(&policy, &config);
        let stop = AtomicBool::new(false);
        let mut here = PlayHere::new(&config);
        for rep in 0..3 {
            let t0 = Instant::now();
            let held: Vec<RecordBuf> = here.gather(&policy, rep * 8, 8, &stop).unwrap().unwrap();
            let play = t0.elapsed().as_secs_f64();
            let views: Vec<_> = held.iter().map(|r| r.record()).collect();
            let rows: usize = views.iter().map(|r| r.steps * r.shape.rollouts).sum();
            let live: usize = views
                .iter()
                .map(|r| r.actions().iter().filter(|&&a| a >= 0).count())
                .sum();
            let t1 = Instant::now();
            learn::update(&policy, &config, &mut state, &views);
            let learn_s = t1.elapsed().as_secs_f64();
            println!(
                "{}x{} rep {rep}: play {play:.3} s, learn {learn_s:.3} s, rows {rows}, live {live}",
                scale.0, scale.1
            );
        }
        // Forward and backward alone over the same rows.
        let held: Vec<RecordBuf> = here.gather(&policy, 100, 8, &stop).unwrap().unwrap();
        let views: Vec<_> = held.iter().map(|r| r.record()).collect();
        let refs: Vec<_> = views.iter().collect();
        let (x, mask) = learn::stack_states(&refs, Device::Cpu);
        let half = uav_policy::bf16::Bf16Copy::new(&policy);
        let xh = x.to_kind(Kind::BFloat16);
        for k in 0..4 {
            let net = if k < 2 { &policy.net } else { &half.net };
            let x = if k < 2 { &x } else { &xh };
            let t = Instant::now();
            let lp = net.log_probs(x, &mask, true);
            let f = t.elapsed().as_secs_f64();
            let loss = lp.masked_fill(&lp.isinf(), 0.0).sum(Kind::Float);
            let t = Instant::now();
            loss.backward();
            let b = t.elapsed().as_secs_f64();
            println!(
                "  {} forward {f:.3} s, backward {b:.3} s over {} rows",
                if k < 2 { "f32" } else { "bf16" },
                x.size()[0]
            );
        }
    }
}
