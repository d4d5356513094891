//! Runs `vlsn` on WTA files (or instance files, `.json`) and prints greedy's and the search's
//! surviving value and time:
//! `cargo run --release -p uav-solvers --example wta_search -- SECONDS FILE...`. A FILE
//! written `random:W:MU:SEED` is a random instance like the public ones (W weapons, 2W
//! targets, values uniform in 1..=100, p uniform in [0, 1)): the instances to tune on, so
//! the public ones stay a test. With `EXACT_SECONDS=N` in the environment, the exact solver
//! (N s limit) runs too, for the optimum to compare with; it stops at a relative gap of
//! `EXACT_GAP` (default 1e-6), on the surviving value for WTA instances, on E for the others.
//! With `KICKS=N`, the search stops after N kicks (or SECONDS): the time of a fixed amount of
//! search. `SEED=N` seeds its kicks (default 0). `CHAINS=N` runs N searches at once, a
//! thread each, the best kept (default 1). The search runs as the `vlsn` method does, from
//! its start ([`uav_solvers::vlsn_method`]), within SECONDS in all; with `FROM=greedy`, or
//! with `KICKS`, from greedy's solution alone.

use std::time::{Duration, Instant};

use uav_model::io::{is_wta_file, read_any_instance};
use uav_solvers::{Greedy, Solver, Vlsn, vlsn};

fn main() {
    let mut args = std::env::args().skip(1);
    let seconds: f64 = args
        .next()
        .and_then(|s| s.parse().ok())
        .expect("SECONDS FILE...");
    let kicks = env("KICKS");
    let seed = env("SEED").unwrap_or(0);
    let chains = env("CHAINS").unwrap_or(1);
    for file in args {
        // WTA instances: random ones and the files `read_any_instance` reads as WTA.
        let wta = file.starts_with("random:") || is_wta_file(&file);
        let s = match file.strip_prefix("random:") {
            Some(spec) => random(spec),
            None => read_any_instance(&file).expect("a WTA or instance file"),
        };
        let total: f64 = s.targets.iter().map(|t| t.value).sum();
        let start = Greedy.solve(&s, 0).unwrap();
        let t = Instant::now();
        let budget = Duration::from_secs_f64(seconds);
        let from_greedy = kicks.is_some() || std::env::var("FROM").is_ok_and(|f| f == "greedy");
        let (found, work) = match from_greedy {
            true => vlsn::search_chains(&s, &start, budget, kicks, seed, chains),
            false => {
                let method = Vlsn { budget, chains };
                let outcome = method.solve_reported(&s, seed).unwrap();
                (outcome.solution, outcome.search.unwrap_or_default())
            }
        };
        let secs = t.elapsed().as_secs_f64();
        assert!(uav_model::check(&s, &found).is_ok());
        if let Some(limit) = env("EXACT_SECONDS") {
            let rel_gap = env("EXACT_GAP").unwrap_or(1e-6);
            let config = uav_solvers::ExactConfig {
                time_limit_s: limit,
                rel_gap,
                gap_on_surviving: wta,
                ..Default::default()
            };
            let t = Instant::now();
            let (_, b) = uav_solvers::Exact { config }
                .solve_with_bounds(&s, 0)
                .unwrap();
            let b = b.unwrap();
            println!(
                "{file}: exact {:.4} bound {:.4} {:?} in {:.1} s",
                total - b.lower,
                total - b.upper,
                b.status,
                t.elapsed().as_secs_f64()
            );
        }
        println!(
            "{file}: greedy {:.4}  vlsn {:.4} in {secs:.2} s, {} kicks{}",
            total - uav_model::effectiveness(&s, &start),
            total - uav_model::effectiveness(&s, &found),
            work.kicks,
            if work.timed_out {
                ", stopped by the clock"
            } else {
                ""
            },
        );
    }
}

/// The environment variable `name`, parsed, where it is set.
fn env<T: std::str::FromStr>(name: &str) -> Option<T> {
    std::env::var(name).ok().and_then(|x| x.parse().ok())
}

fn random(spec: &str) -> uav_model::Scenario {
    use rand::SeedableRng;
    let f: Vec<u64> = spec
        .split(':')
        .map(|x| x.parse().expect("W:MU:SEED"))
        .collect();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(f[2]);
    uav_model::generator::random_wta(spec, f[0] as usize, f[1] as u32, &mut rng)
}
