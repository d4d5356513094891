//! Multi-start greedy: the greedy maximum marginal return episode started from many first
//! pairs, the best kept. The classical counterpart of POMO-style multi-start decoding of a
//! policy: what forcing distinct first moves buys without any learning.
//!
//! The starts are greedy's own episode and every feasible first pair, or, where there are
//! more than [`MAX_STARTS`], the [`MAX_STARTS`] pairs of largest marginal return (ties in
//! UAV-major order). Its E is never below greedy's. Deterministic: the first best episode
//! in that order wins.

use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution};

use crate::{SolveError, Solver, greedy_episode};

/// The most first pairs tried.
pub const MAX_STARTS: usize = 128;

#[derive(Debug, Clone, Copy, Default)]
pub struct MultiStartGreedy;

impl Solver for MultiStartGreedy {
    fn name(&self) -> String {
        "greedy-multistart".into()
    }

    fn solve(&self, scenario: &Scenario, _seed: u64) -> Result<Solution, SolveError> {
        let mut env = Env::new(scenario);
        let mut starts: Vec<(f64, Pair)> = (0..scenario.n_uavs())
            .flat_map(|uav| (0..scenario.n_targets()).map(move |target| Pair { uav, target }))
            .filter(|&p| env.is_feasible(p))
            .map(|p| (env.marginal_return(p), p))
            .collect();
        // Stable: equal returns keep UAV-major order.
        starts.sort_by(|a, b| b.0.total_cmp(&a.0));
        starts.truncate(MAX_STARTS);
        let mut best = greedy_episode(&mut env);
        let mut best_solution = env.solution();
        for (_, first) in starts {
            env.reset();
            let e = env.step(first).expect("a feasible first pair") + greedy_episode(&mut env);
            if e > best {
                best = e;
                best_solution = env.solution();
            }
        }
        Ok(best_solution)
    }
}
