//! The restricted master as a MIP: the best solution in which each target takes one of the
//! attack sets the Lagrangian bound's column generation found for it ([`super::lagrange`]),
//! each UAV within its rows. It is a heuristic (a better solution may take a set the column
//! generation never priced in), and where the bound is close, a close one: on random
//! instances with mu = 3 (`random:300:3:3001`, `random:500:3:3001`) it ended 0.16% and
//! 0.06% above the bound after 2-4 s of HiGHS, where 10 s of the neighbourhood search from
//! greedy end 1.9% and 1.3% above it. The exact solver improves its incumbent with it.
//!
//! The search's start ([`rounded`]) solves it over a fraction of the targets only: those
//! the master LP's last primal splits, and those whose whole set shares a UAV with them.

use std::time::Instant;

use highs::{ColProblem, HighsModelStatus, Row, Sense};
use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution};

use crate::greedy_episode;

use super::master::{TargetSet, UavRows, set_cost, set_factors};

/// The branch-and-bound nodes HiGHS may spend on the whole restricted master.
pub(super) const MAX_NODES: i32 = 100;

/// The best solution over `sets` found by HiGHS until `until` and within `max_nodes`
/// branch-and-bound nodes (`None` where it found none by then, or the time is already
/// spent).
pub(super) fn best_integer(
    s: &Scenario,
    rows: &[UavRows],
    sets: &[&TargetSet],
    until: Instant,
    max_nodes: i32,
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
    model.set_option("mip_max_nodes", max_nodes);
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

/// How far from 0 or 1 a weight in the master LP's primal still counts as 0 or 1.
const WHOLE: f64 = 1e-6;

/// How many times [`rounded`] frees the targets whose whole set shares a UAV with a free
/// target's set. On `random:300:3:3001` once left 12.5872 (bound 12.1528), twice 12.1935;
/// on `random:500:3:3001` 11.4440 and 11.4346 (bound 11.4062), with 347 and 441 of 1000
/// targets free.
const RINGS: usize = 2;

/// The master LP's last primal made integral, as a start for the search. A target the LP
/// gives one set whole keeps it, unless the set shares a UAV with a set of a target the LP
/// splits ([`RINGS`] deep); those targets and the split ones, the free ones, then get the
/// best of their sets that fits the attacks left ([`best_integer`] over them alone, until
/// `until`); the attacks still left go by greedy marginal return.
///
/// Where the LP is nearly integral this is a fraction of the restricted master: on
/// `random:500:3:3001` the start leaves 11.4346 in about 1 s, where HiGHS took about 7 s
/// over all targets to reach 11.4130 (bound 11.4062). Keeping every whole set and solving
/// only the split targets was far worse there (12.41): their sets alone cannot be
/// recombined.
pub(super) fn rounded(
    s: &Scenario,
    rows: &[UavRows],
    sets: &[(TargetSet, f64)],
    until: Instant,
) -> Solution {
    let whole = |w: f64| w > 1.0 - WHOLE;
    let mut kept = vec![false; s.n_targets()];
    for ((j, _), w) in sets {
        kept[*j] |= whole(*w);
    }
    // [`RINGS`] times: the targets whose whole set shares a UAV with a free target's set
    // are freed (the split targets are free from the start).
    let mut shared = vec![false; s.n_uavs()];
    for _ in 0..RINGS {
        for ((j, set), w) in sets {
            if !kept[*j] && *w > WHOLE {
                for &(i, _) in set {
                    shared[i] = true;
                }
            }
        }
        for ((j, set), w) in sets {
            if whole(*w) && set.iter().any(|&(i, _)| shared[i]) {
                kept[*j] = false;
            }
        }
    }
    // What the kept sets leave of each UAV's rows: attacks and, under `from-start`, flight.
    let flight = |i: usize, j: usize, n: u32| rows[i].dist[j].unwrap_or(0.0) * f64::from(n);
    let mut left: Vec<UavRows> = rows.to_vec();
    let mut plans = vec![Vec::new(); s.n_uavs()];
    for ((j, set), w) in sets {
        if kept[*j] && whole(*w) {
            for &(i, n) in set {
                left[i].attacks -= f64::from(n);
                if let Some(room) = &mut left[i].room {
                    *room -= flight(i, *j, n);
                }
                plans[i].extend(std::iter::repeat_n(*j, n as usize));
            }
        }
    }
    let fits = |(j, set): &TargetSet| {
        set.iter().all(|&(i, n)| {
            f64::from(n) <= left[i].attacks
                && left[i].room.is_none_or(|room| flight(i, *j, n) <= room)
        })
    };
    let free: Vec<&TargetSet> = sets
        .iter()
        .map(|(set, _)| set)
        .filter(|set| !kept[set.0] && fits(set))
        .collect();
    if let Some(rest) = best_integer(s, &left, &free, until, i32::MAX) {
        for (plan, more) in plans.iter_mut().zip(rest.plans) {
            plan.extend(more);
        }
    }
    let mut env = Env::new(s);
    for (uav, plan) in plans.iter().enumerate() {
        for &target in plan {
            env.step(Pair { uav, target })
                .expect("the kept sets and the best over the rest fit the UAVs' rows");
        }
    }
    greedy_episode(&mut env);
    env.solution()
}
