//! Feasibility of a solution: which constraint (6)-(9) it breaks, and where.

use crate::geometry::{after_leg, leg};
use crate::{BUDGET_TOLERANCE_KM, Scenario, Solution};

/// The flight of a feasible solution: the distance each UAV flies, km.
#[derive(Debug, Clone, PartialEq)]
pub struct Flight {
    pub distance_km: Vec<f64>,
}

/// The first rule a solution breaks.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Violation {
    #[error("the solution has {plans} plans but the scenario has {uavs} UAVs")]
    PlanCount { plans: usize, uavs: usize },
    #[error(
        "plans[{uav}][{position}]: target {target} does not exist (the scenario has {targets} targets)"
    )]
    UnknownTarget {
        uav: usize,
        position: usize,
        target: usize,
        targets: usize,
    },
    #[error("plans[{uav}]: {planned} tasks but UAV {uav} carries {attacks} attacks (constraint 6)")]
    Attacks {
        uav: usize,
        planned: usize,
        attacks: u32,
    },
    #[error(
        "plans[{uav}][{position}]: UAV {uav} would have flown {distance_km:.6} km by this task, over its budget of {budget_km:.6} km (constraints 7-9)"
    )]
    FlightBudget {
        uav: usize,
        position: usize,
        distance_km: f64,
        budget_km: f64,
    },
}

/// The distance each UAV flies along its plan under the scenario's distance model.
///
/// Out-of-range target indices make this return `Err` with the same message as [`check`].
pub fn flight_distances(scenario: &Scenario, solution: &Solution) -> Result<Vec<f64>, Violation> {
    structure(scenario, solution)?;
    Ok((0..scenario.n_uavs())
        .map(|i| {
            plan_legs(scenario, i, &solution.plans[i])
                .last()
                .unwrap_or(0.0)
        })
        .collect())
}

/// Checks constraints (6)-(9) and the plan structure; on success, the flown distances.
pub fn check(scenario: &Scenario, solution: &Solution) -> Result<Flight, Violation> {
    structure(scenario, solution)?;
    let mut distance_km = Vec::with_capacity(scenario.n_uavs());
    for (i, plan) in solution.plans.iter().enumerate() {
        let uav = &scenario.uavs[i];
        if plan.len() > uav.attacks as usize {
            return Err(Violation::Attacks {
                uav: i,
                planned: plan.len(),
                attacks: uav.attacks,
            });
        }
        let budget_km = scenario.budget_km(i);
        let mut total = 0.0;
        for (position, flown) in plan_legs(scenario, i, plan).enumerate() {
            total = flown;
            if flown > budget_km + BUDGET_TOLERANCE_KM {
                return Err(Violation::FlightBudget {
                    uav: i,
                    position,
                    distance_km: flown,
                    budget_km,
                });
            }
        }
        distance_km.push(total);
    }
    Ok(Flight { distance_km })
}

/// Does UAV `i` fly `plan`, in this order, within its attacks and flight budget? The targets
/// must exist (see [`check`] for a full diagnosis).
pub fn plan_fits(scenario: &Scenario, i: usize, plan: &[usize]) -> bool {
    let room = scenario.budget_km(i) + BUDGET_TOLERANCE_KM;
    plan.len() <= scenario.uavs[i].attacks as usize
        && plan_legs(scenario, i, plan).all(|flown| flown <= room)
}

fn structure(scenario: &Scenario, solution: &Solution) -> Result<(), Violation> {
    if solution.plans.len() != scenario.n_uavs() {
        return Err(Violation::PlanCount {
            plans: solution.plans.len(),
            uavs: scenario.n_uavs(),
        });
    }
    for (uav, plan) in solution.plans.iter().enumerate() {
        if let Some((position, &target)) = plan
            .iter()
            .enumerate()
            .find(|&(_, &t)| t >= scenario.n_targets())
        {
            return Err(Violation::UnknownTarget {
                uav,
                position,
                target,
                targets: scenario.n_targets(),
            });
        }
    }
    Ok(())
}

/// The cumulative distance flown after each task of UAV `i`'s plan.
fn plan_legs<'a>(
    scenario: &'a Scenario,
    i: usize,
    plan: &'a [usize],
) -> impl Iterator<Item = f64> + 'a {
    let uav = &scenario.uavs[i];
    let start = [uav.x, uav.y];
    let mut pos = start;
    let mut flown = 0.0;
    plan.iter().map(move |&j| {
        let t = &scenario.targets[j];
        let (d, end) = leg(pos, [t.x, t.y], uav.range_km);
        pos = after_leg(scenario.distance_model, start, end);
        flown += d;
        flown
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DistanceModel;
    use crate::scenario::tests::two_by_two;

    fn plans() -> Solution {
        Solution::new(vec![vec![0, 1], vec![1]])
    }

    #[test]
    fn hand_computed_sequential_distances() {
        let s = two_by_two(DistanceModel::Sequential);
        // UAV 0: 10 - 1 = 9 km to A, ending at (9, 0); then |(9,0)-(10,10)| - 1 = sqrt(101) - 1.
        // UAV 1: 10 - 2 = 8 km to B.
        let d = check(&s, &plans()).unwrap().distance_km;
        assert!((d[0] - (9.0 + 101f64.sqrt() - 1.0)).abs() < 1e-12);
        assert!((d[1] - 8.0).abs() < 1e-12);
    }

    #[test]
    fn hand_computed_from_start_distances() {
        let s = two_by_two(DistanceModel::FromStart);
        // UAV 0: 9 km to A, then |(0,0)-(10,10)| - 1 = sqrt(200) - 1 km to B, from the start.
        let d = flight_distances(&s, &plans()).unwrap();
        assert!((d[0] - (9.0 + 200f64.sqrt() - 1.0)).abs() < 1e-12);
        assert!((d[1] - 8.0).abs() < 1e-12);
    }

    #[test]
    fn names_each_broken_rule() {
        let s = two_by_two(DistanceModel::Sequential);
        assert!(matches!(
            check(&s, &Solution::new(vec![vec![]])),
            Err(Violation::PlanCount { plans: 1, uavs: 2 })
        ));
        assert!(matches!(
            check(&s, &Solution::new(vec![vec![0, 2], vec![]])),
            Err(Violation::UnknownTarget {
                uav: 0,
                position: 1,
                target: 2,
                ..
            })
        ));
        assert!(matches!(
            check(&s, &Solution::new(vec![vec![], vec![1, 1]])),
            Err(Violation::Attacks {
                uav: 1,
                planned: 2,
                ..
            })
        ));
        let mut tight = s.clone();
        tight.time_limit_h = 0.15; // 15 km: A (9 km) fits, A then B (18.05 km) does not.
        assert!(check(&tight, &Solution::new(vec![vec![0], vec![1]])).is_ok());
        assert!(matches!(
            check(&tight, &plans()),
            Err(Violation::FlightBudget {
                uav: 0,
                position: 1,
                ..
            })
        ));
    }
}
