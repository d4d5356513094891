//! RL greedy and RL sampling (K) (Sec. 3.3), as solvers.
//!
//! Both run under no-grad with batch norm in evaluation mode. Sampling plays its K rollouts
//! as one batch: one forward pass per step for all K.

use std::sync::Mutex;

use uav_model::sim::EnvBatch;
use uav_model::{Scenario, Solution, effectiveness};
use uav_solvers::{SolveError, Solver};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::policy::{BatchInput, Policy, pairs_of, sample_pairs};

/// How the decoder picks each step's pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Decoding {
    /// The most probable pair.
    Greedy,
    /// K sampled rollouts, the best kept.
    Sample(usize),
}

/// A trained policy used as a solver. The policy sits behind a mutex because libtorch
/// tensors may not be shared between threads.
pub struct RlSolver {
    pub policy: Mutex<Policy>,
    pub decoding: Decoding,
}

impl Solver for RlSolver {
    fn name(&self) -> String {
        match self.decoding {
            Decoding::Greedy => "rl-greedy".into(),
            Decoding::Sample(k) => format!("rl-sample-{k}"),
        }
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let policy = self.policy.lock().map_err(|_| SolveError {
            method: self.name(),
            message: "the policy's lock is poisoned".into(),
        })?;
        Ok(decode(&policy, scenario, self.decoding, seed))
    }
}

/// Plays the decoder's rollouts and returns the best solution.
pub fn decode(policy: &Policy, scenario: &Scenario, decoding: Decoding, seed: u64) -> Solution {
    let k = match decoding {
        Decoding::Greedy => 1,
        Decoding::Sample(k) => k.max(1),
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut batch = EnvBatch::repeat(scenario, k);
    let mut input = BatchInput::default();
    let mut rewards = vec![0.0; k];
    tch::no_grad(|| {
        while !batch.all_done() {
            let (x, m) = input.tensors(&batch, policy.device);
            let log_p = policy.net.log_probs(&x, &m, false);
            let actions = match decoding {
                Decoding::Greedy => pairs_of(&log_p.argmax(-1, false), scenario.n_targets()),
                Decoding::Sample(_) => sample_pairs(&log_p.exp(), scenario.n_targets(), &mut rng),
            };
            batch
                .step(&actions, &mut rewards)
                .expect("the policy picks feasible pairs");
        }
    });
    batch
        .envs()
        .iter()
        .map(|e| e.solution())
        .max_by(|a, b| effectiveness(scenario, a).total_cmp(&effectiveness(scenario, b)))
        .expect("at least one rollout")
}
