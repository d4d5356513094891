//! `worker`: the rollout process.
//!
//! For now it plays episodes with the uniform random behaviour policy (RSA) on freshly
//! generated instances, drawing each episode's scale from `--scales`, across the cores, and
//! reports the rollout throughput. The policy-driven rollouts that stream to the learner
//! replace the behaviour policy when the policy crate lands (issue 4 and 5).

use std::time::Instant;

use anyhow::{Context, bail};
use clap::Parser;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;
use uav_model::generator::{GeneratorConfig, generate, parse_scale};
use uav_model::sim::Env;
use uav_solvers::random_episode;

#[derive(Parser)]
#[command(
    name = "worker",
    version,
    about = "Plays task-assignment episodes and reports rollout throughput"
)]
struct Args {
    /// Scales to draw each episode's instance from, `MxN` (N = 3, 6 or 10), comma-separated.
    #[arg(long, value_delimiter = ',', default_value = "10x3,20x6,50x10")]
    scales: Vec<String>,
    /// Number of episodes.
    #[arg(long, default_value_t = 10_000)]
    episodes: u64,
    /// Seed of the episode stream: episode k uses instance seed `seed + k`.
    #[arg(long, default_value_t = 0)]
    seed: u64,
}

fn main() -> anyhow::Result<()> {
    let args = Args::parse();
    let configs = args
        .scales
        .iter()
        .map(|s| {
            parse_scale(s)
                .map(|(m, n)| GeneratorConfig::paper(m, n))
                .with_context(|| {
                    format!("--scales: `{s}` is not a scale like 10x3 (targets 3, 6 or 10)")
                })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    if configs.is_empty() {
        bail!("--scales: name at least one scale");
    }
    let start = Instant::now();
    let (steps, ret) = (0..args.episodes)
        .into_par_iter()
        .map(|k| {
            let mut rng = ChaCha8Rng::seed_from_u64(args.seed.wrapping_add(k));
            let cfg = &configs[rng.random_range(0..configs.len())];
            let scenario = generate(cfg, args.seed.wrapping_add(k));
            let mut env = Env::new(&scenario);
            let ret = random_episode(&mut env, &mut rng);
            (env.actions().len() as u64, ret)
        })
        .reduce(|| (0, 0.0), |a, b| (a.0 + b.0, a.1 + b.1));
    let secs = start.elapsed().as_secs_f64();
    println!(
        "{} episodes ({} steps) in {:.3} s on {} threads: {:.0} episodes/s, {:.0} steps/s, mean return {:.3}",
        args.episodes,
        steps,
        secs,
        rayon::current_num_threads(),
        args.episodes as f64 / secs,
        steps as f64 / secs,
        ret / args.episodes.max(1) as f64
    );
    Ok(())
}
