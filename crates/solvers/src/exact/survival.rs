//! A target's chance of surviving, in logs: what one attack leaves, and what a solution
//! leaves of each target.

use uav_model::{Scenario, Solution};

/// ln(1 - p), kept finite for p = 1 (a survival of 1e-15 is zero to every digit of E).
pub(super) fn log_miss(p: f64) -> f64 {
    (1.0 - p).max(1e-15).ln()
}

/// Each target's log-survival L_j under `solution`.
pub(super) fn log_survival_of(s: &Scenario, solution: &Solution) -> Vec<f64> {
    let mut ls = vec![0.0; s.n_targets()];
    for (i, plan) in solution.plans.iter().enumerate() {
        for &j in plan {
            ls[j] += log_miss(s.p(i, j));
        }
    }
    ls
}
