//! Multi-start greedy: the greedy maximum marginal return episode started from many first
//! pairs, the best kept. The classical counterpart of POMO-style multi-start decoding of a
//! policy: what forcing distinct first moves buys without any learning.
//!
//! The starts are greedy's own episode and every feasible first pair, or, where there are
//! more than [`MAX_STARTS`], the [`MAX_STARTS`] pairs of largest marginal return (ties in
//! UAV-major order). Its E is never below greedy's. Deterministic: the first best episode
//! in that order wins.

use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution, effectiveness};

use crate::{SolveError, Solver, best_first, greedy_episode};

/// The most first pairs tried.
pub const MAX_STARTS: usize = 128;

#[derive(Debug, Clone, Copy, Default)]
pub struct MultiStartGreedy;

impl Solver for MultiStartGreedy {
    fn name(&self) -> String {
        "greedy-multistart".into()
    }

    fn solve(&self, scenario: &Scenario, _seed: u64) -> Result<Solution, SolveError> {
        let mut best: Option<(f64, Solution)> = None;
        for (e, solution) in episodes(scenario) {
            if best.as_ref().is_none_or(|(b, _)| e > *b) {
                best = Some((e, solution));
            }
        }
        Ok(best.expect("greedy's own episode").1)
    }

    /// Every start's distinct episode, best first (ties: the earlier start's, so the first
    /// is [`Solver::solve`]'s).
    fn candidates_batch(
        &self,
        scenarios: &[&Scenario],
        _seeds: &[u64],
    ) -> Result<Vec<Vec<Solution>>, SolveError> {
        Ok(scenarios.iter().map(|s| best_first(episodes(s))).collect())
    }
}

/// Greedy's own episode, then the episode of each start in order, each with its E.
fn episodes(scenario: &Scenario) -> Vec<(f64, Solution)> {
    let mut env = Env::new(scenario);
    let mut starts: Vec<(f64, Pair)> = (0..scenario.n_uavs())
        .flat_map(|uav| (0..scenario.n_targets()).map(move |target| Pair { uav, target }))
        .filter(|&p| env.is_feasible(p))
        .map(|p| (env.marginal_return(p), p))
        .collect();
    // Stable: equal returns keep UAV-major order.
    starts.sort_by(|a, b| b.0.total_cmp(&a.0));
    starts.truncate(MAX_STARTS);
    greedy_episode(&mut env);
    let mut episodes = vec![env.solution()];
    for (_, first) in starts {
        env.reset();
        env.step(first).expect("a feasible first pair");
        greedy_episode(&mut env);
        episodes.push(env.solution());
    }
    // E from the solution itself, so that an episode reached in two step orders scores the
    // same both times.
    episodes
        .into_iter()
        .map(|solution| (effectiveness(scenario, &solution), solution))
        .collect()
}
