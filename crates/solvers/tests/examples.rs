//! The solvers against instances and solutions from an independent implementation
//! (`tests/data/examples`, copied from the project's shared examples).

use std::path::PathBuf;

use uav_model::io::{read_instance, read_solution};
use uav_model::{check, effectiveness};
use uav_solvers::{Greedy, Solver, SolverOptions, by_name, classical_names};

fn examples() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../tests/data/examples")
}

const STEMS: [(&str, f64, f64); 4] = [
    ("10x3-s101", 116.8543, 118.5692),
    ("10x3-s104-from-start", 115.4836, 116.4636),
    ("20x6-s102", 285.4838, 288.4947),
    ("50x10-s103", 568.2730, 569.3593),
];

#[test]
fn greedy_reproduces_the_independent_greedy() {
    for (stem, greedy_e, _) in STEMS {
        let s = read_instance(examples().join(format!("{stem}.json"))).unwrap();
        let theirs = read_solution(examples().join(format!("{stem}.greedy.json")), &s).unwrap();
        let ours = Greedy.solve(&s, 0).unwrap();
        assert_eq!(ours.plans, theirs.plans, "{stem}");
        assert!((effectiveness(&s, &ours) - greedy_e).abs() < 1e-4, "{stem}");
    }
}

#[test]
fn independent_optima_are_feasible_and_bound_every_method() {
    for (stem, _, optimum) in STEMS {
        let s = read_instance(examples().join(format!("{stem}.json"))).unwrap();
        let exact = read_solution(examples().join(format!("{stem}.exact.json")), &s).unwrap();
        check(&s, &exact.solution()).unwrap();
        assert!(
            (effectiveness(&s, &exact.solution()) - optimum).abs() < 1e-4,
            "{stem}"
        );
        assert!((exact.effectiveness - optimum).abs() < 1e-4);
        for method in classical_names() {
            let sol = by_name(method, &SolverOptions::default())
                .unwrap()
                .solve(&s, 1)
                .unwrap();
            check(&s, &sol).unwrap();
            let e = effectiveness(&s, &sol);
            assert!(
                e <= optimum + 1e-3,
                "{method} on {stem}: {e} above the optimum {optimum}"
            );
        }
    }
}
