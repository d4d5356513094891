//! Greedy maximum marginal return: the feasible pair with the largest val_j^t * p_ij.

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

/// Plays the episode to its end, each step taking the largest marginal return (ties: the
/// first pair in UAV-major order); returns the episode's return.
pub fn greedy_episode(env: &mut Env) -> f64 {
    let s = env.scenario();
    let nv = s.n_targets();
    let mut total = 0.0;
    while !env.is_done() {
        let value = env.value_left();
        let mut best = (f64::NEG_INFINITY, 0);
        for (i, mask_row) in env.mask().chunks_exact(nv).enumerate() {
            for ((j, &feasible), &p) in mask_row.iter().enumerate().zip(s.p_row(i)) {
                let gain = value[j] * p;
                if feasible && gain > best.0 {
                    best = (gain, i * nv + j);
                }
            }
        }
        total += env
            .step(Pair {
                uav: best.1 / nv,
                target: best.1 % nv,
            })
            .expect("the best pair is feasible");
    }
    total
}
