//! A start for the neighbourhood search from the Lagrangian bound: on instances whose UAVs
//! are counts with no flight budget to keep (the WTA case: UAVs that never move), a
//! solution over the attack sets the bound's column generation found ([`super::restricted`]).
//!
//! Under `from-start` the budget rows make the restricted master a multi-knapsack problem,
//! on which HiGHS's root heuristics ran for minutes on swarms of 60 UAVs with equal
//! probabilities (the solvers' property test); the search alone is within 0.01% of the
//! bound there (`large.toml`), so those instances keep greedy's start.

use std::time::Instant;

use uav_model::{Scenario, Solution, effectiveness};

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

/// A start for `s` (whose rows are `rows`) from the column generation, which starts from
/// the prices of `from` and stops by `bound_until`: the master LP's primal made integral
/// ([`super::restricted::rounded`], a fraction of a second at 500x1000), or the whole
/// restricted master's best solution where HiGHS finds a better one by `until` (it does on
/// instances up to about 400x800, and not in time beyond); `None` where no bound was found.
pub(crate) fn lagrangian_start(
    s: &Scenario,
    rows: StartRows,
    from: &Solution,
    bound_until: Instant,
    until: Instant,
) -> Option<Solution> {
    let bound = lagrange::bound(s, rows.0, from, bound_until)?;
    let rounded = bound.rounded(s, until);
    let e = effectiveness(s, &rounded);
    let whole = bound.best_integer(s, until);
    Some(whole.filter(|w| effectiveness(s, w) > e).unwrap_or(rounded))
}
