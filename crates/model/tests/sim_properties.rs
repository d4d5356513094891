//! Property tests of the simulator and the objective on random instances of random size.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uav_model::generator::{Formation, GeneratorConfig, PMode, generate};
use uav_model::sim::{Env, FEATURES, FeatureScale, Pair};
use uav_model::{DistanceModel, Scenario, Solution, check, effectiveness};

/// Random paper-like scenarios: 1-60 UAVs, 1-12 targets, both distance models, all p modes,
/// time limits from very tight to loose.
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
            let cfg = GeneratorConfig {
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
            };
            generate(&cfg, seed)
        })
}

/// A random episode, stopped after at most `max_steps`; returns the rewards.
fn random_walk(env: &mut Env, rng: &mut ChaCha8Rng, max_steps: usize) -> Vec<f64> {
    let mut rewards = Vec::new();
    while rewards.len() < max_steps {
        let Some(pair) = env.random_feasible(rng) else {
            break;
        };
        rewards.push(env.step(pair).unwrap());
    }
    rewards
}

/// Does the simulator accept these plans, task by task?
fn simulator_accepts(s: &Scenario, sol: &Solution) -> bool {
    if sol.plans.len() != s.n_uavs() {
        return false;
    }
    let mut env = Env::new(s);
    sol.plans.iter().enumerate().all(|(uav, plan)| {
        plan.iter()
            .all(|&target| env.step(Pair { uav, target }).is_ok())
    })
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    #[test]
    fn effectiveness_is_the_sum_of_rewards(s in scenarios(), seed in any::<u64>()) {
        let mut env = Env::new(&s);
        let rewards = random_walk(&mut env, &mut ChaCha8Rng::seed_from_u64(seed), usize::MAX);
        prop_assert!(env.is_done());
        prop_assert!(rewards.len() <= s.total_attacks());
        prop_assert!(rewards.iter().all(|&r| r >= 0.0));
        let sol = env.solution();
        prop_assert!(check(&s, &sol).is_ok());
        let e = effectiveness(&s, &sol);
        let sum: f64 = rewards.iter().sum();
        prop_assert!((e - sum).abs() <= 1e-9 * e.max(1.0), "E {} vs rewards {}", e, sum);
        prop_assert!((env.effectiveness() - e).abs() <= 1e-9 * e.max(1.0));
        let total_value: f64 = s.targets.iter().map(|t| t.value).sum();
        prop_assert!(e <= total_value + 1e-9);
    }

    #[test]
    fn mask_and_features_agree_with_the_state(s in scenarios(), seed in any::<u64>(), steps in 0usize..40) {
        let mut env = Env::new(&s);
        random_walk(&mut env, &mut ChaCha8Rng::seed_from_u64(seed), steps);
        let scale = FeatureScale::of(&s);
        let mut out = vec![0.0f32; s.n_uavs() * s.n_targets() * FEATURES];
        env.write_features(&scale, &mut out);
        prop_assert!(out.iter().all(|f| f.is_finite()));
        prop_assert_eq!(env.n_feasible(), env.mask().iter().filter(|&&f| f).count());
        let base = env.solution();
        for (k, pair) in out.chunks_exact(FEATURES).enumerate() {
            let (uav, target) = (k / s.n_targets(), k % s.n_targets());
            prop_assert_eq!(pair[11] == 0.0, env.mask()[k]);
            prop_assert_eq!(pair[9] as f64, s.p(uav, target) as f32 as f64);
            // The mask says exactly which appended tasks the feasibility check accepts.
            let mut next = base.clone();
            next.plans[uav].push(target);
            prop_assert_eq!(check(&s, &next).is_ok(), env.mask()[k]);
        }
    }

    /// Adding a feasible task anywhere never lowers E; every single-step corruption of a
    /// feasible solution (a task inserted or replaced anywhere, an index out of range, a plan
    /// added or removed) that the simulator refuses, the check refuses too, and vice versa.
    #[test]
    fn check_and_monotonicity_under_single_edits(s in scenarios(), seed in any::<u64>(), steps in 0usize..30) {
        let mut env = Env::new(&s);
        random_walk(&mut env, &mut ChaCha8Rng::seed_from_u64(seed), steps);
        let base = env.solution();
        prop_assert!(check(&s, &base).is_ok());
        let e0 = effectiveness(&s, &base);
        let nv = s.n_targets();
        // Edits on two UAVs keep the test fast on 60-UAV swarms.
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 1);
        let uavs = [rng.random_range(0..s.n_uavs()), rng.random_range(0..s.n_uavs())];
        for &i in &uavs {
            let len = base.plans[i].len();
            for target in 0..=nv {
                for at in 0..=len {
                    let mut edit = base.clone();
                    edit.plans[i].insert(at, target);
                    let ok = check(&s, &edit).is_ok();
                    prop_assert_eq!(ok, simulator_accepts(&s, &edit));
                    if ok {
                        prop_assert!(effectiveness(&s, &edit) >= e0 - 1e-12);
                    }
                    if at < len {
                        let mut edit = base.clone();
                        edit.plans[i][at] = target;
                        prop_assert_eq!(check(&s, &edit).is_ok(), simulator_accepts(&s, &edit));
                    }
                }
            }
            // A full plan takes no more tasks, whatever they are.
            if len == s.uavs[i].attacks as usize {
                let mut edit = base.clone();
                edit.plans[i].push(0);
                prop_assert!(check(&s, &edit).is_err());
            }
        }
        let mut fewer = base.clone();
        fewer.plans.pop();
        prop_assert!(check(&s, &fewer).is_err());
        let mut more = base.clone();
        more.plans.push(Vec::new());
        prop_assert!(check(&s, &more).is_err());
    }

    #[test]
    fn effectiveness_ignores_task_order(s in scenarios(), seed in any::<u64>()) {
        let mut env = Env::new(&s);
        random_walk(&mut env, &mut ChaCha8Rng::seed_from_u64(seed), usize::MAX);
        let sol = env.solution();
        let mut reversed = sol.clone();
        reversed.plans.iter_mut().for_each(|p| p.reverse());
        let (a, b) = (effectiveness(&s, &sol), effectiveness(&s, &reversed));
        prop_assert!((a - b).abs() <= 1e-9 * a.max(1.0));
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// A reset, at the end of an episode or in the middle, gives back the initial state.
    #[test]
    fn reset_is_a_fresh_episode(s in scenarios(), seed in any::<u64>(), steps in 0usize..200) {
        let fresh = Env::new(&s);
        let scale = FeatureScale::of(&s);
        let mut a = vec![0.0f32; s.n_uavs() * s.n_targets() * FEATURES];
        let mut b = a.clone();
        fresh.write_features(&scale, &mut a);
        let mut env = Env::new(&s);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for _ in 0..2 {
            random_walk(&mut env, &mut rng, steps);
            env.reset();
            prop_assert_eq!(env.mask(), fresh.mask());
            prop_assert_eq!(env.n_feasible(), fresh.n_feasible());
            env.write_features(&scale, &mut b);
            prop_assert_eq!(&a, &b);
        }
    }
}
