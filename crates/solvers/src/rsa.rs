//! RSA: the decision process with a uniformly random feasible pair at each step.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uav_model::sim::Env;
use uav_model::{Scenario, Solution};

use crate::{SolveError, Solver};

#[derive(Debug, Clone, Copy, Default)]
pub struct Rsa;

impl Solver for Rsa {
    fn name(&self) -> String {
        "rsa".into()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let mut env = Env::new(scenario);
        random_episode(&mut env, &mut ChaCha8Rng::seed_from_u64(seed));
        Ok(env.solution())
    }
}

/// Plays the episode to its end with uniformly random feasible actions; returns its return.
pub fn random_episode(env: &mut Env, rng: &mut impl Rng) -> f64 {
    let mut total = 0.0;
    while let Some(pair) = env.random_feasible(rng) {
        total += env.step(pair).expect("a pair from the mask is feasible");
    }
    total
}
