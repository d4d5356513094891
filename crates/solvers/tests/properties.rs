//! Property tests: every solver returns a feasible solution on random instances of random
//! size, and the same seed gives the same solution.

use proptest::prelude::*;
use uav_model::generator::{Formation, GeneratorConfig, PMode, generate};
use uav_model::sim::Env;
use uav_model::{DistanceModel, Scenario, check, effectiveness};
use uav_solvers::{METHODS, SolverOptions, by_name, greedy_episode};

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
    #![proptest_config(ProptestConfig::with_cases(48))]

    #[test]
    fn every_solver_is_feasible_and_reproducible(s in scenarios(), seed in any::<u64>()) {
        for method in METHODS {
            let solver = by_name(method, &SolverOptions::default()).unwrap();
            let sol = solver.solve(&s, seed).unwrap();
            prop_assert!(check(&s, &sol).is_ok(), "{}: {:?}", method, check(&s, &sol));
            prop_assert_eq!(&sol, &solver.solve(&s, seed).unwrap());
        }
    }

    #[test]
    fn greedy_episode_return_is_its_effectiveness(s in scenarios()) {
        let mut env = Env::new(&s);
        let ret = greedy_episode(&mut env);
        let e = effectiveness(&s, &env.solution());
        prop_assert!((ret - e).abs() <= 1e-9 * e.max(1.0));
    }
}
