//! A very large-scale neighbourhood search, iterated: the search of the `vlsn` method
//! ([`crate::vlsn_method`]) and of the exact solver's warm start.
//!
//! The descent applies the cheap moves of [`local`] (relocate, swap; O(1) each from the
//! targets' surviving values, [`state`]) until none helps, then the cyclic transfers and
//! ejection chains of [`cycles`] (negative cycles of the improvement graph), each followed by
//! the cheap moves around what it touched, until neither finds anything: a local optimum for
//! every move of up to [`cycles::MAX_NODES`] attacks. Then it iterates: a few attacks of the
//! best solution are sent to other good targets (a *kick*, larger the longer the search has
//! gone without a better solution, [`KICK_LEVELS`]), the cheap moves settle the targets
//! that changed, the cycles through those targets follow (every [`FULL_EVERY`]-th kick: cycles
//! anywhere, after a re-plan of each UAV on a flight budget left with a spare attack, its best
//! plan given the others, [`replan`]), and the better of the two solutions is kept (a better one goes through the whole
//! graph's cycles too). After [`STALE_KICKS_PER_SLOT`] kicks per attack slot in a row found
//! nothing better, it restarts from its best solution with most attacks sent elsewhere
//! ([`RESTARTS`] times; the best solution of all restarts is returned), then stops; or it
//! stops when the time budget is spent.
//!
//! The improvement graphs of the kicked solutions differ from the best solution's in a few
//! targets, so the candidate lists of the best solution are kept and patched ([`lists`])
//! instead of computed afresh for every graph: the same lists, at a fraction of the cost,
//! where they are most of a graph's (and where every UAV is free, a new best solution near
//! the lists' own keeps them). Where flight budgets bind, which targets a UAV's slot
//! may move to depends on its plan alone, and these flight checks are kept per plan
//! ([`reach`]) across graphs.
//!
//! Every move is checked against the UAV model before it is applied (attacks, and the flight
//! budget in an order that fits, [`crate::polish`]'s `arrange`), and applied only if it
//! lowers the surviving value, so E never falls and every intermediate solution is feasible.
//! The kicks come from a ChaCha8 stream of the seed: the same seed gives the same solution
//! whenever the search stops on its kick count rather than on its clock ([`search_kicks`]).

mod beam;
mod budget;
mod cycles;
mod dirty;
mod lists;
mod local;
mod nodes;
mod reach;
mod replan;
mod state;

use std::time::{Duration, Instant};

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uav_model::{Scenario, Solution};

use crate::SearchWork;
use lists::Lists;
use reach::Reach;
use state::{State, Tables};

/// Kicks in a row without a better solution after which the search stops, per attack slot
/// of the swarm (at least [`MIN_STALE_KICKS`]): a larger swarm has more to try.
pub const STALE_KICKS_PER_SLOT: usize = 25;
pub const MIN_STALE_KICKS: usize = 200;

/// Restarts after the stale-kick limit, each from the last one's best solution with a large
/// share of its attacks sent elsewhere (a kick of strength slots / [`RESTART_SHARE`]: 2/7 to
/// 5/7 of the attack slots), before the search stops.
const RESTARTS: usize = 2;
const RESTART_SHARE: usize = 7;

/// One kick in this many looks for cycles anywhere in the improvement graph, the others only
/// through the targets the kick changed (a search of the whole graph costs O(attacks^2)),
/// and re-plans the UAVs left with a spare attack ([`replan`]).
///
/// A search of the whole graph starts from every node and misses cycles: a node keeps one
/// path of each length whatever its start, and whether a path closes depends on its start,
/// so the starts with the cheapest first arcs take most labels. On `random:500:3:1` the
/// descent's search finds no cycle at a surviving value of 12.57, where searches from 24
/// groups of about 64 start nodes on the same graph go on to 11.36 (2.2 s, against 0.18 s).
/// The kicks do as well (their searches start near the targets a kick changed: 20 kicks
/// reach 11.38 in 1.0 s), and grouped starts, in the descent or in these searches, ended
/// 10 s searches no lower (`random:{250..500}:3:*`, and the 500x100 tuning swarms at 4 s,
/// within the noise of a run). So it stays one search.
const FULL_EVERY: usize = 8;

/// [`search_kicks`] as `chains` independent searches at once, each on a thread of its own,
/// from the same `start` with kicks of its own seed (the first chain's is `seed`, so one
/// chain is [`search_kicks`]); the best solution is kept (ties: the earlier chain's). The
/// same seed, kick limit and chain count give the same solution. The work is all chains'
/// together.
///
/// The search's progress is luck: its large steps come from rare kicks, at about the same
/// rate all along (on random 250x500 and 350x700 instances with mu = 3, the better of two
/// 5 s searches was as good on the mean as one of 10 s). So on a machine with a core for each,
/// `chains` searches of `budget` do about as well as one of `chains` x `budget`. Where the
/// cores are already busy (a grid's solve jobs run side by side), one chain is right.
pub fn search_chains(
    s: &Scenario,
    start: &Solution,
    budget: Duration,
    max_kicks: Option<usize>,
    seed: u64,
    chains: usize,
) -> (Solution, SearchWork) {
    if chains <= 1 {
        return search_with_work(s, start, budget, max_kicks, seed);
    }
    std::thread::scope(|scope| {
        let others: Vec<_> = (1..chains)
            .map(|c| {
                scope.spawn(move || {
                    search_with_work(s, start, budget, max_kicks, chain_seed(seed, c))
                })
            })
            .collect();
        let (mut best, mut work) = search_with_work(s, start, budget, max_kicks, seed);
        let mut best_e = uav_model::effectiveness(s, &best);
        for chain in others {
            let (found, its) = chain
                .join()
                .unwrap_or_else(|panic| std::panic::resume_unwind(panic));
            work = work.and(its);
            let e = uav_model::effectiveness(s, &found);
            if e > best_e {
                (best, best_e) = (found, e);
            }
        }
        (best, work)
    })
}

/// The kick seed of chain c of [`search_chains`] (chain 0: the seed itself).
fn chain_seed(seed: u64, c: usize) -> u64 {
    seed.wrapping_add((c as u64).wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Improves a feasible solution within `budget`; an infeasible one comes back unchanged.
pub fn search(s: &Scenario, start: &Solution, budget: Duration, seed: u64) -> Solution {
    search_kicks(s, start, budget, None, seed)
}

/// [`search`], stopped after `max_kicks` kicks where given: the same seed then gives the same
/// solution on any machine fast enough to make them within `budget` (and the time of a fixed
/// amount of search can be measured, as the benchmarks do).
pub fn search_kicks(
    s: &Scenario,
    start: &Solution,
    budget: Duration,
    max_kicks: Option<usize>,
    seed: u64,
) -> Solution {
    search_with_work(s, start, budget, max_kicks, seed).0
}

/// [`search`], stopped as soon as its best solution leaves at most `goal` surviving value
/// (for a caller that knows no solution can leave much less, as the exact solver's bound
/// says).
pub fn search_to_goal(
    s: &Scenario,
    start: &Solution,
    budget: Duration,
    seed: u64,
    goal: f64,
) -> Solution {
    search_until(s, start, budget, None, seed, goal).0
}

/// [`search_kicks`], and the work it did: its kicks, and whether its clock stopped it.
pub fn search_with_work(
    s: &Scenario,
    start: &Solution,
    budget: Duration,
    max_kicks: Option<usize>,
    seed: u64,
) -> (Solution, SearchWork) {
    search_until(s, start, budget, max_kicks, seed, f64::NEG_INFINITY)
}

/// The search, stopped by its clock, `max_kicks`, its last stale restart, or a best solution
/// that leaves at most `goal`.
fn search_until(
    s: &Scenario,
    start: &Solution,
    budget: Duration,
    max_kicks: Option<usize>,
    seed: u64,
    goal: f64,
) -> (Solution, SearchWork) {
    if uav_model::check(s, start).is_err() {
        return (start.clone(), SearchWork::default());
    }
    let deadline = Instant::now() + budget;
    let tables = Tables::new(s);
    let total: f64 = s.targets.iter().map(|t| t.value).sum();
    let min_gain = 1e-12 * total.max(1.0);
    let mut best = State::new(s, &tables, start);
    while Instant::now() < deadline
        && (local::relocate_pass(&mut best, min_gain) | local::swap_pass(&mut best, min_gain))
    {}
    let mut run = Run {
        reach: Reach::new(s.n_uavs()),
        touched: vec![false; s.n_targets()],
        min_gain,
        deadline,
    };
    run.by_cycles(&mut best, None, None);
    // The candidate lists of the best solution, for the graphs of the kicked ones near it
    // (kept while a new best stays near it).
    let mut lists = cycles::lists_of(&best, &mut run.reach);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let slots: usize = s.uavs.iter().map(|u| u.attacks as usize).sum();
    let stale_limit = (STALE_KICKS_PER_SLOT * slots).max(MIN_STALE_KICKS);
    let (mut stale, mut kicks, mut restarts) = (0, 0, 0);
    // The best solution of every restart; `best` is the current restart's.
    let mut record = best.clone();
    // Whether the search ended on its own: its last restart went stale.
    let mut converged = false;
    while Instant::now() < deadline
        && max_kicks.is_none_or(|m| kicks < m)
        && best.surviving() > goal
    {
        if stale == stale_limit {
            if restarts == RESTARTS {
                converged = true;
                break;
            }
            // A restart: a large share of the attacks go elsewhere, then the descent.
            restarts += 1;
            if best.surviving() < record.surviving() {
                record = best.clone();
            }
            let mut dirty = kick(&mut best, (slots / RESTART_SHARE).max(1), &mut rng);
            run.touched.iter_mut().for_each(|t| *t = false);
            local::settle(&mut best, &mut dirty, &mut run.touched, min_gain);
            run.by_cycles(&mut best, None, None);
            lists = cycles::lists_of(&best, &mut run.reach);
            stale = 0;
        }
        let mut trial = best.clone();
        // The longer the search goes without a better solution, the larger its kicks.
        let strength = 1 + KICK_LEVELS * stale / stale_limit;
        let mut dirty = kick(&mut trial, strength, &mut rng);
        run.touched.iter_mut().for_each(|t| *t = false);
        local::settle(&mut trial, &mut dirty, &mut run.touched, min_gain);
        // Every FULL_EVERY-th kick, re-plans and cycles anywhere; otherwise cycles through
        // what the kick changed.
        kicks += 1;
        let full = kicks % FULL_EVERY == 0;
        if full {
            let mut dirty = replan::replan_spares(&mut trial, min_gain);
            local::settle(&mut trial, &mut dirty, &mut run.touched, min_gain);
        }
        let near = (!full).then(|| run.touched.clone());
        run.by_cycles(&mut trial, Some(&lists), near.as_deref());
        if trial.surviving() < best.surviving() - min_gain {
            run.by_cycles(&mut trial, Some(&lists), None);
            best = trial;
            if !lists.still_near(&best) {
                lists = cycles::lists_of(&best, &mut run.reach);
            }
            stale = 0;
        } else {
            stale += 1;
        }
    }
    if best.surviving() < record.surviving() {
        record = best;
    }
    let work = SearchWork {
        kicks: kicks as u64,
        timed_out: !converged && Instant::now() >= deadline,
    };
    (record.solution(), work)
}

/// What every cycle search of one run shares: the flight checks kept across graphs, the
/// targets touched since the last kick, the least gain a move must make, the deadline.
struct Run {
    reach: Reach,
    touched: Vec<bool>,
    min_gain: f64,
    deadline: Instant,
}

impl Run {
    /// Cyclic transfers and ejection chains (through the `near` targets, where given), each
    /// followed by the cheap moves around the targets it touched, until the improvement
    /// graph has no such negative cycle left. `lists` are those of a state near `st`, where
    /// kept.
    fn by_cycles(&mut self, st: &mut State, lists: Option<&Lists>, near: Option<&[bool]>) {
        while Instant::now() < self.deadline {
            let found = cycles::improve_by_cycle(st, lists, &mut self.reach, self.min_gain, near);
            let Some(mut dirty) = found else { break };
            local::settle(st, &mut dirty, &mut self.touched, self.min_gain);
        }
    }
}

/// Targets a kicked attack chooses among: those where it would lower the surviving value most.
const KICK_TARGETS: usize = 8;

/// Kick strengths: a kick of strength k moves 2k to 5k attacks, and the strength grows by
/// one each time another 1 / KICK_LEVELS of the stale-kick limit passes without a better
/// solution (back to 1 when one is found).
const KICK_LEVELS: usize = 3;

/// Sends 2 `strength` to 5 `strength` random attacks (tasks or spare attacks) to targets
/// drawn among their [`KICK_TARGETS`] best, where the plan still flies; returns the targets
/// whose surviving value changed.
fn kick(st: &mut State, strength: usize, rng: &mut ChaCha8Rng) -> Vec<usize> {
    let slots: Vec<(usize, usize)> = (0..st.n_uavs())
        .flat_map(|i| (0..st.attacks(i)).map(move |k| (i, k)))
        .collect();
    let mut dirty = Vec::new();
    if slots.is_empty() || st.n_targets() < 2 {
        return dirty;
    }
    let mut gains: Vec<(f64, usize)> = Vec::with_capacity(st.n_targets());
    for _ in 0..rng.random_range(2 * strength..=5 * strength) {
        let (i, k) = slots[rng.random_range(0..slots.len())];
        // One of the KICK_TARGETS targets where an attack of UAV i would do the most now: a
        // uniformly random target is mostly one the search at once undoes.
        gains.clear();
        gains.extend(
            st.q_row(i)
                .iter()
                .enumerate()
                .map(|(b, q)| (st.w[b] * (q - 1.0), b)),
        );
        let top = KICK_TARGETS.min(gains.len());
        gains.select_nth_unstable_by(top - 1, |a, b| a.0.total_cmp(&b.0));
        let b = gains[rng.random_range(0..top)].1;
        if let Some(plan) = st.changed(i, k, Some(b)) {
            dirty.extend(st.plans[i].iter().chain(&plan).copied());
            st.set_plan(i, plan);
        }
    }
    dirty.sort_unstable();
    dirty.dedup();
    dirty
}

#[cfg(test)]
mod tests;
