//! The exact solver: proven optima (or, past a time limit, the best solution and an upper
//! bound) by a MILP over per-UAV task patterns with tangent cuts, solved by HiGHS.
//!
//! **Formulation.** For each UAV, its *patterns*: the task multisets it can fly (size at most
//! a_i, feasible if some order of its tasks fits the flight budget). They are enumerated by
//! a depth-first search over task sequences, pruned at the budget (a sequence's prefixes are
//! flown first, so every feasible sequence is reached), then reduced to the multisets that no
//! single extra task keeps feasible: E never falls when a task is added, so any feasible
//! multiset is beaten by a superset on that list. Subsets are never assumed feasible: under
//! the `sequential` model dropping a task can make a set infeasible. UAVs that never move
//! (every target within range of the start) and every UAV under `from-start` (where the
//! budget is a knapsack over the counts) instead get integer counts x_ij, with
//! sum_j x_ij <= a_i and, for `from-start`, sum_j d_ij x_ij <= budget.
//!
//! One binary y_ik per (UAV, pattern), sum_k y_ik <= 1; for each target
//! L_j = sum m_ijk ln(1 - p_ij) y_ik + sum ln(1 - p_ij) x_ij <= 0; maximize sum_j v_j z_j with
//! z_j below tangents of the concave 1 - e^L, at first those of a fixed grid
//! ([`initial_tangents`]), and below the union bound z_j <= sum q_ijk y_ik + sum p_ij x_ij
//! (q_ijk = 1 - (1 - p_ij)^m_ijk, the chance a pattern's attacks destroy j) on the targets
//! where it is exact at the starting incumbent ([`union_exact_at`]). The MILP's dual bound is
//! an upper bound UB on the optimum; the true E of its assignment a lower bound LB. Tangents
//! are added at each MILP solution's L_j and the MILP re-solved (from the incumbent) until
//! (UB - LB) / LB <= `rel_gap` or the time limit. A solve that runs past a tenth of the limit
//! ([`SOLVE_SHARE`]) is stopped and its incumbent's tangents added; from then on each solve
//! aims only at a tenth of the outer gap ([`GAP_SHARE`]) while it finds cuts, and at the
//! final gap once one finds none. The greedy solution, improved by the
//! neighbourhood search of [`crate::vlsn`], warm-starts it and adds a tangent of each target
//! at its own L_j to the grid's.
//!
//! Where every UAV is counts (the WTA case, `from-start`, UAVs that never move), a
//! Lagrangian bound comes first ([`lagrange`]): the UAVs' rows priced, one small exact search
//! per target, the prices found by column generation. It is the convex hull of each
//! target's integer choices, far above the MILP's LP where every target takes several
//! attacks; the warm-start search stops once it meets it, and it rules out, before the first
//! solve, every attack that no solution better than the incumbent can take (fixed at 0). On
//! random WTA instances (`wta_search`, 600 s, at 9cd43de beside a CI build): `random:500:1:1`
//! proved in 3.1 s instead of 231 s, `random:100:2:1` in 12.0 s instead of about 130 s,
//! `random:100:3:1` in 104 s instead of 272-525 s; on the public ones,
//! `results/wta/20261224-*`.
//!
//! Why the union bound: the tangents alone let the LP spread a UAV fractionally over many
//! targets, each share worth more than its part of a whole attack. On random WTA instances
//! (the `wta_search` example's, two solves side by side) it cut the root LP bound of
//! `random:100:1:1` from 9509 to 7671 (optimum 7669) and its proof from 56 s to 6 s, and
//! `random:100:2:1` from 249 s to 130 s. With a row on every target that one took 188 s, and
//! `random:100:3:1` ran out of 600 s where the rows kept to exact targets proved it in 525 s.
//!
//! Known limit: instances where many targets look alike to every UAV (p_mode `uav`, where a
//! UAV's p is the same on every target) leave HiGHS a near-flat search tree; at 15x10 such
//! instances end at the time limit with a gap of about 2e-4. The bound stays valid.

use std::time::{Duration, Instant};

use highs::{Col, HighsModelStatus, Model, RowProblem, Sense};
use uav_model::geometry::leg;
use uav_model::sim::Env;
use uav_model::{BUDGET_TOLERANCE_KM, Scenario, Solution, effectiveness};

use crate::{Bounds, ProofStatus, SolveError, Solver, greedy_episode};

mod highs_calls;
mod lagrange;
mod master;
mod patterns;
mod pricing;
mod restricted;
mod start;
mod survival;
mod tangents;

use highs_calls::mip_dual_bound;
use master::uav_rows;
use patterns::{UavForm, UavPart, uav_form};
pub(crate) use start::{lagrangian_start, start_rows};
use survival::{log_miss, log_survival_of};
pub use tangents::{DEFAULT_TANGENT_ERROR, tangent_error_in_range};
use tangents::{initial_tangents, new_tangent};

/// Settings of the exact solver.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ExactConfig {
    /// Wall-clock limit of the whole solve, s.
    pub time_limit_s: f64,
    /// Stop when (UB - LB) / LB is at most this (with `gap_on_surviving`, when
    /// (UB - LB) / (sum_j v_j - LB) is).
    pub rel_gap: f64,
    /// Measure the gap on the surviving value sum_j v_j - E (the WTA convention) instead of
    /// on E: where the surviving value is a small share of E, a gap of 1e-6 in E can be a
    /// percent of it.
    pub gap_on_surviving: bool,
    /// How far the starting tangents may lie above 1 - e^L, per unit of a target's value
    /// (see [`DEFAULT_TANGENT_ERROR`]): in (0, 1).
    pub tangent_error: f64,
    /// Refuse instances whose pattern enumeration visits more task sequences than this.
    pub max_sequences: usize,
}

impl Default for ExactConfig {
    fn default() -> Self {
        ExactConfig {
            time_limit_s: 60.0,
            rel_gap: 1e-6,
            gap_on_surviving: false,
            tangent_error: DEFAULT_TANGENT_ERROR,
            max_sequences: 5_000_000,
        }
    }
}

#[derive(Debug, Clone, Default)]
pub struct Exact {
    pub config: ExactConfig,
}

impl Solver for Exact {
    fn name(&self) -> String {
        "exact".into()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        Ok(self.solve_with_bounds(scenario, seed)?.0)
    }

    fn solve_with_bounds(
        &self,
        scenario: &Scenario,
        _seed: u64,
    ) -> Result<(Solution, Option<Bounds>), SolveError> {
        let (solution, bounds) = solve(scenario, &self.config).map_err(|message| SolveError {
            method: self.name(),
            message,
        })?;
        Ok((solution, Some(bounds)))
    }
}

/// The MILP's columns and what they mean.
struct Milp {
    parts: Vec<UavPart>,
    /// L_j and z_j columns.
    l: Vec<Col>,
    z: Vec<Col>,
    n_cols: usize,
    n_patterns: usize,
    /// Per target, its union bound's terms: (column, chance that column's attacks destroy it).
    hit_terms: Vec<Vec<(Col, f64)>>,
}

fn build(s: &Scenario, config: &ExactConfig) -> Result<(RowProblem, Milp), String> {
    let (nu, nv) = (s.n_uavs(), s.n_targets());
    let mut pb = RowProblem::default();
    let mut cols: Vec<Col> = Vec::new();
    let mut parts = Vec::with_capacity(nu);
    // Terms of each L_j definition: (column, coefficient).
    let mut l_terms: Vec<Vec<(Col, f64)>> = vec![Vec::new(); nv];
    let mut hit_terms: Vec<Vec<(Col, f64)>> = vec![Vec::new(); nv];
    let mut n_patterns = 0;
    for i in 0..nu {
        match uav_form(s, i, config.max_sequences)? {
            UavForm::Patterns(patterns) => {
                let first = cols.len();
                for pat in &patterns {
                    let y = pb.add_integer_column(0.0, 0.0..=1.0);
                    for &(j, m) in &pat.counts {
                        l_terms[j].push((y, m as f64 * log_miss(s.p(i, j))));
                        hit_terms[j].push((y, 1.0 - (1.0 - s.p(i, j)).powi(m as i32)));
                    }
                    cols.push(y);
                }
                if !patterns.is_empty() {
                    let row: Vec<(Col, f64)> = cols[first..].iter().map(|&c| (c, 1.0)).collect();
                    pb.add_row(..=1.0, &row);
                }
                n_patterns += patterns.len();
                parts.push(UavPart::Patterns { first, patterns });
            }
            UavForm::Counts {
                reach,
                knapsack,
                ordered,
            } => {
                let uav = &s.uavs[i];
                let start = [uav.x, uav.y];
                let room = s.budget_km(i) + BUDGET_TOLERANCE_KM;
                let mut count_cols = vec![None; nv];
                let mut attacks_row = Vec::new();
                let mut budget_row = Vec::new();
                for (j, t) in s.targets.iter().enumerate() {
                    if !reach[j] {
                        continue;
                    }
                    let x = pb.add_integer_column(0.0, 0.0..=uav.attacks as f64);
                    l_terms[j].push((x, log_miss(s.p(i, j))));
                    hit_terms[j].push((x, s.p(i, j)));
                    attacks_row.push((x, 1.0));
                    let d = leg(start, [t.x, t.y], uav.range_km).0;
                    if knapsack && d > 0.0 {
                        budget_row.push((x, d));
                    }
                    count_cols[j] = Some(cols.len());
                    cols.push(x);
                }
                if !attacks_row.is_empty() {
                    pb.add_row(..=uav.attacks as f64, &attacks_row);
                }
                if !budget_row.is_empty() {
                    pb.add_row(..=room, &budget_row);
                }
                parts.push(UavPart::Counts {
                    cols: count_cols,
                    ordered,
                    attacks: uav.attacks as usize,
                });
            }
        }
    }
    let mut l = Vec::with_capacity(nv);
    let mut z = Vec::with_capacity(nv);
    for (j, t) in s.targets.iter().enumerate() {
        let lj = pb.add_column(0.0, ..=0.0);
        let zj = pb.add_column(t.value, 0.0..=1.0);
        let mut row = vec![(lj, 1.0)];
        row.extend(l_terms[j].iter().map(|&(c, a)| (c, -a)));
        pb.add_row(0.0..=0.0, &row);
        l.push(lj);
        z.push(zj);
    }
    let n_cols = cols.len() + 2 * nv;
    Ok((
        pb,
        Milp {
            parts,
            l,
            z,
            n_cols,
            n_patterns,
            hit_terms,
        },
    ))
}

/// The union bound of target j: it is destroyed with at most the sum of its attackers'
/// chances, z_j <= sum q_ijk y_ik + sum p_ij x_ij. Exact where one UAV attacks the target
/// (with a counted UAV, once), and far tighter than the tangents where the LP spreads a UAV
/// fractionally over many targets; where several attack it, it is loose, and its row (one
/// term per column that can attack j) only slows each LP.
fn add_union_bound(pb: &mut RowProblem, milp: &Milp, j: usize) {
    let mut row = vec![(milp.z[j], 1.0)];
    row.extend(milp.hit_terms[j].iter().map(|&(c, q)| (c, -q)));
    pb.add_row(..=0.0, row);
}

/// The targets whose union bound is exact at `solution`: attacked by at most one UAV, and at
/// most once by a UAV of integer counts (whose terms take p per attack).
fn union_exact_at(milp: &Milp, solution: &Solution) -> Vec<bool> {
    let mut weight = vec![0u32; milp.z.len()];
    for (part, plan) in milp.parts.iter().zip(&solution.plans) {
        match part {
            UavPart::Patterns { .. } => {
                let mut hit: Vec<usize> = plan.clone();
                hit.sort_unstable();
                hit.dedup();
                hit.into_iter().for_each(|j| weight[j] += 1);
            }
            UavPart::Counts { .. } => plan.iter().for_each(|&j| weight[j] += 1),
        }
    }
    weight.into_iter().map(|w| w <= 1).collect()
}

/// The plans an assignment of the MILP's integer columns describes.
fn plans_of(s: &Scenario, milp: &Milp, values: &[f64]) -> Solution {
    let plans = milp
        .parts
        .iter()
        .enumerate()
        .map(|(i, part)| match part {
            UavPart::Patterns { first, patterns } => patterns
                .iter()
                .enumerate()
                .find(|(k, _)| values[first + k] > 0.5)
                .map(|(_, p)| p.order.clone())
                .unwrap_or_default(),
            UavPart::Counts {
                cols,
                ordered,
                attacks,
            } => {
                let mut tasks: Vec<usize> = cols
                    .iter()
                    .enumerate()
                    .flat_map(|(j, c)| {
                        let n = c.map_or(0, |c| values[c].round().max(0.0) as usize);
                        std::iter::repeat_n(j, n)
                    })
                    .collect();
                match ordered {
                    false => tasks,
                    true => {
                        // Fill up with the reachable target this UAV hits best.
                        let fill = (0..cols.len())
                            .filter(|&j| cols[j].is_some())
                            .max_by(|&a, &b| s.p(i, a).total_cmp(&s.p(i, b)));
                        while let Some(j) =
                            fill.filter(|_| !tasks.is_empty() && tasks.len() < *attacks)
                        {
                            tasks.push(j);
                        }
                        tasks.sort_unstable();
                        patterns::flyable_order(s, i, &tasks).unwrap_or(tasks)
                    }
                }
            }
        })
        .collect();
    Solution::new(plans)
}

/// Column values that encode a feasible solution (for warm starts), if the patterns hold it.
fn columns_of(s: &Scenario, milp: &Milp, solution: &Solution) -> Option<Vec<f64>> {
    let mut values = vec![0.0; milp.n_cols];
    let mut log_survival = vec![0.0; s.n_targets()];
    for (i, (part, plan)) in milp.parts.iter().zip(&solution.plans).enumerate() {
        let mut counts = vec![0u32; s.n_targets()];
        plan.iter().for_each(|&j| counts[j] += 1);
        match part {
            UavPart::Patterns { first, patterns } => {
                if plan.is_empty() {
                    continue;
                }
                // The first listed pattern that contains the plan's multiset.
                let k = patterns.iter().position(|p| {
                    let mut have = vec![0u32; s.n_targets()];
                    p.counts.iter().for_each(|&(j, m)| have[j] = m);
                    counts.iter().zip(&have).all(|(c, h)| c <= h)
                })?;
                values[first + k] = 1.0;
                for &(j, m) in &patterns[k].counts {
                    log_survival[j] += m as f64 * log_miss(s.p(i, j));
                }
            }
            UavPart::Counts { cols, .. } => {
                for (j, &c) in counts.iter().enumerate() {
                    if c > 0 {
                        values[cols[j]?] = c as f64;
                        log_survival[j] += c as f64 * log_miss(s.p(i, j));
                    }
                }
            }
        }
    }
    for j in 0..s.n_targets() {
        let base = milp.parts_cols();
        values[base + 2 * j] = log_survival[j];
        values[base + 2 * j + 1] = 1.0 - log_survival[j].exp();
    }
    Some(values)
}

impl Milp {
    /// Number of integer columns (they come first; L_j, z_j follow in pairs).
    fn parts_cols(&self) -> usize {
        self.n_cols - 2 * self.z.len()
    }
}

/// The share of the time limit one MILP solve may take before it is stopped and tangents
/// are added at its incumbent, unless its incumbent needs none.
///
/// A solve HiGHS cannot finish searches, to the end, a model that overstates E: on a 500x100
/// instance (tuning seed 9000, 200 s) the first solve never ended, HiGHS's own incumbent sat
/// 1.76 above its true E, and the bound stopped 2.3e-4 above the optimum, though HiGHS's own
/// gap was 0.03. Stopped at 20 s and followed by solves aimed at [`GAP_SHARE`] of the outer
/// gap, four solves ended 1.3e-5 above the search's best. On a 200x40 `from-start` instance
/// (300 s) the gap fell from 2.6e-5 to 4.9e-6, and a 200x40 `sequential` one was proven in
/// 116 s instead of 134 s. Solves that end within the share run as before: random WTA
/// instances (`random:100:1:1`, `random:50:2:1`, `random:50:3:1`) and a 100x20 one were
/// proven in the same solves and times. The cost: a stopped solve loses HiGHS's search
/// tree, and the public `wta_100x200x3` and `wta_200x400x2` (1800 s limit, solves past
/// 180 s) took 1301 s and 1190 s to prove, against 542 s and 395 s (`results/wta/`).
const SOLVE_SHARE: f64 = 0.1;

/// The share of the time limit the Lagrangian bound ([`lagrange`]) may take; stopped
/// early, its bound at the best prices found still holds.
const LAGRANGE_SHARE: f64 = 0.5;

/// Once a solve has been stopped at [`SOLVE_SHARE`], the absolute gap the next solves aim at,
/// as a share of the outer gap UB - LB, while they still find cuts.
const GAP_SHARE: f64 = 0.1;

fn solve(s: &Scenario, config: &ExactConfig) -> Result<(Solution, Bounds), String> {
    let error = config.tangent_error;
    if !tangent_error_in_range(error) {
        return Err(format!("the tangent error must lie in (0, 1), not {error}"));
    }
    let started = Instant::now();
    let mut env = Env::new(s);
    greedy_episode(&mut env);
    let greedy = env.solution();
    let total_value: f64 = s.targets.iter().map(|t| t.value).sum();

    // Whether the bounds are close enough, and the absolute gap HiGHS may stop at.
    let closed = |upper: f64, lower: f64| match config.gap_on_surviving {
        false => lower > 0.0 && upper - lower <= config.rel_gap * lower,
        true => upper - lower <= config.rel_gap * (total_value - lower),
    };
    let highs_gap = |lower: f64| match config.gap_on_surviving {
        false => 1e-9,
        true => (0.1 * config.rel_gap * (total_value - lower)).max(1e-9),
    };

    let (mut pb, milp) = build(s, config)?;
    // Where every UAV is counts, the Lagrangian bound, from greedy's prices.
    let deadline = started + Duration::from_secs_f64(LAGRANGE_SHARE * config.time_limit_s);
    let lagrange =
        uav_rows(s, &milp.parts).and_then(|rows| lagrange::bound(s, rows, &greedy, deadline));
    let mut upper = lagrange
        .as_ref()
        .map_or(total_value, |b| total_value - b.surviving);
    // Greedy improved by the neighbourhood search (a tenth of the time limit, at most 10 s)
    // is the incumbent the MILP starts from; the search stops once it meets the bound. Where
    // it does not, the start over the bound's attack sets (`LagrangeBound::start`: the
    // rounded primal or the whole restricted master), if better, and the search from it
    // (each again a tenth, at most 10 s).
    let warm = Duration::from_secs_f64((0.1 * config.time_limit_s).clamp(0.0, 10.0));
    let r = config.rel_gap;
    // The surviving value at which `closed` holds.
    let goal = match config.gap_on_surviving {
        true if r >= 1.0 => f64::INFINITY,
        true => (total_value - upper) / (1.0 - r),
        false => (total_value - upper + r * total_value) / (1.0 + r),
    };
    let mut best = crate::vlsn::search_to_goal(s, &greedy, warm, 0, goal);
    let restricted = lagrange
        .as_ref()
        .filter(|_| total_value - effectiveness(s, &best) > goal)
        .map(|b| b.start(s, Instant::now() + warm))
        .filter(|r| effectiveness(s, r) > effectiveness(s, &best));
    if let Some(from) = restricted {
        best = crate::vlsn::search_to_goal(s, &from, warm, 0, goal);
    }
    let mut lower = effectiveness(s, &best);
    // The starting tangents and union bounds go into the problem before HiGHS gets it: added
    // to a model one at a time, each row costs HiGHS a pass over its whole matrix (on
    // `random:500:2:7`, 26,000 rows: the first solve began at 54 s instead of 6 s).
    // The points each target's tangents touch, so a cut is never added twice.
    let mut tangents: Vec<Vec<f64>> = vec![Vec::new(); s.n_targets()];
    let start_ls = log_survival_of(s, &best);
    let grid = initial_tangents(error);
    for (j, &l) in start_ls.iter().enumerate() {
        for t in grid.iter().copied().chain([l]) {
            if let Some((rhs, row)) = new_tangent((milp.z[j], milp.l[j]), &mut tangents[j], t) {
                pb.add_row(..=rhs, row);
            }
        }
    }
    for (j, exact) in union_exact_at(&milp, &best).into_iter().enumerate() {
        if exact {
            add_union_bound(&mut pb, &milp, j);
        }
    }
    let mut model = pb.optimise(Sense::Maximise);
    model.make_quiet();
    if let Some(bound) = &lagrange {
        // The attacks the bound shows no solution better than the incumbent takes.
        lagrange::fix_ruled_out(s, &milp.parts, bound, &best, &mut model)?;
    }
    let highs_rel_gap = if config.gap_on_surviving {
        0.0
    } else {
        config.rel_gap * 0.1
    };
    model.set_option("mip_rel_gap", highs_rel_gap);
    model.set_option("random_seed", 0);

    let mut iterations = 0;
    // Whether a solve has been stopped at its share of the time ([`SOLVE_SHARE`]): from
    // then on, solves that find cuts aim at a share of the outer gap ([`GAP_SHARE`]).
    let mut inexact = false;
    // Whether the next solve aims at the final gap with all the time left.
    let mut to_the_end = false;
    let status = loop {
        if closed(upper, lower) || upper <= lower {
            break ProofStatus::Optimal;
        }
        let left = config.time_limit_s - started.elapsed().as_secs_f64();
        if left <= 0.0 {
            break ProofStatus::TimeLimit;
        }
        let cap = match inexact || to_the_end {
            true => left,
            false => left.min(SOLVE_SHARE * config.time_limit_s),
        };
        model.set_option("time_limit", cap);
        let aim = match inexact && !to_the_end {
            true => GAP_SHARE * (upper - lower),
            false => 0.0,
        };
        let abs_gap = highs_gap(lower).max(aim);
        model.set_option("mip_abs_gap", abs_gap);
        if let Some(start) = columns_of(s, &milp, &best) {
            // A warm start HiGHS rejects only costs it the hint.
            let _ = model.try_set_solution(Some(&start), None, None, None);
        }
        iterations += 1;
        let solved = model
            .try_solve()
            .map_err(|e| format!("HiGHS failed: {e:?}"))?;
        let status = solved.status();
        let bound = mip_dual_bound(&solved);
        tracing::debug!(
            solve = iterations,
            seconds = started.elapsed().as_secs_f64(),
            ?status,
            cap,
            aimed_gap = abs_gap,
            bound,
            objective = solved.objective_value(),
            lower,
            "exact: MILP solve"
        );
        if !matches!(
            status,
            HighsModelStatus::Optimal | HighsModelStatus::ReachedTimeLimit
        ) {
            return Err(format!("HiGHS ended with status {status:?}"));
        }
        if let Some(bound) = bound {
            // Every feasible assignment, the incumbent among them, is feasible in a valid
            // MILP, so its bound never lies below the incumbent's E (beyond rounding).
            if bound < lower - 1e-6 * total_value {
                return Err(format!(
                    "the MILP's bound {bound} is below the E {lower} of a feasible solution: \
                     its rows cut off feasible assignments"
                ));
            }
            upper = upper.min(bound);
        }
        let values = solved.get_solution().columns().to_vec();
        let candidate = plans_of(s, &milp, &values);
        let e = effectiveness(s, &candidate);
        if e > lower && uav_model::check(s, &candidate).is_ok() {
            lower = e;
            best = candidate.clone();
        }
        let stopped = status == HighsModelStatus::ReachedTimeLimit;
        if stopped && cap >= left {
            break if closed(upper, lower) {
                ProofStatus::Optimal
            } else {
                ProofStatus::TimeLimit
            };
        }
        model = Model::from(solved);
        let ls = log_survival_of(s, &candidate);
        let mut cut = false;
        for j in 0..s.n_targets() {
            let zj = values[milp.parts_cols() + 2 * j + 1];
            if zj > 1.0 - ls[j].exp() + 1e-12 {
                let tangent = new_tangent((milp.z[j], milp.l[j]), &mut tangents[j], ls[j]);
                if let Some((rhs, row)) = tangent {
                    model.add_row(..=rhs, row);
                    cut = true;
                }
            }
        }
        if !cut && !stopped {
            // Every z_j sits on a tangent at its own L_j, up to HiGHS's feasibility
            // tolerance: the MILP's value is its assignment's true E, and HiGHS solved the
            // MILP to within its gaps of that value, so no solution is better by more.
            upper = upper.min(lower.max(e) + abs_gap.max(highs_rel_gap * e));
        }
        // A stopped solve's incumbent, or a cut-free one, says what the next solve needs:
        // cuts mean the MILP still overstates E, and solving it closely is wasted work.
        inexact |= stopped;
        to_the_end = !cut && !stopped;
    };
    let gap = if lower > 0.0 {
        ((upper - lower) / lower).max(0.0)
    } else {
        0.0
    };
    Ok((
        best,
        Bounds {
            lower,
            upper: upper.max(lower),
            gap,
            status,
            iterations,
            patterns: milp.n_patterns,
        },
    ))
}
