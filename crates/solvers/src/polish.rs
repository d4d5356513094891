//! Local search after any method: first-improvement moves until none improves E or the
//! time budget runs out, from each of a multi-start method's best distinct solutions in turn
//! ([`polish_starts`]).
//!
//! Moves, tried in this order, the first improving one applied, then back to the start:
//!
//! 1. **add** a task to a UAV with an attack left;
//! 2. **reassign** one task to another target;
//! 3. **swap** two tasks (on different targets) between two UAVs;
//! 4. **re-plan** one UAV: the best of all the plans it can fly, the others held fixed
//!    (a best response, found by a depth-first search over its task sequences that prunes
//!    at the flight budget).
//!
//! A changed plan is kept in its order when that order fits the flight budget; otherwise
//! its tasks are **reordered** (every order, for plans of up to six tasks) to free the
//! budget, so a move that only fits in another order is still found. Every intermediate
//! solution is feasible, and E rises strictly with each move, so the search ends.

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

use uav_model::geometry::{after_leg, leg};
use uav_model::{BUDGET_TOLERANCE_KM, DistanceModel, Scenario, Solution, plan_fits};

use crate::{Outcome, SearchWork, SolveError, Solver};

/// A method followed by the local search; named `{method}+polish`.
///
/// The search starts from each of the method's distinct final solutions
/// ([`Solver::candidates_batch`]: a decoder's rollouts, multi-start's starts), best first, up
/// to [`POLISH_STARTS`] of them, within one time budget; the best result is kept. A method
/// with one solution is polished from it alone.
pub struct Polished {
    pub inner: Box<dyn Solver>,
    pub budget: Duration,
}

impl Solver for Polished {
    fn name(&self) -> String {
        format!("{}+polish", self.inner.name())
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        Ok(self.solve_reported(scenario, seed)?.solution)
    }

    fn solve_reported(&self, scenario: &Scenario, seed: u64) -> Result<Outcome, SolveError> {
        let starts = self.inner.candidates_batch(&[scenario], &[seed])?;
        let (solution, work) = polish_starts_with_work(scenario, &starts[0], self.budget);
        Ok(Outcome::searched(solution, work))
    }

    fn batches(&self) -> bool {
        self.inner.batches()
    }

    fn chains(&self) -> Option<usize> {
        self.inner.chains()
    }

    fn solve_batch(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Solution>, SolveError> {
        Ok(self
            .solve_batch_reported(scenarios, seeds)?
            .into_iter()
            .map(|o| o.solution)
            .collect())
    }

    /// The inner method's batch, then the local search on each instance's starts.
    fn solve_batch_reported(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Outcome>, SolveError> {
        let starts = self.inner.candidates_batch(scenarios, seeds)?;
        Ok(scenarios
            .iter()
            .zip(&starts)
            .map(|(s, starts)| {
                let (solution, work) = polish_starts_with_work(s, starts, self.budget);
                Outcome::searched(solution, work)
            })
            .collect())
    }
}

/// The most starts `+polish` searches from: a multi-start method's [`POLISH_STARTS`] best
/// distinct solutions (all 16 of `rl-sample-16` and `rl-multistart`).
pub const POLISH_STARTS: usize = 16;

/// [`polish`] from each of the first [`POLISH_STARTS`] of `starts` in turn, all within one
/// `budget`, keeping the best result (ties: the earlier start's). A start the budget has no
/// time left for is skipped, except the first, which is always searched.
pub fn polish_starts(s: &Scenario, starts: &[Solution], budget: Duration) -> Solution {
    polish_starts_with_work(s, starts, budget).0
}

/// [`polish_starts`], and the work of all its searches together (a start skipped for want of
/// time counts as a search the clock stopped).
pub fn polish_starts_with_work(
    s: &Scenario,
    starts: &[Solution],
    budget: Duration,
) -> (Solution, SearchWork) {
    let deadline = Instant::now() + budget;
    let mut best: Option<(f64, Solution)> = None;
    let mut work = SearchWork::default();
    for start in starts.iter().take(POLISH_STARTS) {
        if best.is_some() && Instant::now() >= deadline {
            work.timed_out = true;
            break;
        }
        let (polished, its) = polish_until(s, start, deadline);
        work = work.and(its);
        let e = uav_model::effectiveness(s, &polished);
        if best.as_ref().is_none_or(|(b, _)| e > *b) {
            best = Some((e, polished));
        }
    }
    let solution = best.map_or_else(|| Solution::new(vec![Vec::new(); s.n_uavs()]), |(_, s)| s);
    (solution, work)
}

/// Improves a feasible solution by local search; returns it unchanged if it is not feasible.
///
/// After the first local optimum, `KICKS` perturbations (a few tasks moved to random
/// targets, from a fixed-seed stream so the result is reproducible) are each followed by
/// the local search again, and the best solution seen is kept (iterated local search).
pub fn polish(s: &Scenario, solution: &Solution, budget: Duration) -> Solution {
    polish_until(s, solution, Instant::now() + budget).0
}

/// [`polish`] until `deadline`, and its work: its kicks, and whether the deadline came
/// before its last kick's descent ended.
fn polish_until(s: &Scenario, solution: &Solution, deadline: Instant) -> (Solution, SearchWork) {
    if uav_model::check(s, solution).is_err() {
        return (solution.clone(), SearchWork::default());
    }
    let mut search = Search::new(s, solution.clone());
    while search.improve_once(deadline) {}
    let mut best = (search.effectiveness(), search.plans.clone());
    let mut rng = ChaCha8Rng::seed_from_u64(0);
    let mut kicks = 0;
    for _ in 0..KICKS {
        if Instant::now() >= deadline || s.n_targets() < 2 {
            break;
        }
        let mut kicked = Search::new(s, best.1.clone());
        kicked.kick(&mut rng);
        kicks += 1;
        while kicked.improve_once(deadline) {}
        let e = kicked.effectiveness();
        if e > best.0 + MIN_GAIN * best.0.max(1.0) {
            best = (e, kicked.plans);
        }
    }
    let work = SearchWork {
        kicks,
        timed_out: Instant::now() >= deadline,
    };
    (best.1, work)
}

/// Perturbations of the iterated local search.
const KICKS: usize = 64;

/// Smallest improvement a move must bring, relative to E, so the search never cycles on
/// rounding noise.
const MIN_GAIN: f64 = 1e-12;

struct Search<'a> {
    s: &'a Scenario,
    plans: Solution,
    /// sum_i m_ij ln(1 - p_ij) per target.
    log_survival: Vec<f64>,
    log_miss: Vec<f64>,
}

impl<'a> Search<'a> {
    fn new(s: &'a Scenario, plans: Solution) -> Self {
        let nv = s.n_targets();
        let log_miss: Vec<f64> = (0..s.n_uavs())
            .flat_map(|i| s.p_row(i).iter().map(|&p| (1.0 - p).max(1e-15).ln()))
            .collect();
        let mut log_survival = vec![0.0; nv];
        for (i, plan) in plans.plans.iter().enumerate() {
            for &j in plan {
                log_survival[j] += log_miss[i * nv + j];
            }
        }
        Search {
            s,
            plans,
            log_survival,
            log_miss,
        }
    }

    fn lm(&self, i: usize, j: usize) -> f64 {
        self.log_miss[i * self.s.n_targets() + j]
    }

    /// E's change when the log-survival of targets changes by the given amounts.
    fn gain(&self, changes: &[(usize, f64)]) -> f64 {
        let mut g = 0.0;
        for (k, &(j, _)) in changes.iter().enumerate() {
            if changes[..k].iter().any(|&(jj, _)| jj == j) {
                continue;
            }
            let d: f64 = changes.iter().filter(|c| c.0 == j).map(|c| c.1).sum();
            let l = self.log_survival[j];
            g += self.s.targets[j].value * (l.exp() - (l + d).exp());
        }
        g
    }

    fn apply(&mut self, i: usize, plan: Vec<usize>) {
        let nv = self.s.n_targets();
        for &j in &self.plans.plans[i] {
            self.log_survival[j] -= self.log_miss[i * nv + j];
        }
        for &j in &plan {
            self.log_survival[j] += self.log_miss[i * nv + j];
        }
        self.plans.plans[i] = plan;
    }

    fn effectiveness(&self) -> f64 {
        self.s
            .targets
            .iter()
            .zip(&self.log_survival)
            .map(|(t, l)| t.value * (1.0 - l.exp()))
            .sum()
    }

    fn threshold(&self) -> f64 {
        MIN_GAIN * self.effectiveness().max(1.0)
    }

    /// Moves up to three random tasks to random targets, where the result still flies.
    fn kick(&mut self, rng: &mut ChaCha8Rng) {
        let tasks: Vec<(usize, usize)> = (0..self.s.n_uavs())
            .flat_map(|i| (0..self.plans.plans[i].len()).map(move |k| (i, k)))
            .collect();
        if tasks.is_empty() {
            return;
        }
        for _ in 0..3 {
            let (i, k) = tasks[rng.random_range(0..tasks.len())];
            let mut plan = self.plans.plans[i].clone();
            plan[k] = rng.random_range(0..self.s.n_targets());
            if let Some(plan) = arrange(self.s, i, plan) {
                self.apply(i, plan);
            }
        }
    }

    /// Finds and applies one improving move; false when there is none, or when the deadline
    /// passes first (checked before each UAV's moves, so a pass over a large swarm stops
    /// within one UAV's worth of work of it).
    fn improve_once(&mut self, deadline: Instant) -> bool {
        let late = || Instant::now() >= deadline;
        let (nu, nv) = (self.s.n_uavs(), self.s.n_targets());
        let min_gain = self.threshold();
        // 1. add
        for i in 0..nu {
            if late() {
                return false;
            }
            if self.plans.plans[i].len() >= self.s.uavs[i].attacks as usize {
                continue;
            }
            for j in 0..nv {
                if self.gain(&[(j, self.lm(i, j))]) <= min_gain {
                    continue;
                }
                let mut plan = self.plans.plans[i].clone();
                plan.push(j);
                if let Some(plan) = arrange(self.s, i, plan) {
                    self.apply(i, plan);
                    return true;
                }
            }
        }
        // 2. reassign
        for i in 0..nu {
            if late() {
                return false;
            }
            for k in 0..self.plans.plans[i].len() {
                let old = self.plans.plans[i][k];
                for j in (0..nv).filter(|&j| j != old) {
                    if self.gain(&[(old, -self.lm(i, old)), (j, self.lm(i, j))]) <= min_gain {
                        continue;
                    }
                    let mut plan = self.plans.plans[i].clone();
                    plan[k] = j;
                    if let Some(plan) = arrange(self.s, i, plan) {
                        self.apply(i, plan);
                        return true;
                    }
                }
            }
        }
        // 3. swap between UAVs
        for a in 0..nu {
            if late() {
                return false;
            }
            for b in a + 1..nu {
                for ka in 0..self.plans.plans[a].len() {
                    for kb in 0..self.plans.plans[b].len() {
                        let (ja, jb) = (self.plans.plans[a][ka], self.plans.plans[b][kb]);
                        if ja == jb {
                            continue;
                        }
                        let changes = [
                            (ja, self.lm(b, ja) - self.lm(a, ja)),
                            (jb, self.lm(a, jb) - self.lm(b, jb)),
                        ];
                        if self.gain(&changes) <= min_gain {
                            continue;
                        }
                        let mut pa = self.plans.plans[a].clone();
                        let mut pb = self.plans.plans[b].clone();
                        pa[ka] = jb;
                        pb[kb] = ja;
                        if let (Some(pa), Some(pb)) =
                            (arrange(self.s, a, pa), arrange(self.s, b, pb))
                        {
                            self.apply(a, pa);
                            self.apply(b, pb);
                            return true;
                        }
                    }
                }
            }
        }
        // 4. re-plan one UAV
        for i in 0..nu {
            if late() {
                return false;
            }
            if let Some(plan) = self.best_response(i, min_gain, deadline) {
                self.apply(i, plan);
                return true;
            }
        }
        false
    }

    /// UAV i's best plan given the others, if it beats its current plan by `min_gain` (the
    /// best found by the deadline, if it passes during the search).
    fn best_response(&self, i: usize, min_gain: f64, deadline: Instant) -> Option<Vec<usize>> {
        // Log-survival without UAV i's own tasks, and E at that point.
        let mut ls = self.log_survival.clone();
        for &j in &self.plans.plans[i] {
            ls[j] -= self.lm(i, j);
        }
        let e_without: f64 = self
            .s
            .targets
            .iter()
            .zip(&ls)
            .map(|(t, l)| t.value * (1.0 - l.exp()))
            .sum();
        let current = e_without + self.gain_of_plan(i, &ls, &self.plans.plans[i]);
        let uav = &self.s.uavs[i];
        let mut walk = Walk {
            search: self,
            i,
            start: [uav.x, uav.y],
            room: self.s.budget_km(i) + BUDGET_TOLERANCE_KM,
            seq: Vec::with_capacity(uav.attacks as usize),
            ls,
            best: (current + min_gain, None),
            deadline,
        };
        walk.dfs([uav.x, uav.y], 0.0, e_without);
        walk.best.1
    }

    /// E gained when UAV i flies `plan` on top of log-survivals `ls`.
    fn gain_of_plan(&self, i: usize, ls: &[f64], plan: &[usize]) -> f64 {
        let mut ls = ls.to_vec();
        let mut g = 0.0;
        for &j in plan {
            let v = self.s.targets[j].value;
            g += v * (ls[j].exp() - (ls[j] + self.lm(i, j)).exp());
            ls[j] += self.lm(i, j);
        }
        g
    }
}

/// The depth-first search of [`Search::best_response`] over one UAV's task sequences.
struct Walk<'s, 'a> {
    search: &'s Search<'a>,
    i: usize,
    start: [f64; 2],
    room: f64,
    seq: Vec<usize>,
    ls: Vec<f64>,
    best: (f64, Option<Vec<usize>>),
    /// Checked before each first task: the sequences of many targets and attacks are many.
    deadline: Instant,
}

impl Walk<'_, '_> {
    /// Every prefix of a feasible sequence is flown first, so pruning at the budget loses
    /// no feasible sequence.
    fn dfs(&mut self, pos: [f64; 2], flown: f64, e: f64) {
        let s = self.search.s;
        let uav = &s.uavs[self.i];
        for (j, t) in s.targets.iter().enumerate() {
            if self.seq.is_empty() && Instant::now() >= self.deadline {
                return;
            }
            let (d, end) = leg(pos, [t.x, t.y], uav.range_km);
            if flown + d > self.room {
                continue;
            }
            let lm = self.search.lm(self.i, j);
            let e_next = e + t.value * (self.ls[j].exp() - (self.ls[j] + lm).exp());
            self.seq.push(j);
            self.ls[j] += lm;
            if e_next > self.best.0 {
                self.best = (e_next, Some(self.seq.clone()));
            }
            if self.seq.len() < uav.attacks as usize {
                self.dfs(
                    after_leg(s.distance_model, self.start, end),
                    flown + d,
                    e_next,
                );
            }
            self.ls[j] -= lm;
            self.seq.pop();
        }
    }
}

/// The plan in its own order if it fits, else the first order that does (plans of up to
/// six tasks), else `None`. Under [`DistanceModel::FromStart`] every leg starts at the start,
/// so the distance flown is the same in every order: no other order is tried.
pub(crate) fn arrange(s: &Scenario, i: usize, mut plan: Vec<usize>) -> Option<Vec<usize>> {
    if plan_fits(s, i, &plan) {
        return Some(plan);
    }
    if s.distance_model == DistanceModel::FromStart
        || plan.len() > 6
        || plan.len() > s.uavs[i].attacks as usize
    {
        return None;
    }
    // Heap's algorithm over the orders of the plan.
    let n = plan.len();
    let mut c = vec![0; n];
    let mut k = 0;
    while k < n {
        if c[k] < k {
            if k % 2 == 0 {
                plan.swap(0, k);
            } else {
                plan.swap(c[k], k);
            }
            if plan_fits(s, i, &plan) {
                return Some(plan);
            }
            c[k] += 1;
            k = 0;
        } else {
            c[k] = 0;
            k += 1;
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{Rsa, Solver};
    use uav_model::generator::{GeneratorConfig, generate};
    use uav_model::{check, effectiveness};

    #[test]
    fn polish_improves_random_solutions_and_stays_feasible() {
        for seed in 0..10 {
            let s = generate(&GeneratorConfig::paper(20, 6), seed);
            let start = Rsa.solve(&s, seed).unwrap();
            let better = polish(&s, &start, Duration::from_secs(10));
            assert!(check(&s, &better).is_ok());
            assert!(effectiveness(&s, &better) >= effectiveness(&s, &start));
        }
    }

    #[test]
    fn one_start_is_polished_as_alone_and_more_starts_keep_the_best() {
        let budget = Duration::from_secs(3600);
        for seed in 0..5 {
            let s = generate(&GeneratorConfig::paper(10, 6), seed);
            let starts: Vec<Solution> = (0..4)
                .map(|k| Rsa.solve(&s, 10 * seed + k).unwrap())
                .collect();
            assert_eq!(
                polish_starts(&s, &starts[..1], budget),
                polish(&s, &starts[0], budget)
            );
            let best = polish_starts(&s, &starts, budget);
            assert!(check(&s, &best).is_ok());
            let each = starts
                .iter()
                .map(|st| effectiveness(&s, &polish(&s, st, budget)));
            assert_eq!(effectiveness(&s, &best), each.fold(f64::MIN, f64::max));
        }
    }

    #[test]
    fn a_spent_budget_stops_the_search_before_its_first_move() {
        let s = generate(&GeneratorConfig::paper(20, 6), 3);
        let start = Rsa.solve(&s, 3).unwrap();
        assert_eq!(polish(&s, &start, Duration::ZERO), start);
        let starts = [start.clone(), Rsa.solve(&s, 4).unwrap()];
        let (_, cut) = polish_starts_with_work(&s, &starts, Duration::ZERO);
        assert_eq!(
            cut,
            SearchWork {
                kicks: 0,
                timed_out: true
            }
        );
        // With time to spare, every start makes all its kicks.
        let (_, done) = polish_starts_with_work(&s, &starts, Duration::from_secs(600));
        assert_eq!(
            done,
            SearchWork {
                kicks: 2 * KICKS as u64,
                timed_out: false
            }
        );
        assert!(
            effectiveness(&s, &polish(&s, &start, Duration::from_secs(10)))
                > effectiveness(&s, &start)
        );
    }
}
