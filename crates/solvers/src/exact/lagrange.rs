//! A Lagrangian bound for instances where every UAV is integer counts (the WTA case, the
//! `from-start` model, UAVs that never move): the UAVs' attack and budget rows are priced
//! instead of kept, and the problem falls apart into one small problem per target
//! ([`super::pricing`]). Any prices give a lower bound on the surviving value,
//! sum_j min_x (v_j prod (1 - p_ij)^x_ij + sum_i price_ij x_ij) - sum_i (lambda_i a_i + beta_i room_i),
//! with price_ij = lambda_i + beta_i d_ij; the best prices are found by column generation:
//! a master LP over each target's attack sets (at most one set per target in all, each UAV
//! within its rows) gives the prices, each target's cheapest set at them enters the master,
//! until none improves it. The prices are smoothed toward the best found so far (Wentges):
//! the master's own prices jump between degenerate vertices.
//!
//! The bound is the convex hull of each target's own integer choices, where the MILP's LP
//! lets a UAV spread fractional attacks: on `random:500:3:1` (`wta_search`), the MILP's
//! bound stopped 11.7% below the best known surviving value (10.9535) after 1800 s, where
//! this one, 10.8197, is 1.2% below it (2222d1e, 600 s).

use std::time::Instant;

use highs::Model;
use uav_model::{Scenario, Solution, effectiveness};

use super::highs_calls::fix_to_zero;
use super::master::{Master, TargetSet, UavRows, price_at, units};
use super::patterns::UavPart;
use super::pricing::{Unit, cheapest_set};
use super::restricted::{MAX_NODES, best_integer, rounded};
use super::survival::log_survival_of;

/// The nodes each search of [`LagrangeBound::rules_out`] may visit (past them the attack
/// stays in).
const FIXING_NODES: usize = 10_000;

/// The weight of the best prices so far in the prices each round's sets are found at.
const SMOOTHING: f64 = 0.8;

/// The bound and what it took.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct LagrangeBound {
    /// No feasible solution leaves less surviving value.
    pub surviving: f64,
    pub rounds: usize,
    /// Attack sets the master LP held at the end.
    pub columns: usize,
    /// Whether the master LP and the bound met (else the deadline stopped it).
    pub converged: bool,
    /// The prices of the bound, per UAV (attack, budget km), and each target's least value
    /// at them: what fixes attacks no better solution takes ([`LagrangeBound::rules_out`]).
    pub prices: Vec<(f64, f64)>,
    pub least: Vec<f64>,
    /// The attack sets the column generation found, with their targets and their weights
    /// in the master LP's last solve.
    sets: Vec<(TargetSet, f64)>,
    rows: Vec<UavRows>,
}

impl LagrangeBound {
    /// Whether every solution with an attack of UAV `i` on target `j` leaves more than
    /// `surviving` (so none with one beats a solution that leaves that much).
    ///
    /// With the attack forced in, target j's least value is price_ij plus the least value
    /// of the rest of the set, which faces a target worth (1 - p_ij) v_j with one attack of
    /// i fewer: at least (1 - p_ij) least_j, so the bound rises by at least
    /// price_ij - p_ij least_j. Where that does not settle it, the rest is searched.
    #[cfg(test)]
    fn rules_out(&self, s: &Scenario, i: usize, j: usize, surviving: f64) -> bool {
        self.rules_out_among(s, i, j, surviving, &self.units(s, j))
    }

    /// The best solution in which each target takes one of the sets the column generation
    /// found for it, searched for until `until` ([`restricted`](super::restricted)).
    pub fn best_integer(&self, s: &Scenario, until: Instant) -> Option<Solution> {
        let sets: Vec<&TargetSet> = self.sets.iter().map(|(set, _)| set).collect();
        best_integer(s, &self.rows, &sets, until, MAX_NODES)
    }

    /// The master LP's last primal made integral, the MIP over its free targets searched
    /// for until `until` ([`rounded`]).
    pub fn rounded(&self, s: &Scenario, until: Instant) -> Solution {
        rounded(s, &self.rows, &self.sets, until)
    }

    /// A solution over the column generation's sets, as a start for a search: the rounded
    /// primal ([`Self::rounded`], a fraction of a second at 500x1000), or the whole
    /// restricted master's best ([`Self::best_integer`]) where HiGHS finds a better one by
    /// `until` (it does on instances up to about 300x600, and not in time beyond).
    pub fn start(&self, s: &Scenario, until: Instant) -> Solution {
        let rounded = self.rounded(s, until);
        let e = effectiveness(s, &rounded);
        let whole = self.best_integer(s, until);
        whole.filter(|w| effectiveness(s, w) > e).unwrap_or(rounded)
    }

    /// Target `j`'s units at the bound's prices.
    fn units(&self, s: &Scenario, j: usize) -> Vec<Unit> {
        units(s, &self.rows, j, &self.prices)
    }

    /// [`Self::rules_out`] with target `j`'s units at the bound's prices.
    fn rules_out_among(
        &self,
        s: &Scenario,
        i: usize,
        j: usize,
        surviving: f64,
        units: &[Unit],
    ) -> bool {
        let Some(d) = self.rows[i].dist[j] else {
            return true;
        };
        let price = price_at(self.prices[i], d);
        let others = self.surviving - self.least[j];
        if others + price + (1.0 - s.p(i, j)) * self.least[j] > surviving {
            return true;
        }
        // The rise is at most about the price (target j's own least set, less an attack of
        // i where it had all of them, plus one more): where that cannot settle it, no search.
        if self.surviving + price <= surviving {
            return false;
        }
        let mut rest = units.to_vec();
        match rest.iter_mut().find(|u| u.uav == i) {
            Some(u) if u.cap > 0 => u.cap -= 1,
            _ => return false,
        }
        let v = (1.0 - s.p(i, j)) * s.targets[j].value;
        match cheapest_set(v, &mut rest, FIXING_NODES).0 {
            Some(least) => others + price + least > surviving,
            None => false,
        }
    }
}

/// Fixes at 0 in `model` (the MILP whose UAVs are `parts`) the attacks that `lagrange` shows
/// no solution better than `incumbent` takes; an error if the bound lies above the incumbent.
pub(super) fn fix_ruled_out(
    s: &Scenario,
    parts: &[UavPart],
    lagrange: &LagrangeBound,
    incumbent: &Solution,
    model: &mut Model,
) -> Result<(), String> {
    let total: f64 = s.targets.iter().map(|t| t.value).sum();
    let left = total - uav_model::effectiveness(s, incumbent);
    if lagrange.surviving > left + 1e-9 * total {
        return Err(format!(
            "the Lagrangian bound {} on the surviving value is above the {left} of a feasible \
             solution",
            lagrange.surviving
        ));
    }
    // The margin keeps every attack of the incumbent in: its own surviving value bounds
    // the ones with it.
    let ruled_out = ruled_out_columns(s, parts, lagrange, left + 1e-9 * total);
    tracing::debug!(
        surviving = lagrange.surviving,
        rounds = lagrange.rounds,
        columns = lagrange.columns,
        converged = lagrange.converged,
        ruled_out = ruled_out.len(),
        "exact: Lagrangian bound"
    );
    fix_to_zero(model, &ruled_out)
}

/// The count columns of attacks that `lagrange` shows leave more than `surviving`.
fn ruled_out_columns(
    s: &Scenario,
    parts: &[UavPart],
    lagrange: &LagrangeBound,
    surviving: f64,
) -> Vec<i32> {
    let mut out = Vec::new();
    for j in 0..s.n_targets() {
        let units = lagrange.units(s, j);
        for (i, part) in parts.iter().enumerate() {
            let UavPart::Counts { cols, .. } = part else {
                continue;
            };
            if let Some(c) =
                cols[j].filter(|_| lagrange.rules_out_among(s, i, j, surviving, &units))
            {
                out.push(c as i32);
            }
        }
    }
    out
}

/// The Lagrangian bound of `s`, whose UAVs are counts with `rows`, from the prices of
/// `start`; stopped at `deadline` (the bound at the best prices by then still holds).
pub(super) fn bound(
    s: &Scenario,
    rows: Vec<UavRows>,
    start: &Solution,
    deadline: Instant,
) -> Option<LagrangeBound> {
    let mut master = Master::new(s, &rows, start);
    let mut center = starting_prices(s, start, &rows);
    let (mut best, mut least) = master
        .price_and_add(&center, None)
        .unwrap_or((f64::NEG_INFINITY, Vec::new()));
    let mut rounds = 0;
    let converged = loop {
        if Instant::now() >= deadline {
            break false;
        }
        rounds += 1;
        let (lp, duals) = master.solve();
        if lp - best <= 1e-7 * lp.abs().max(1e-9) {
            break true;
        }
        let mut added = false;
        for weight in [SMOOTHING, 0.0] {
            let prices: Vec<(f64, f64)> = center
                .iter()
                .zip(&duals.uav)
                .map(|(c, d)| {
                    (
                        weight * c.0 + (1.0 - weight) * d.0,
                        weight * c.1 + (1.0 - weight) * d.1,
                    )
                })
                .collect();
            let (value, n) = master.price_and_add_counted(&prices, &duals);
            if let Some((value, at)) = value.filter(|v| v.0 > best) {
                best = value;
                least = at;
                center = prices;
            }
            if n > 0 {
                added = true;
                break;
            }
        }
        if !added {
            break true;
        }
    };
    let columns = master.columns();
    let sets = master.into_weighted_sets();
    if least.is_empty() {
        // No target's search finished at any prices tried: no bound.
        return None;
    }
    Some(LagrangeBound {
        surviving: best,
        rounds,
        columns,
        converged,
        prices: center,
        least,
        sets,
        rows,
    })
}

/// Each UAV's attack price: the most one more attack of it would remove from `start`, on
/// any target it reaches; budgets start unpriced.
///
/// An attack's price lies between what one more would remove and what taking one out would
/// cost. From the second (the earlier start), the column generation took 63 rounds on
/// `random:500:3:3001`, the first 20 of them with a negative bound, and from the first 39,
/// to the same bound.
fn starting_prices(s: &Scenario, start: &Solution, rows: &[UavRows]) -> Vec<(f64, f64)> {
    let survival: Vec<f64> = log_survival_of(s, start).iter().map(|l| l.exp()).collect();
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            let gain = (0..s.n_targets())
                .filter(|&j| r.dist[j].is_some())
                .map(|j| s.targets[j].value * survival[j] * s.p(i, j))
                .fold(0.0, f64::max);
            (gain, 0.0)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::master::{plain_counts_rows, uav_rows};
    use super::*;
    use crate::{Greedy, Solver};
    use proptest::prelude::*;
    use uav_model::generator::{Formation, GeneratorConfig, generate};
    use uav_model::{DistanceModel, check, effectiveness};

    /// The UAVs of a counts instance as the MILP holds them.
    fn parts_of(s: &Scenario) -> Vec<UavPart> {
        use crate::exact::patterns::{UavForm, uav_form};
        let mut next = 0;
        (0..s.n_uavs())
            .map(|i| match uav_form(s, i, usize::MAX).unwrap() {
                UavForm::Counts { reach, ordered, .. } => UavPart::Counts {
                    cols: reach
                        .iter()
                        .map(|&r| {
                            next += usize::from(r);
                            r.then(|| next - 1)
                        })
                        .collect(),
                    ordered,
                    attacks: s.uavs[i].attacks as usize,
                },
                UavForm::Patterns(_) => panic!("UAV {i} is not counts"),
            })
            .collect()
    }

    /// Every solution of a tiny instance, the best kept: per UAV each target multiset of at
    /// most its attacks, the ones that fly.
    fn best_solution(s: &Scenario) -> Solution {
        let nv = s.n_targets();
        let mut plans_of: Vec<Vec<Vec<usize>>> = Vec::new();
        for i in 0..s.n_uavs() {
            let mut plans = vec![Vec::new()];
            let mut frontier = vec![Vec::new()];
            for _ in 0..s.uavs[i].attacks {
                let mut next = Vec::new();
                for plan in &frontier {
                    let from = plan.last().copied().unwrap_or(0);
                    for j in from..nv {
                        let mut longer: Vec<usize> = plan.clone();
                        longer.push(j);
                        let mut alone = Solution::empty(s.n_uavs());
                        alone.plans[i] = longer.clone();
                        if check(s, &alone).is_ok() {
                            next.push(longer);
                        }
                    }
                }
                plans.extend(next.iter().cloned());
                frontier = next;
            }
            plans_of.push(plans);
        }
        let mut best = Solution::empty(s.n_uavs());
        let mut pick = vec![0usize; s.n_uavs()];
        loop {
            let candidate = Solution::new(
                pick.iter()
                    .enumerate()
                    .map(|(i, &k)| plans_of[i][k].clone())
                    .collect(),
            );
            if effectiveness(s, &candidate) > effectiveness(s, &best) {
                best = candidate;
            }
            let mut i = 0;
            while i < pick.len() && pick[i] + 1 == plans_of[i].len() {
                pick[i] = 0;
                i += 1;
            }
            if i == pick.len() {
                return best;
            }
            pick[i] += 1;
        }
    }

    /// Tiny instances where every UAV is counts: WTA ones and `from-start` ones.
    fn tiny_counts() -> impl Strategy<Value = Scenario> {
        prop_oneof![
            (1usize..=3, 1u32..=2, any::<u64>()).prop_map(|(w, mu, seed)| {
                use rand::SeedableRng;
                let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
                uav_model::generator::random_wta("tiny", w, mu, &mut rng)
            }),
            (1usize..=3, 1usize..=3, 0.03f64..0.12, any::<u64>()).prop_map(|(m, n, t, seed)| {
                let config = GeneratorConfig {
                    n_uavs: m,
                    formation: Formation::Uniform { count: n },
                    time_limit_h: t,
                    distance_model: DistanceModel::FromStart,
                    ..GeneratorConfig::default()
                };
                generate(&config, seed)
            }),
        ]
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        /// The bound never lies above the least surviving value, and no attack of a best
        /// solution is ruled out at that solution's surviving value.
        #[test]
        fn the_bound_and_its_fixings_keep_the_optimum(s in tiny_counts()) {
            let total: f64 = s.targets.iter().map(|t| t.value).sum();
            let best = best_solution(&s);
            let least = total - effectiveness(&s, &best);
            let parts = parts_of(&s);
            let rows = uav_rows(&s, &parts).expect("every UAV is counts");
            // The rows read from the scenario alone are the MILP's.
            prop_assert_eq!(Some(rows.clone()), plain_counts_rows(&s));
            let start = Greedy.solve(&s, 0).unwrap();
            let deadline = Instant::now() + std::time::Duration::from_secs(60);
            let b = bound(&s, rows, &start, deadline).expect("a bound");
            prop_assert!(b.converged);
            prop_assert!(b.surviving <= least + 1e-9 * total, "{} above {least}", b.surviving);
            // The restricted master's solution flies and leaves no less than the optimum.
            let found = b.best_integer(&s, deadline).expect("HiGHS solves a tiny master");
            prop_assert!(check(&s, &found).is_ok());
            prop_assert!(total - effectiveness(&s, &found) >= least - 1e-9 * total);
            // So does its rounding of the master LP's primal, whatever the LP splits.
            let rounded = b.rounded(&s, deadline);
            prop_assert!(check(&s, &rounded).is_ok());
            prop_assert!(total - effectiveness(&s, &rounded) >= least - 1e-9 * total);
            for (i, plan) in best.plans.iter().enumerate() {
                for &j in plan {
                    prop_assert!(!b.rules_out(&s, i, j, least + 1e-9 * total), "UAV {i} on {j}");
                }
            }
        }
    }
}

#[cfg(test)]
mod strength {
    use super::super::master::plain_counts_rows;
    use super::*;
    use crate::{Greedy, Solver};
    use uav_model::effectiveness;

    /// On a random WTA instance the bound lies close below the search's value, where the
    /// MILP's LP leaves most of it open, and it rules out most attacks; the best solution
    /// over its attack sets lies close above it.
    #[test]
    fn the_bound_is_close_and_rules_out_most_attacks() {
        use rand::SeedableRng;
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3000);
        let s = uav_model::generator::random_wta("strength", 20, 2, &mut rng);
        let total: f64 = s.targets.iter().map(|t| t.value).sum();
        let greedy = Greedy.solve(&s, 0).unwrap();
        let budget = std::time::Duration::from_secs(60);
        let found = crate::vlsn::search_kicks(&s, &greedy, budget, Some(2000), 0);
        let surviving = total - effectiveness(&s, &found);
        let rows = plain_counts_rows(&s).unwrap();
        let far = Instant::now() + std::time::Duration::from_secs(60);
        let b = bound(&s, rows, &greedy, far).unwrap();
        let out = (0..s.n_uavs())
            .flat_map(|i| (0..s.n_targets()).map(move |j| (i, j)))
            .filter(|&(i, j)| b.rules_out(&s, i, j, surviving))
            .count();
        let restricted = b.best_integer(&s, far).unwrap();
        let restricted = total - effectiveness(&s, &restricted);
        // Measured: 98.283 below 98.809, 732 of 800 ruled out; the restricted master's
        // solution 98.876, and its rounding the same.
        assert!(b.converged);
        assert!(
            restricted <= 1.01 * b.surviving,
            "{restricted} against {}",
            b.surviving
        );
        assert!(b.surviving <= surviving && b.surviving >= 0.99 * surviving);
        assert!(out >= 600, "{out} of 800 ruled out");
        // The master LP's primal made integral flies and lies close above the bound too.
        let rounded = b.rounded(&s, far);
        assert!(uav_model::check(&s, &rounded).is_ok());
        let rounded = total - effectiveness(&s, &rounded);
        assert!(
            rounded <= 1.01 * b.surviving,
            "{rounded} against {}",
            b.surviving
        );
    }
}
