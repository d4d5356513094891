//! Inference benchmarks of the policy: one forward pass at 10x3 and 50x10 (throughput in
//! FLOP/s, counted analytically below), a large matrix product on the same threads (the
//! machine's limit), and whole RL solves at 50x10.
//!
//! `cargo bench -p uav-policy --bench policy`. Criterion reports "elem/s" where an element
//! is one floating-point operation, so Gelem/s reads as GFLOP/s.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use tch::{Device, Kind, Tensor};
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::FEATURES;
use uav_policy::{Decoding, NetworkConfig, Policy, decode};

/// Multiply-adds of one policy forward pass over a batch, times two.
fn forward_flops(c: &NetworkConfig, b: i64, u: i64, v: i64) -> u64 {
    let (h, ff, p) = (c.hidden, c.ff, u * v);
    let projections = 4 * p * h * h; // q, k, v, out
    let feed_forward = 2 * p * h * ff;
    let agent_wise = projections + 2 * v * u * u * h + feed_forward;
    let task_wise = projections + 2 * u * v * v * h + feed_forward;
    let per_state = p * FEATURES as i64 * h + c.stacks * (agent_wise + task_wise) + p * h;
    (2 * b * per_state) as u64
}

fn forward(cr: &mut Criterion) {
    let c = NetworkConfig::default();
    let policy = Policy::seeded(c, Device::Cpu, 0);
    let mut g = cr.benchmark_group("forward");
    for (b, u, v) in [(1, 10, 3), (1, 50, 10), (10, 50, 10)] {
        let x = Tensor::rand([b, u, v, FEATURES as i64], (Kind::Float, Device::Cpu));
        let mask = Tensor::ones([b, u * v], (Kind::Bool, Device::Cpu));
        g.throughput(Throughput::Elements(forward_flops(&c, b, u, v)));
        g.bench_function(
            BenchmarkId::new("no-grad", format!("{b}x{u}x{v}")),
            |bench| {
                bench.iter(|| tch::no_grad(|| black_box(policy.net.log_probs(&x, &mask, false))))
            },
        );
    }
    let n = 1024;
    let (a, m) = (
        Tensor::rand([n, n], (Kind::Float, Device::Cpu)),
        Tensor::rand([n, n], (Kind::Float, Device::Cpu)),
    );
    g.throughput(Throughput::Elements(2 * (n * n * n) as u64));
    g.bench_function("matmul-1024", |bench| {
        bench.iter(|| black_box(a.matmul(&m)))
    });
    g.finish();
}

fn solve(cr: &mut Criterion) {
    let policy = Policy::seeded(NetworkConfig::default(), Device::Cpu, 0);
    let s = generate(&GeneratorConfig::paper(50, 10), 42);
    let mut g = cr.benchmark_group("rl-solve");
    g.sample_size(10);
    for decoding in [Decoding::Greedy, Decoding::Sample(10)] {
        g.bench_function(
            BenchmarkId::new(format!("{decoding:?}"), "50x10"),
            |bench| bench.iter(|| black_box(decode(&policy, &s, decoding, 1))),
        );
    }
    g.finish();
}

criterion_group!(benches, forward, solve);
criterion_main!(benches);
