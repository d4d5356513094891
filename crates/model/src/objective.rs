//! The objective: combat effectiveness E(S) (Eq. 5) and combat benefit B(S, U) (Eq. 24).

use crate::{Scenario, Solution};

/// E(S) = sum_j v_j (1 - prod_i (1 - p_ij)^m_ij), m_ij the times target j is in plans[i].
///
/// Target indices out of range are ignored here; [`crate::check`] reports them.
pub fn effectiveness(scenario: &Scenario, solution: &Solution) -> f64 {
    let mut survival = vec![1.0_f64; scenario.n_targets()];
    for (i, plan) in solution.plans.iter().enumerate().take(scenario.n_uavs()) {
        let p = scenario.p_row(i);
        for &j in plan {
            if let Some(s) = survival.get_mut(j) {
                *s *= 1.0 - p[j];
            }
        }
    }
    scenario
        .targets
        .iter()
        .zip(&survival)
        .map(|(t, s)| t.value * (1.0 - s))
        .sum()
}

/// C(U): the unit costs of the whole fielded swarm.
pub fn swarm_cost(scenario: &Scenario) -> f64 {
    scenario.uavs.iter().map(|u| u.cost).sum()
}

/// B(S, U) = E(S | U) - C(U).
pub fn benefit(scenario: &Scenario, solution: &Solution) -> f64 {
    effectiveness(scenario, solution) - swarm_cost(scenario)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DistanceModel;
    use crate::scenario::tests::two_by_two;

    #[test]
    fn hand_computed_effectiveness() {
        let s = two_by_two(DistanceModel::Sequential);
        // A: 10 (1 - 0.5) = 5; B: 20 (1 - 0.8 * 0.5) = 12.
        let sol = Solution::new(vec![vec![0, 1], vec![1]]);
        assert!((effectiveness(&s, &sol) - 17.0).abs() < 1e-12);
        assert!((benefit(&s, &sol) - 15.0).abs() < 1e-12);
        assert_eq!(effectiveness(&s, &Solution::empty(2)), 0.0);
        // Two attacks of UAV 0 on A: 10 (1 - 0.25) = 7.5.
        let twice = Solution::new(vec![vec![0, 0], vec![]]);
        assert!((effectiveness(&s, &twice) - 7.5).abs() < 1e-12);
    }
}
