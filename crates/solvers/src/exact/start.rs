//! A start for the neighbourhood search from the Lagrangian bound: on instances whose UAVs
//! are counts with no flight budget to keep (the WTA case: UAVs that never move), a
//! solution over the attack sets the bound's column generation found ([`super::restricted`]).
//!
//! Under `from-start` the budget rows make the restricted master a multi-knapsack problem,
//! on which HiGHS's root heuristics ran for minutes on swarms of 60 UAVs with equal
//! probabilities (the solvers' property test); the search alone is within 0.01% of the
//! bound there (`large.toml`), so those instances keep greedy's start.

use std::time::Instant;

use uav_model::{Scenario, Solution};

use super::lagrange;
use super::master::{UavRows, plain_counts_rows};

/// What a Lagrangian start needs of an instance: its UAVs' rows, where every UAV is counts
/// with no budget row ([`start_rows`]).
pub(crate) struct StartRows(Vec<UavRows>);

/// The rows of a Lagrangian start for `s`, `None` where `s` has none (some UAV moves with
/// a flight budget to keep).
pub(crate) fn start_rows(s: &Scenario) -> Option<StartRows> {
    plain_counts_rows(s)
        .filter(|rows| rows.iter().all(|r| r.room.is_none()))
        .map(StartRows)
}

/// A start for `s` (whose rows are `rows`) over the sets of the column generation, which
/// starts from the prices of `from` and stops by `bound_until`, its MIPs by `until`
/// ([`lagrange::LagrangeBound::start`]); `None` where no bound was found.
pub(crate) fn lagrangian_start(
    s: &Scenario,
    rows: StartRows,
    from: &Solution,
    bound_until: Instant,
    until: Instant,
) -> Option<Solution> {
    Some(lagrange::bound(s, rows.0, from, bound_until)?.start(s, until))
}
