//! Benchmarks of the simulator and of whole solves (issue 2's targets: RSA or greedy at
//! 50x10 under 100 µs, GA at 50x10 under 50 ms, one core).
//!
//! `cargo bench -p uav-solvers --bench solvers`. Throughput of simulator steps is reported
//! per element (one element = one step); "all cores" runs independent episodes on rayon's
//! pool, one environment per task.

use std::hint::black_box;

use criterion::{BenchmarkId, Criterion, Throughput, criterion_group, criterion_main};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use uav_model::Scenario;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::Env;
use uav_solvers::{SolverOptions, by_name, classical_names, random_episode};

fn scenario(m: usize, n: usize) -> Scenario {
    generate(&GeneratorConfig::paper(m, n), 42)
}

fn steps_of_one_episode(s: &Scenario) -> u64 {
    let mut env = Env::new(s);
    random_episode(&mut env, &mut ChaCha8Rng::seed_from_u64(0));
    env.actions().len() as u64
}

fn simulator(c: &mut Criterion) {
    let mut g = c.benchmark_group("simulator");
    for (m, n) in [(10, 3), (50, 10)] {
        let s = scenario(m, n);
        let steps = steps_of_one_episode(&s);
        g.throughput(Throughput::Elements(steps));
        g.bench_function(
            BenchmarkId::new("random-episode-1-thread", format!("{m}x{n}")),
            |b| {
                let mut env = Env::new(&s);
                let mut rng = ChaCha8Rng::seed_from_u64(1);
                b.iter(|| {
                    env.reset();
                    let ret = random_episode(&mut env, &mut rng);
                    assert!(env.actions().len() as u64 >= steps / 2, "a whole episode");
                    black_box(ret)
                })
            },
        );
        const EPISODES: usize = 256;
        g.throughput(Throughput::Elements(steps * EPISODES as u64));
        g.bench_function(
            BenchmarkId::new("random-episodes-all-cores", format!("{m}x{n}")),
            |b| {
                let mut envs: Vec<Env> = (0..EPISODES).map(|_| Env::new(&s)).collect();
                b.iter(|| {
                    envs.par_iter_mut().enumerate().for_each(|(k, env)| {
                        env.reset();
                        black_box(random_episode(
                            env,
                            &mut ChaCha8Rng::seed_from_u64(k as u64),
                        ));
                    })
                })
            },
        );
    }
    g.finish();
}

fn solve(c: &mut Criterion) {
    let mut g = c.benchmark_group("solve");
    g.sample_size(20);
    for (m, n) in [(10, 3), (50, 10)] {
        let s = scenario(m, n);
        for method in classical_names() {
            let solver = by_name(method, &SolverOptions::default()).unwrap();
            g.bench_function(BenchmarkId::new(method, format!("{m}x{n}")), |b| {
                b.iter(|| black_box(solver.solve(&s, 7).unwrap()))
            });
        }
    }
    g.finish();
}

criterion_group!(benches, simulator, solve);
criterion_main!(benches);
