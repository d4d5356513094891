//! RL greedy and RL sampling (K) (Sec. 3.3), as solvers.
//!
//! Both run under no-grad with batch norm in evaluation mode. Sampling plays its K rollouts
//! as one batch: one forward pass per step for all K.

use std::path::PathBuf;
use std::sync::Mutex;

use tch::{Device, Tensor};
use uav_model::sim::{EnvBatch, Pair};
use uav_model::{Scenario, Solution, effectiveness};
pub use uav_solvers::Decoding;
use uav_solvers::{BuildError, BuildRl, Method, SolveError, Solver};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::policy::{BatchInput, Policy, Precision, pairs_of, sample_pairs};

/// A trained policy used as a solver. The policy sits behind a mutex because libtorch
/// tensors may not be shared between threads.
pub struct RlSolver {
    pub policy: Mutex<Policy>,
    pub decoding: Decoding,
}

impl Solver for RlSolver {
    fn name(&self) -> String {
        Method::rl(self.decoding).name()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let policy = self.policy.lock().map_err(|_| SolveError {
            method: self.name(),
            message: "the policy's lock is poisoned".into(),
        })?;
        Ok(decode(&policy, scenario, self.decoding, seed))
    }
}

/// A policy checkpoint as the source of the RL methods: what extends the method registry
/// of `uav-solvers` with the decoders.
#[derive(Debug, Clone)]
pub struct PolicyCheckpoint {
    pub path: PathBuf,
    pub device: Device,
    /// Inference number format.
    pub precision: Precision,
}

impl PolicyCheckpoint {
    /// The checkpoint at `path`, decoded on CPU in the automatic precision.
    pub fn cpu(path: impl Into<PathBuf>) -> Self {
        PolicyCheckpoint {
            path: path.into(),
            device: Device::Cpu,
            precision: Precision::Auto,
        }
    }
}

impl BuildRl for PolicyCheckpoint {
    fn build_rl(&self, decoding: Decoding) -> Result<Box<dyn Solver>, BuildError> {
        let err = |message: String| BuildError {
            method: Method::rl(decoding).name(),
            message,
        };
        if !self.path.exists() {
            return Err(err(format!("no checkpoint at {}", self.path.display())));
        }
        let mut policy = Policy::load(&self.path, self.device)
            .map_err(|e| err(format!("loading the policy: {e}")))?;
        policy
            .set_precision(self.precision)
            .map_err(|e| err(e.to_string()))?;
        Ok(Box::new(RlSolver {
            policy: Mutex::new(policy),
            decoding,
        }))
    }
}

/// Plays the decoder's rollouts and returns the best solution.
///
/// Each step runs the network only on the rollouts with a choice to make: a finished
/// rollout is left out of the batch and one with a single feasible pair takes it (both
/// decoders would pick it with probability 1), so neither costs a forward pass.
pub fn decode(policy: &Policy, scenario: &Scenario, decoding: Decoding, seed: u64) -> Solution {
    let k = match decoding {
        Decoding::Greedy => 1,
        Decoding::Sample(k) => k.max(1),
    };
    let n_targets = scenario.n_targets();
    let pair_at = |flat: usize| Pair {
        uav: flat / n_targets,
        target: flat % n_targets,
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut batch = EnvBatch::repeat(scenario, k);
    let mut input = BatchInput::default();
    let mut rewards = vec![0.0; k];
    let mut actions = vec![pair_at(0); k];
    while !batch.all_done() {
        let mut open = Vec::with_capacity(k);
        for (r, env) in batch.envs().iter().enumerate() {
            match env.n_feasible() {
                0 => {}
                1 => actions[r] = pair_at(env.mask().iter().position(|&f| f).expect("one")),
                _ => open.push(r),
            }
        }
        if !open.is_empty() {
            let (mut x, mut m) = input.tensors(&batch, policy.device);
            if open.len() < k {
                let rows: Vec<i64> = open.iter().map(|&r| r as i64).collect();
                let rows = Tensor::from_slice(&rows).to_device(policy.device);
                x = x.index_select(0, &rows);
                m = m.index_select(0, &rows);
            }
            let log_p = policy.infer_log_probs(&x, &m);
            let picked = match decoding {
                Decoding::Greedy => pairs_of(&log_p.argmax(-1, false), n_targets),
                Decoding::Sample(_) => sample_pairs(&log_p.exp(), n_targets, &mut rng),
            };
            for (&r, a) in open.iter().zip(picked) {
                actions[r] = a;
            }
        }
        batch
            .step(&actions, &mut rewards)
            .expect("the policy picks feasible pairs");
    }
    batch
        .envs()
        .iter()
        .map(|e| e.solution())
        .max_by(|a, b| effectiveness(scenario, a).total_cmp(&effectiveness(scenario, b)))
        .expect("at least one rollout")
}
