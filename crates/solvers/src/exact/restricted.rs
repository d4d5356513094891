//! The restricted master as a MIP: the best solution in which each target takes one of the
//! attack sets the Lagrangian bound's column generation found for it ([`super::lagrange`]),
//! each UAV within its rows. It is a heuristic (a better solution may take a set the column
//! generation never priced in), and where the bound is close, a close one: on random
//! instances with mu = 3 (`random:300:3:3001`, `random:500:3:3001`) it ended 0.16% and
//! 0.06% above the bound after 2-4 s of HiGHS, where 10 s of the neighbourhood search from
//! greedy end 1.9% and 1.3% above it.

use std::time::Instant;

use highs::{ColProblem, HighsModelStatus, Row, Sense};
use uav_model::{Scenario, Solution};

use super::master::{UavRows, set_cost, set_factors};

/// The branch-and-bound nodes HiGHS may spend on the restricted master.
const MAX_NODES: i32 = 100;

/// A target and one of its attack sets, as (UAV, count).
pub(super) type TargetSet = (usize, Vec<(usize, u32)>);

/// The best solution over `sets` found by HiGHS until `until` (`None` where it found none
/// by then, or the time is already spent).
pub(super) fn best_integer(
    s: &Scenario,
    rows: &[UavRows],
    sets: &[TargetSet],
    until: Instant,
) -> Option<Solution> {
    let seconds = until
        .saturating_duration_since(Instant::now())
        .as_secs_f64();
    if seconds <= 0.0 {
        return None;
    }
    if sets.iter().all(|(_, set)| set.is_empty()) {
        return Some(Solution::empty(s.n_uavs()));
    }
    let mut pb = ColProblem::default();
    let targets: Vec<Row> = (0..s.n_targets()).map(|_| pb.add_row(..=1.0)).collect();
    let attacks: Vec<Row> = rows.iter().map(|r| pb.add_row(..=r.attacks)).collect();
    let budgets: Vec<Option<Row>> = rows
        .iter()
        .map(|r| r.room.map(|room| pb.add_row(..=room)))
        .collect();
    // A set's column costs what it removes from its target's value (the empty set is no
    // column): the same optimum as its surviving value, with every column at 0 feasible.
    for (j, set) in sets.iter().filter(|(_, set)| !set.is_empty()) {
        let factors = set_factors(rows, (*j, set), targets[*j], |i| attacks[i], |i| budgets[i]);
        let removed = s.targets[*j].value - set_cost(s, *j, set);
        pb.add_integer_column(-removed, 0.0..=1.0, factors);
    }
    let mut model = pb.optimise(Sense::Minimise);
    model.make_quiet();
    model.set_option("time_limit", seconds);
    model.set_option("random_seed", 0);
    // A heuristic's effort, bounded whatever the time left: on the random 500x1000
    // instances HiGHS finds its best solution at the root, in its sub-MIPs.
    model.set_option("mip_max_nodes", MAX_NODES);
    let solved = model.try_solve().ok()?;
    if !matches!(
        solved.status(),
        HighsModelStatus::Optimal | HighsModelStatus::ReachedTimeLimit
    ) {
        return None;
    }
    let taken = solved.get_solution().columns().to_vec();
    let nonempty = || sets.iter().filter(|(_, set)| !set.is_empty());
    if taken.len() != nonempty().count() {
        return None;
    }
    let mut plans = vec![Vec::new(); s.n_uavs()];
    for ((j, set), x) in nonempty().zip(&taken) {
        if *x > 0.5 {
            for &(i, n) in set {
                plans[i].extend(std::iter::repeat_n(*j, n as usize));
            }
        }
    }
    let solution = Solution::new(plans);
    uav_model::check(s, &solution).is_ok().then_some(solution)
}
