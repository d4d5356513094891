//! The exact solver against brute force, the independent optima and the other methods; the
//! guarantees of the local search and of the neighbourhood search.

use std::path::PathBuf;
use std::time::Duration;

use proptest::prelude::*;
use uav_model::generator::{Formation, GeneratorConfig, PMode, generate};
use uav_model::io::read_instance;
use uav_model::{DistanceModel, Scenario, Solution, Target, Uav, check, effectiveness};
use uav_solvers::{
    Exact, ExactConfig, ProofStatus, Solver, SolverOptions, by_name, classical_names, polish, vlsn,
};

/// Every feasible plan of UAV i, by brute force over task sequences, as distinct multisets.
fn all_plans(s: &Scenario, i: usize) -> Vec<Vec<usize>> {
    let mut out: Vec<Vec<usize>> = vec![vec![]];
    let mut frontier: Vec<Vec<usize>> = vec![vec![]];
    for _ in 0..s.uavs[i].attacks {
        let mut next = Vec::new();
        for seq in &frontier {
            for j in 0..s.n_targets() {
                let mut plans = Solution::empty(s.n_uavs());
                let mut longer = seq.clone();
                longer.push(j);
                plans.plans[i] = longer.clone();
                if check(s, &plans).is_ok() {
                    next.push(longer);
                }
            }
        }
        for seq in &next {
            let mut key = seq.clone();
            key.sort_unstable();
            if !out.iter().any(|p| {
                let mut k = p.clone();
                k.sort_unstable();
                k == key
            }) {
                out.push(seq.clone());
            }
        }
        frontier = next;
    }
    out
}

fn brute_force(s: &Scenario) -> f64 {
    let options: Vec<Vec<Vec<usize>>> = (0..s.n_uavs()).map(|i| all_plans(s, i)).collect();
    let mut best = 0.0f64;
    let mut idx = vec![0usize; s.n_uavs()];
    loop {
        let sol = Solution::new(
            idx.iter()
                .enumerate()
                .map(|(i, &k)| options[i][k].clone())
                .collect(),
        );
        best = best.max(effectiveness(s, &sol));
        let mut u = 0;
        loop {
            if u == idx.len() {
                return best;
            }
            idx[u] += 1;
            if idx[u] < options[u].len() {
                break;
            }
            idx[u] = 0;
            u += 1;
        }
    }
}

fn model(from_start: bool) -> DistanceModel {
    if from_start {
        DistanceModel::FromStart
    } else {
        DistanceModel::Sequential
    }
}

/// Tiny instances with budgets that bind: 1-4 UAVs, 1-3 targets, time limits from 0.03 h.
fn tiny() -> impl Strategy<Value = Scenario> {
    (
        1usize..=4,
        1usize..=3,
        any::<u64>(),
        prop::bool::ANY,
        0.03f64..0.12,
    )
        .prop_map(|(m, n, seed, fs, t)| {
            generate(
                &GeneratorConfig {
                    n_uavs: m,
                    formation: Formation::Uniform { count: n },
                    time_limit_h: t,
                    distance_model: model(fs),
                    ..GeneratorConfig::default()
                },
                seed,
            )
        })
}

fn small() -> impl Strategy<Value = Scenario> {
    (
        2usize..=12,
        prop::sample::select(vec![3usize, 6, 10]),
        any::<u64>(),
        prop::bool::ANY,
        0usize..3,
    )
        .prop_map(|(m, n, seed, fs, pm)| {
            generate(
                &GeneratorConfig {
                    n_uavs: m,
                    formation: Formation::for_targets(n),
                    distance_model: model(fs),
                    p_mode: [PMode::Pair, PMode::Uav, PMode::Constant][pm],
                    ..GeneratorConfig::default()
                },
                seed,
            )
        })
}

/// The least expected surviving value of a WTA instance (every target in range), by brute
/// force over where each unit goes (a unit never does better held back), from p alone.
fn wta_brute_force(s: &Scenario) -> f64 {
    let units: Vec<usize> = (0..s.n_uavs())
        .flat_map(|i| std::iter::repeat_n(i, s.uavs[i].attacks as usize))
        .collect();
    let nv = s.n_targets();
    let mut best = f64::INFINITY;
    for code in 0..nv.pow(units.len() as u32) {
        let mut survival = vec![1.0; nv];
        let mut c = code;
        for &i in &units {
            survival[c % nv] *= 1.0 - s.p(i, c % nv);
            c /= nv;
        }
        let surviving: f64 = s
            .targets
            .iter()
            .zip(&survival)
            .map(|(t, q)| t.value * q)
            .sum();
        best = best.min(surviving);
    }
    best
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(32))]

    /// WTA instances take the counts formulation, with its union-bound rows: 1-3 weapons of
    /// 1-3 units each, twice as many targets.
    #[test]
    fn exact_equals_brute_force_on_tiny_wta_instances(
        (weapons, mu) in (1usize..=3, 1u32..=3).prop_filter("at most 6 units", |(w, m)| w * *m as usize <= 6),
        seed in any::<u64>(),
    ) {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
        let s = uav_model::generator::random_wta("tiny", weapons, mu, &mut rng);
        let (sol, bounds) = Exact::default().solve_with_bounds(&s, 0).unwrap();
        let bounds = bounds.unwrap();
        prop_assert!(check(&s, &sol).is_ok());
        let total: f64 = s.targets.iter().map(|t| t.value).sum();
        let truth = total - wta_brute_force(&s);
        let e = effectiveness(&s, &sol);
        prop_assert!((e - truth).abs() <= 1e-6 * truth.max(1.0), "exact {} brute force {}", e, truth);
        prop_assert_eq!(bounds.status, ProofStatus::Optimal);
        prop_assert!(bounds.upper >= truth - 1e-9);
    }

    #[test]
    fn exact_equals_brute_force_on_tiny_instances(s in tiny()) {
        let (sol, bounds) = Exact::default().solve_with_bounds(&s, 0).unwrap();
        let bounds = bounds.unwrap();
        prop_assert!(check(&s, &sol).is_ok());
        let truth = brute_force(&s);
        let e = effectiveness(&s, &sol);
        prop_assert!((e - truth).abs() <= 1e-6 * truth.max(1.0), "exact {} brute force {}", e, truth);
        prop_assert_eq!(bounds.status, ProofStatus::Optimal);
        prop_assert!(bounds.upper >= truth - 1e-9 && bounds.lower <= truth + 1e-9);
    }

    /// The bound holds whether or not the solve was proven optimal, so a short time limit
    /// keeps this fast on the hard `uav` p mode too.
    #[test]
    fn upper_bound_is_above_every_method(s in small(), seed in any::<u64>()) {
        let exact = Exact { config: ExactConfig { time_limit_s: 1.0, ..ExactConfig::default() } };
        let (sol, bounds) = exact.solve_with_bounds(&s, 0).unwrap();
        let bounds = bounds.unwrap();
        prop_assert!(check(&s, &sol).is_ok());
        prop_assert!(bounds.upper >= bounds.lower && (effectiveness(&s, &sol) - bounds.lower).abs() < 1e-9);
        for method in classical_names().into_iter().filter(|m| *m != "exact") {
            for name in [method.to_string(), format!("{method}+polish")] {
                let other = by_name(&name, &SolverOptions::default()).unwrap().solve(&s, seed).unwrap();
                prop_assert!(effectiveness(&s, &other) <= bounds.upper + 1e-9, "{} beats UB", name);
            }
        }
    }

    /// From any start, under both distance models and every p mode.
    #[test]
    fn vlsn_never_lowers_e_and_stays_feasible(s in small(), seed in any::<u64>()) {
        for method in ["rsa", "greedy", "ga"] {
            let start = by_name(method, &SolverOptions::default()).unwrap().solve(&s, seed).unwrap();
            let found = vlsn::search(&s, &start, Duration::from_secs(5), seed);
            prop_assert!(check(&s, &found).is_ok(), "{:?}", check(&s, &found));
            prop_assert!(effectiveness(&s, &found) >= effectiveness(&s, &start) - 1e-12);
        }
    }

    #[test]
    fn polish_never_lowers_e_and_stays_feasible(s in small(), seed in any::<u64>()) {
        for method in ["rsa", "greedy", "ga"] {
            let start = by_name(method, &SolverOptions::default()).unwrap().solve(&s, seed).unwrap();
            let polished = polish(&s, &start, Duration::from_secs(5));
            prop_assert!(check(&s, &polished).is_ok());
            prop_assert!(effectiveness(&s, &polished) >= effectiveness(&s, &start) - 1e-12);
        }
    }
}

/// The search is a heuristic: it must find the optimum on most tiny instances, not all.
#[test]
fn vlsn_reaches_the_brute_force_optimum_in_most_cases() {
    let (mut hits, cases) = (0, 60);
    for seed in 0..cases {
        let s = generate(
            &GeneratorConfig {
                n_uavs: 2 + seed as usize % 3,
                formation: Formation::Uniform {
                    count: 2 + seed as usize % 3,
                },
                time_limit_h: 0.04 + 0.01 * (seed % 8) as f64,
                distance_model: model(seed % 2 == 1),
                p_mode: [PMode::Pair, PMode::Uav, PMode::Constant][seed as usize % 3],
                ..GeneratorConfig::default()
            },
            seed,
        );
        let found = by_name("vlsn", &SolverOptions::default())
            .unwrap()
            .solve(&s, seed)
            .unwrap();
        assert!(check(&s, &found).is_ok());
        let truth = brute_force(&s);
        let e = effectiveness(&s, &found);
        assert!(e <= truth + 1e-9, "vlsn {e} above the optimum {truth}");
        hits += usize::from(e >= truth - 1e-9 * truth.max(1.0));
    }
    assert!(
        hits * 10 >= cases as usize * 9,
        "optimal on {hits} of {cases}"
    );
}

/// Two targets on a line: only the order near-then-far fits the budget.
#[test]
fn order_sensitive_case() {
    let s = Scenario::new(
        "order",
        0.2,
        DistanceModel::Sequential,
        vec![Uav {
            kind: "t".into(),
            x: 0.0,
            y: 0.0,
            speed_kmh: 100.0,
            attacks: 2,
            range_km: 1.0,
            cost: 1.0,
        }],
        vec![
            Target {
                x: 20.0,
                y: 0.0,
                value: 10.0,
            },
            Target {
                x: 10.0,
                y: 0.0,
                value: 10.0,
            },
        ],
        vec![vec![0.5, 0.5]],
    )
    .unwrap();
    // Near (1) then far (0): 9 + 10 = 19 km <= 20; far then near: 19 + 8 = 27 km.
    assert!(check(&s, &Solution::new(vec![vec![0, 1]])).is_err());
    let (sol, bounds) = Exact::default().solve_with_bounds(&s, 0).unwrap();
    assert_eq!(sol.plans, vec![vec![1, 0]]);
    assert!((bounds.unwrap().lower - 10.0).abs() < 1e-9);
    // The local search reorders too: from the near target alone it adds the far one.
    let polished = polish(&s, &Solution::new(vec![vec![0]]), Duration::from_secs(1));
    assert!(
        (effectiveness(&s, &polished) - 10.0).abs() < 1e-9,
        "{polished:?}"
    );
}

#[test]
fn exact_matches_the_independent_optima() {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/examples");
    for (stem, optimum) in [
        ("10x3-s101", 118.5692),
        ("10x3-s104-from-start", 116.4636),
        ("20x6-s102", 288.4947),
        ("50x10-s103", 569.3593),
    ] {
        let s = read_instance(dir.join(format!("{stem}.json"))).unwrap();
        let (sol, bounds) = Exact::default().solve_with_bounds(&s, 0).unwrap();
        let b = bounds.unwrap();
        assert_eq!(b.status, ProofStatus::Optimal, "{stem}: {b:?}");
        assert!(
            (effectiveness(&s, &sol) - optimum).abs() < 1e-3,
            "{stem}: {b:?}"
        );
        assert!(b.gap <= 1e-6);
    }
}

/// Found by `exact_equals_brute_force_on_tiny_instances`: one UAV, one attack, a budget of
/// 12 km. The solve once ran to its time limit here instead of proving the optimum.
#[test]
fn one_attack_tight_budget_is_proven_fast() {
    let t = |x: f64, y: f64, value: f64| Target { x, y, value };
    let s = Scenario::new(
        "one-attack",
        0.03,
        DistanceModel::Sequential,
        vec![Uav {
            kind: "I".into(),
            x: -8.890187551798881,
            y: 7.786380781353853,
            speed_kmh: 400.0,
            attacks: 1,
            range_km: 15.0,
            cost: 1.0,
        }],
        vec![
            t(1.7778235355106198, 22.56396716570788, 50.0),
            t(11.068194737109389, 18.472602919676145, 50.0),
            t(6.092901075794551, 13.693930942043574, 100.0),
        ],
        vec![vec![
            0.22679133840200374,
            0.1260280558448063,
            0.18205974844223016,
        ]],
    )
    .unwrap();
    let exact = Exact {
        config: ExactConfig {
            time_limit_s: 5.0,
            ..ExactConfig::default()
        },
    };
    let (sol, bounds) = exact.solve_with_bounds(&s, 0).unwrap();
    let bounds = bounds.unwrap();
    assert_eq!(bounds.status, ProofStatus::Optimal, "{bounds:?}");
    assert!((effectiveness(&s, &sol) - brute_force(&s)).abs() < 1e-9);
}

/// One UAV, two attacks, two targets 25 km out on opposite sides (15 km range, 12 km of
/// flight): it can hit either target twice but not both, so its plans are patterns with a
/// repeat, and the union-bound row of the target it takes holds with equality.
#[test]
fn repeated_attacks_of_a_pattern_keep_the_bound_valid() {
    let t = |x: f64, value: f64| Target { x, y: 0.0, value };
    let s = Scenario::new(
        "repeats",
        0.03,
        DistanceModel::Sequential,
        vec![Uav {
            kind: "I".into(),
            x: 0.0,
            y: 0.0,
            speed_kmh: 400.0,
            attacks: 2,
            range_km: 15.0,
            cost: 1.0,
        }],
        vec![t(25.0, 100.0), t(-25.0, 60.0)],
        vec![vec![0.6, 0.9]],
    )
    .unwrap();
    let (sol, bounds) = Exact::default().solve_with_bounds(&s, 0).unwrap();
    let b = bounds.unwrap();
    // 100 (1 - 0.4^2) = 84 beats 60 (1 - 0.1^2) = 59.4, and one attack on each is out of reach.
    assert_eq!(sol.plans, vec![vec![0, 0]]);
    assert!((effectiveness(&s, &sol) - 84.0).abs() < 1e-9);
    assert_eq!(b.status, ProofStatus::Optimal);
    assert!(b.upper >= 84.0 - 1e-9, "{b:?}");
}
