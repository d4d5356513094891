//! Greedy maximum marginal return: the feasible pair with the largest val_j^t * p_ij.
//!
//! A step's gain factors as val_j^t * p_ij, and val_j^t is shared by the whole column of
//! target j, so the best pair on target j is always the feasible UAV with the largest p_ij.
//! The episode keeps that best UAV per target and, after each step, revisits only the row of
//! the UAV that acted: a step costs O(N_V) plus an O(N_U) rescan of the columns whose best
//! UAV it made infeasible, instead of a scan of all N_U x N_V pairs.
//!
//! Ties: the largest p_ij first, then the first pair in UAV-major order, which is the
//! first-pair rule of a full scan whenever the tied gains are positive.

use uav_model::sim::{Env, Pair};
use uav_model::{Scenario, Solution};

use crate::{SolveError, Solver};

#[derive(Debug, Clone, Copy, Default)]
pub struct Greedy;

impl Solver for Greedy {
    fn name(&self) -> String {
        "greedy".into()
    }

    fn solve(&self, scenario: &Scenario, _seed: u64) -> Result<Solution, SolveError> {
        let mut env = Env::new(scenario);
        greedy_episode(&mut env);
        Ok(env.solution())
    }
}

/// Greedy's rule for one step, by its plain definition: the feasible pair with the largest
/// val_j^t * p_ij (ties: the first in UAV-major order), `None` when none is feasible. A scan
/// of every pair; [`greedy_episode`] plays the same steps incrementally.
pub fn greedy_step(env: &Env) -> Option<Pair> {
    let v = env.scenario().n_targets();
    let feasible = env.mask().iter().enumerate().filter(|(_, f)| **f);
    largest_gain(
        env,
        feasible.map(|(k, _)| Pair {
            uav: k / v,
            target: k % v,
        }),
    )
}

/// Of `pairs`, the one with the largest marginal return; ties: the first.
pub(crate) fn largest_gain(env: &Env, pairs: impl IntoIterator<Item = Pair>) -> Option<Pair> {
    let mut choice: Option<(f64, Pair)> = None;
    for pair in pairs {
        let gain = env.marginal_return(pair);
        if choice.is_none_or(|(g, _)| gain > g) {
            choice = Some((gain, pair));
        }
    }
    choice.map(|(_, pair)| pair)
}

/// Plays the episode to its end, each step taking the largest marginal return; returns the
/// episode's return.
pub fn greedy_episode(env: &mut Env) -> f64 {
    let s = env.scenario();
    let nv = s.n_targets();
    let mut best: Vec<Option<usize>> = (0..nv).map(|j| best_uav(env, j)).collect();
    let mut total = 0.0;
    loop {
        let value = env.value_left();
        let mut choice: Option<(f64, Pair)> = None;
        for (j, b) in best.iter().enumerate() {
            let Some(i) = *b else { continue };
            let gain = value[j] * s.p(i, j);
            let pair = Pair { uav: i, target: j };
            let better = match choice {
                None => true,
                Some((g, c)) => gain > g || (gain == g && (i, j) < (c.uav, c.target)),
            };
            if better {
                choice = Some((gain, pair));
            }
        }
        let Some((_, pair)) = choice else { break };
        total += env.step(pair).expect("the best pair is feasible");
        let i = pair.uav;
        let p = s.p_row(i);
        for (j, b) in best.iter_mut().enumerate() {
            let feasible = env.is_feasible(Pair { uav: i, target: j });
            match *b {
                Some(k) if k == i && !feasible => *b = best_uav(env, j),
                Some(k) if k == i => {}
                Some(k) if feasible && (p[j] > s.p(k, j) || (p[j] == s.p(k, j) && i < k)) => {
                    *b = Some(i)
                }
                None if feasible => *b = Some(i),
                _ => {}
            }
        }
    }
    total
}

/// The feasible UAV with the largest p on target `j` (the first one on ties).
fn best_uav(env: &Env, j: usize) -> Option<usize> {
    let s = env.scenario();
    let mut best: Option<usize> = None;
    for i in 0..s.n_uavs() {
        if env.is_feasible(Pair { uav: i, target: j }) && best.is_none_or(|k| s.p(i, j) > s.p(k, j))
        {
            best = Some(i);
        }
    }
    best
}
