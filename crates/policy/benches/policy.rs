//! Inference benchmarks of the policy: one forward pass at 10x3 and 50x10 in f32 and
//! bfloat16 (throughput in FLOP/s, counted analytically below), a large matrix product in
//! both on the same threads (the machine's limit), whole RL solves at 50x10 (f32 and the
//! default `auto` precision) and one training update at 10x3.
//!
//! `cargo bench -p uav-policy --bench policy`. Criterion reports "elem/s" where an element
//! is one floating-point operation, so Gelem/s reads as GFLOP/s.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tch::{Device, Kind, Tensor};
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::FEATURES;
use uav_policy::Baseline;
use uav_policy::throughput::forward_flops;
use uav_policy::{
    Decoding, NetworkConfig, Policy, Precision, TrainConfig, TrainState, decode, train,
};

fn forward(cr: &mut Criterion) {
    let c = NetworkConfig::default();
    let mut policy = Policy::seeded(c, Device::Cpu, 0);
    let mut g = cr.benchmark_group("forward");
    for (b, u, v) in [(1, 10, 3), (1, 50, 10), (10, 50, 10)] {
        let x = Tensor::rand([b, u, v, FEATURES as i64], (Kind::Float, Device::Cpu));
        let mask = Tensor::ones([b, u * v], (Kind::Bool, Device::Cpu));
        g.throughput(Throughput::Elements(forward_flops(&c, b, u, v) as u64));
        for precision in [Precision::F32, Precision::Bf16] {
            policy.set_precision(precision).unwrap();
            g.bench_function(
                BenchmarkId::new(format!("{precision:?}"), format!("{b}x{u}x{v}")),
                |bench| bench.iter(|| black_box(policy.infer_log_probs(&x, &mask))),
            );
        }
    }
    let n = 1024;
    for kind in [Kind::Float, Kind::BFloat16] {
        let (a, m) = (
            Tensor::rand([n, n], (kind, Device::Cpu)),
            Tensor::rand([n, n], (kind, Device::Cpu)),
        );
        g.throughput(Throughput::Elements(2 * (n * n * n) as u64));
        g.bench_function(
            BenchmarkId::new("matmul-1024", format!("{kind:?}")),
            |bench| bench.iter(|| black_box(a.matmul(&m))),
        );
    }
    g.finish();
}

fn solve(cr: &mut Criterion) {
    let mut policy = Policy::seeded(NetworkConfig::default(), Device::Cpu, 0);
    let s = generate(&GeneratorConfig::paper(50, 10), 42);
    let mut g = cr.benchmark_group("rl-solve");
    g.sample_size(10);
    for precision in [Precision::F32, Precision::Auto] {
        policy.set_precision(precision).unwrap();
        for decoding in [Decoding::Greedy, Decoding::Sample(10)] {
            g.bench_function(
                BenchmarkId::new(format!("{decoding:?}-{precision:?}"), "50x10"),
                |bench| bench.iter(|| black_box(decode(&policy, &s, decoding, 1))),
            );
        }
    }
    g.finish();
}

/// One update of the committed training configuration at 10x3 (64 episodes: 8 instances x 8
/// rollouts, shared baseline): play and learn. Elements are episodes.
fn train_update(cr: &mut Criterion) {
    let config = TrainConfig {
        episodes: 64,
        episodes_per_update: 64,
        samples_per_instance: 8,
        baseline: Baseline::Shared,
        lr_policy: 2e-4,
        validate_every: 0,
        ..TrainConfig::default()
    };
    let mut policy = Policy::seeded(NetworkConfig::default(), Device::Cpu, 0);
    let mut state = TrainState::new(&policy, &config);
    let stop = std::sync::atomic::AtomicBool::new(false);
    let mut g = cr.benchmark_group("train");
    g.sample_size(10);
    g.throughput(Throughput::Elements(64));
    g.bench_function("update-10x3-64-episodes", |bench| {
        bench.iter(|| {
            let rows = train(
                &mut policy,
                &config,
                &mut state,
                &mut std::io::sink(),
                &stop,
            );
            black_box(rows.unwrap())
        })
    });
    g.finish();
}

criterion_group!(benches, forward, solve, train_update);
criterion_main!(benches);
