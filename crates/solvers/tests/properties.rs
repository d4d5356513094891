//! Property tests: every solver returns a feasible solution on random instances of random
//! size, and the same seed gives the same solution.

use proptest::prelude::*;
use uav_model::generator::{Formation, GeneratorConfig, PMode, generate};
use uav_model::sim::Env;
use uav_model::{DistanceModel, Scenario, check, effectiveness};
use uav_solvers::{
    ExactConfig, SolverOptions, by_name, classical_names, greedy_episode, greedy_step, polish,
    polish_starts,
};

fn scenarios() -> impl Strategy<Value = Scenario> {
    (
        1usize..=60,
        1usize..=12,
        any::<u64>(),
        prop::bool::ANY,
        0usize..3,
        0.01f64..0.3,
    )
        .prop_map(|(m, n, seed, from_start, p_mode, t)| {
            generate(
                &GeneratorConfig {
                    n_uavs: m,
                    formation: Formation::for_targets(n),
                    p_mode: [PMode::Pair, PMode::Uav, PMode::Constant][p_mode],
                    time_limit_h: t,
                    distance_model: if from_start {
                        DistanceModel::FromStart
                    } else {
                        DistanceModel::Sequential
                    },
                    ..GeneratorConfig::default()
                },
                seed,
            )
        })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// The searches stop on their own (stale-kick limit, local optimum) long before the
    /// budget here: a budget that binds makes the result depend on the machine's speed, which
    /// a loaded debug build on 2 cores can reach.
    #[test]
    fn every_solver_is_feasible_and_reproducible(s in scenarios(), seed in any::<u64>()) {
        let options = SolverOptions {
            polish_budget: std::time::Duration::from_secs(3600),
            ..SolverOptions::default()
        };
        let methods = classical_names().into_iter().filter(|m| *m != "exact").map(|m| m.to_string());
        for method in methods.chain(["greedy+polish".to_string()]) {
            let solver = by_name(&method, &options).unwrap();
            let sol = solver.solve(&s, seed).unwrap();
            prop_assert!(check(&s, &sol).is_ok(), "{}: {:?}", method, check(&s, &sol));
            prop_assert_eq!(&sol, &solver.solve(&s, seed).unwrap());
        }
    }

    /// Exact under a short time limit: feasible whatever the size (its result then depends
    /// on the time it had, so it is not compared across runs).
    #[test]
    fn exact_is_feasible_on_random_sizes(s in scenarios()) {
        let options = SolverOptions {
            exact: ExactConfig { time_limit_s: 0.5, ..ExactConfig::default() },
            ..SolverOptions::default()
        };
        let sol = by_name("exact", &options).unwrap().solve(&s, 0).unwrap();
        prop_assert!(check(&s, &sol).is_ok());
    }

    /// Greedy's own episode is one of the multi-start's starts.
    #[test]
    fn multistart_greedy_is_never_below_greedy(s in scenarios()) {
        let e = |name: &str| {
            let sol = by_name(name, &SolverOptions::default()).unwrap().solve(&s, 0).unwrap();
            effectiveness(&s, &sol)
        };
        prop_assert!(e("greedy-multistart") >= e("greedy"));
    }

    #[test]
    fn greedy_episode_return_is_its_effectiveness(s in scenarios()) {
        let mut env = Env::new(&s);
        let ret = greedy_episode(&mut env);
        let e = effectiveness(&s, &env.solution());
        prop_assert!((ret - e).abs() <= 1e-9 * e.max(1.0));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(8))]

    /// A multi-start method's candidates are distinct, feasible and best first, the first
    /// being its solution; `+polish` from all of them is feasible and at least as good as the
    /// search from the first alone.
    #[test]
    fn polish_from_every_start_is_never_below_polish_from_the_best(s in scenarios()) {
        let budget = std::time::Duration::from_secs(3600);
        let options = SolverOptions { polish_budget: budget, ..SolverOptions::default() };
        let multistart = by_name("greedy-multistart", &options).unwrap();
        let starts = multistart.candidates_batch(&[&s], &[0]).unwrap().pop().unwrap();
        prop_assert_eq!(&starts[0], &multistart.solve(&s, 0).unwrap());
        for (k, start) in starts.iter().enumerate() {
            prop_assert!(check(&s, start).is_ok());
            prop_assert!(!starts[..k].contains(start));
            if k > 0 {
                prop_assert!(effectiveness(&s, start) <= effectiveness(&s, &starts[k - 1]) + 1e-9);
            }
        }
        let all = by_name("greedy-multistart+polish", &options).unwrap().solve(&s, 0).unwrap();
        prop_assert!(check(&s, &all).is_ok());
        prop_assert_eq!(&all, &polish_starts(&s, &starts, budget));
        let first = polish(&s, &starts[0], budget);
        prop_assert!(effectiveness(&s, &all) >= effectiveness(&s, &first));
    }
}

/// Greedy by its plain definition: a scan of every pair each step ([`greedy_step`]).
fn greedy_by_full_scan(s: &Scenario) -> uav_model::Solution {
    let mut env = Env::new(s);
    while let Some(pair) = greedy_step(&env) {
        env.step(pair).unwrap();
    }
    env.solution()
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(128))]

    #[test]
    fn incremental_greedy_is_the_full_scan_greedy(s in scenarios()) {
        let fast = by_name("greedy", &SolverOptions::default()).unwrap().solve(&s, 0).unwrap();
        let slow = greedy_by_full_scan(&s);
        // Same plans whenever tied gains are positive; every value is positive here except
        // under p = 1, which the generator never draws.
        prop_assert_eq!(fast, slow);
    }
}
