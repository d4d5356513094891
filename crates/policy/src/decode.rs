//! RL greedy and RL sampling (K) (Sec. 3.3), multi-start greedy (K) and greedy in K
//! symmetric views (augmentation), as solvers.
//!
//! All run under no-grad with batch norm in evaluation mode. Sampling, multi-start and
//! augmentation play their K rollouts as one batch: one forward pass per step for all K.
//! Multi-start forces rollout j to start with the policy's j-th most probable feasible first
//! pair and goes on greedily, so its K rollouts are K distinct greedy solutions.
//! Augmentation writes rollout j's positions in view j ([`View`]: the instance reflected or
//! turned, every distance the same), so the policy sees K orientations of one instance and
//! its K greedy rollouts differ where its choices depend on the orientation.

use std::collections::HashMap;
use std::path::PathBuf;
use std::sync::Mutex;

use tch::{Device, Tensor};
use uav_model::sim::{EnvBatch, Pair, View};
use uav_model::{Scenario, Solution, effectiveness};
pub use uav_solvers::Decoding;
use uav_solvers::{BuildError, BuildRl, Method, SolveError, Solver, best_first};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::policy::{BatchInput, Policy, Precision, pairs_of, sample_index, sizes_in_order};

/// A trained policy used as a solver. The policy sits behind a mutex because libtorch
/// tensors may not be shared between threads.
pub struct RlSolver {
    pub policy: Mutex<Policy>,
    pub decoding: Decoding,
}

impl RlSolver {
    fn locked(&self) -> Result<std::sync::MutexGuard<'_, Policy>, SolveError> {
        self.policy.lock().map_err(|_| SolveError {
            method: self.name(),
            message: "the policy's lock is poisoned".into(),
        })
    }
}

impl Solver for RlSolver {
    fn name(&self) -> String {
        Method::rl(self.decoding).name()
    }

    fn solve(&self, scenario: &Scenario, seed: u64) -> Result<Solution, SolveError> {
        let policy = self.locked()?;
        Ok(decode(&policy, scenario, self.decoding, seed))
    }

    fn batches(&self) -> bool {
        true
    }

    fn solve_batch(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Solution>, SolveError> {
        let policy = self.locked()?;
        Ok(decode_batch(&policy, scenarios, self.decoding, seeds))
    }

    fn candidates_batch(
        &self,
        scenarios: &[&Scenario],
        seeds: &[u64],
    ) -> Result<Vec<Vec<Solution>>, SolveError> {
        let policy = self.locked()?;
        Ok(decode_candidates_batch(
            &policy,
            scenarios,
            self.decoding,
            seeds,
        ))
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

/// The policy in memory as the source of the RL methods: each decoder gets a copy of its
/// weights as they are now ([`Policy::decoding_copy`]). What an RL teacher is built from.
pub struct PolicyInMemory<'a>(pub &'a Policy);

impl BuildRl for PolicyInMemory<'_> {
    fn build_rl(&self, decoding: Decoding) -> Result<Box<dyn Solver>, BuildError> {
        let policy = self.0.decoding_copy().map_err(|e| BuildError {
            method: Method::rl(decoding).name(),
            message: format!("copying the policy: {e}"),
        })?;
        Ok(Box::new(RlSolver {
            policy: Mutex::new(policy),
            decoding,
        }))
    }
}

/// Plays the decoder's rollouts on one scenario and returns the best solution: a batch of
/// one ([`decode_batch`]).
pub fn decode(policy: &Policy, scenario: &Scenario, decoding: Decoding, seed: u64) -> Solution {
    decode_batch(policy, &[scenario], decoding, &[seed])
        .pop()
        .expect("one solution")
}

/// Decodes many scenarios at once, returning each one's best solution in order.
///
/// Scenarios of one size step together: one forward pass per step for the rollouts of every
/// instance that have a choice to make. A finished rollout is left out of the batch, and one
/// with a single feasible pair takes it (both decoders would pick it with probability 1), so
/// neither costs a forward pass. Scenarios of different sizes are decoded size by size.
///
/// Each instance decodes as it would alone:
/// - it draws from its own stream (its seed);
/// - in the automatic precision it runs in the number format its own rollouts' rows would
///   choose (a second forward pass where the instances of a step differ).
///
/// So the plans are those of [`decode`] one by one, up to the last bits of libtorch's
/// arithmetic over a larger batch.
///
/// The instances of a size step together in chunks of at most [`MAX_BATCH_ROWS`] (state,
/// pair) rows per forward pass, at least one instance each: past that size a pass no longer
/// gets cheaper per row on CPU.
pub fn decode_batch(
    policy: &Policy,
    scenarios: &[&Scenario],
    decoding: Decoding,
    seeds: &[u64],
) -> Vec<Solution> {
    decode_rollouts_batch(policy, scenarios, decoding, seeds)
        .into_iter()
        .map(|rollouts| {
            rollouts
                .into_iter()
                .max_by(|a, b| a.0.total_cmp(&b.0))
                .expect("at least one rollout")
                .1
        })
        .collect()
}

/// Every scenario's distinct rollouts, best first, the first being [`decode_batch`]'s
/// solution: what `+polish` starts from.
pub fn decode_candidates_batch(
    policy: &Policy,
    scenarios: &[&Scenario],
    decoding: Decoding,
    seeds: &[u64],
) -> Vec<Vec<Solution>> {
    decode_rollouts_batch(policy, scenarios, decoding, seeds)
        .into_iter()
        // Reversed: among equal E, decode_batch keeps the last rollout.
        .map(|rollouts| best_first(rollouts.into_iter().rev()))
        .collect()
}

/// Every scenario's rollouts in order, each with its E ([`decode_batch`]'s batching).
fn decode_rollouts_batch(
    policy: &Policy,
    scenarios: &[&Scenario],
    decoding: Decoding,
    seeds: &[u64],
) -> Vec<Vec<(f64, Solution)>> {
    assert_eq!(scenarios.len(), seeds.len(), "one seed per scenario");
    let sizes = sizes_in_order(scenarios.iter().map(|s| (s.n_uavs(), s.n_targets())));
    let mut out: Vec<Option<Vec<(f64, Solution)>>> = vec![None; scenarios.len()];
    for size in sizes {
        let members: Vec<usize> = (0..scenarios.len())
            .filter(|&i| (scenarios[i].n_uavs(), scenarios[i].n_targets()) == size)
            .collect();
        let rows = decoding.rollouts() * size.0 * size.1;
        for chunk in members.chunks((MAX_BATCH_ROWS / rows).max(1)) {
            let group: Vec<&Scenario> = chunk.iter().map(|&i| scenarios[i]).collect();
            let group_seeds: Vec<u64> = chunk.iter().map(|&i| seeds[i]).collect();
            let rollouts = decode_one_size(policy, &group, decoding, &group_seeds);
            for (&i, rollouts) in chunk.iter().zip(rollouts) {
                out[i] = Some(rollouts);
            }
        }
    }
    out.into_iter()
        .map(|s| s.expect("every scenario decoded"))
        .collect()
}

/// The most (state, pair) rows a batched forward pass starts with. On this project's
/// 2-core CPU, batches of a few thousand rows decode fastest per instance: rl-greedy at
/// 50x10 is 1.4x faster than one by one at 1000 rows, 1.7x at 2000, 1.4x at 4000 and 1.1x at
/// 10000; rl-sample-10 at 10x3 is 1.1x at 1500 to 3000 rows and 0.7x at 6000
/// (`orchestrator bench decode --batch ...`).
pub const MAX_BATCH_ROWS: usize = 2048;

/// [`decode_rollouts_batch`] of scenarios that all have the same size.
fn decode_one_size(
    policy: &Policy,
    scenarios: &[&Scenario],
    decoding: Decoding,
    seeds: &[u64],
) -> Vec<Vec<(f64, Solution)>> {
    let n = scenarios.len();
    let n_targets = scenarios[0].n_targets();
    let pairs = scenarios[0].n_uavs() * n_targets;
    let pair_at = |flat: usize| Pair {
        uav: flat / n_targets,
        target: flat % n_targets,
    };
    let mut input = BatchInput::default();
    // Each instance's rollouts, and the pair each is forced to start with (multi-start).
    let starts: Vec<Vec<Option<Pair>>> = match decoding {
        Decoding::MultiStart(k) => first_pairs(policy, scenarios, k)
            .into_iter()
            .map(|f| match f.is_empty() {
                true => vec![None],
                false => f.into_iter().map(Some).collect(),
            })
            .collect(),
        _ => vec![vec![None; decoding.rollouts()]; n],
    };
    let owner: Vec<usize> = (0..n)
        .flat_map(|i| std::iter::repeat_n(i, starts[i].len()))
        .collect();
    let forced: Vec<Option<Pair>> = starts.iter().flatten().copied().collect();
    let mut rngs: Vec<ChaCha8Rng> = seeds
        .iter()
        .map(|&s| ChaCha8Rng::seed_from_u64(s))
        .collect();
    // Each rollout's view: its turn among its instance's rollouts under `rl-augment`, the
    // plane as it is otherwise.
    let views: Vec<View> = match decoding {
        Decoding::Augment(_) => starts
            .iter()
            .flat_map(|rollouts| (0..rollouts.len()).map(View::nth))
            .collect(),
        _ => vec![View::default(); owner.len()],
    };
    let mut batch = EnvBatch::new(owner.iter().map(|&i| scenarios[i])).in_views(&views);
    let mut rewards = vec![0.0; owner.len()];
    let mut actions = vec![pair_at(0); owner.len()];
    let mut open: Vec<Vec<usize>> = vec![Vec::new(); n];
    // Each open rollout's stand-in (the first of its instance in the same state), and each
    // stand-in's row in the forward pass.
    let mut same_as = vec![0; owner.len()];
    let mut row_of = vec![0; owner.len()];
    let mut first_step = true;
    while !batch.all_done() {
        open.iter_mut().for_each(Vec::clear);
        for (r, env) in batch.envs().iter().enumerate() {
            match (forced[r].filter(|_| first_step), env.n_feasible()) {
                (_, 0) => {}
                (Some(p), _) => actions[r] = p,
                (None, 1) => actions[r] = pair_at(env.mask().iter().position(|&f| f).expect("one")),
                (None, _) => open[owner[r]].push(r),
            }
        }
        first_step = false;
        let distinct = distinct_states(&batch, &open, &mut same_as);
        for_each_precision(
            policy,
            &batch,
            &distinct,
            &mut input,
            |members, rows, log_p| {
                for (k, &r) in rows.iter().enumerate() {
                    row_of[r] = k;
                }
                match decoding {
                    Decoding::Greedy | Decoding::MultiStart(_) | Decoding::Augment(_) => {
                        let picked = pairs_of(&log_p.argmax(-1, false), n_targets);
                        for &i in members {
                            for &r in &open[i] {
                                actions[r] = picked[row_of[same_as[r]]];
                            }
                        }
                    }
                    Decoding::Sample(_) => {
                        let probs = float_rows(&log_p.exp());
                        for &i in members {
                            for &r in &open[i] {
                                let k = row_of[same_as[r]];
                                let p = &probs[k * pairs..(k + 1) * pairs];
                                actions[r] = pair_at(sample_index(p, &mut rngs[i]));
                            }
                        }
                    }
                }
            },
        );
        batch
            .step(&actions, &mut rewards)
            .expect("the policy picks feasible pairs");
    }
    let mut envs = batch.envs().iter();
    starts
        .iter()
        .zip(scenarios)
        .map(|(rollouts, s)| {
            envs.by_ref()
                .take(rollouts.len())
                .map(|e| {
                    let solution = e.solution();
                    (effectiveness(s, &solution), solution)
                })
                .collect()
        })
        .collect()
}

/// The rollouts of `open[i]` in distinct states, for each instance i, and `same_as[r]`: the
/// first rollout of its instance in the state of rollout r.
///
/// Rollouts of an instance that took the same actions in the same order, and see it in the
/// same view, are in the same state (the environment is deterministic), so the policy gives
/// them the same probabilities and runs once for all of them. Sampling with K rollouts starts all K in
/// one state, and a confident policy keeps many together for several steps. Each rollout
/// still draws from its instance's stream in its own turn, so the plans are those of one
/// forward pass per rollout, up to the last bits of libtorch's arithmetic over a batch of
/// another size.
fn distinct_states(
    batch: &EnvBatch,
    open: &[Vec<usize>],
    same_as: &mut [usize],
) -> Vec<Vec<usize>> {
    let envs = batch.envs();
    let mut first: HashMap<(View, &[Pair]), usize> = HashMap::new();
    open.iter()
        .map(|rollouts| {
            first.clear();
            let mut distinct = Vec::new();
            for &r in rollouts {
                let state = (batch.view(r), envs[r].actions());
                let stand_in = *first.entry(state).or_insert_with(|| {
                    distinct.push(r);
                    r
                });
                same_as[r] = stand_in;
            }
            distinct
        })
        .collect()
}

/// Runs the policy on the rollouts `open[i]` of every instance i that has some, in the
/// number format each instance's rows would choose alone (a pass per format that occurs),
/// and hands `f` the pass's instances, rollouts and log-probabilities (one row per rollout,
/// in that order).
fn for_each_precision(
    policy: &Policy,
    batch: &EnvBatch,
    open: &[Vec<usize>],
    input: &mut BatchInput,
    mut f: impl FnMut(&[usize], &[usize], Tensor),
) {
    let pairs = batch.envs().first().map_or(0, |e| e.mask().len());
    for bf16 in [false, true] {
        let members: Vec<usize> = (0..open.len())
            .filter(|&i| {
                !open[i].is_empty() && policy.uses_bf16((open[i].len() * pairs) as i64) == bf16
            })
            .collect();
        if members.is_empty() {
            continue;
        }
        // Only the rollouts with a choice to make are written and passed.
        let rows: Vec<usize> = members.iter().flat_map(|&i| open[i].clone()).collect();
        let (x, m) = input.tensors_of(batch, &rows, policy.device);
        f(&members, &rows, policy.infer_log_probs_in(&x, &m, bf16));
    }
}

/// A tensor's values as f32, row after row.
fn float_rows(t: &Tensor) -> Vec<f32> {
    Vec::<f32>::try_from(
        t.to_kind(tch::Kind::Float)
            .reshape([-1])
            .to_device(Device::Cpu),
    )
    .expect("float values")
}

/// Each scenario's first pairs for multi-start: the `k` feasible pairs of highest
/// probability under the policy at the initial state, most probable first (all feasible
/// ones where there are fewer, none where there is none). The scenarios are all of one size.
pub fn first_pairs(policy: &Policy, scenarios: &[&Scenario], k: usize) -> Vec<Vec<Pair>> {
    let n_targets = scenarios[0].n_targets();
    let size = |s: &Scenario| (s.n_uavs(), s.n_targets());
    assert!(
        scenarios.iter().all(|s| size(s) == size(scenarios[0])),
        "first_pairs takes scenarios of one size"
    );
    let batch = EnvBatch::new(scenarios.iter().copied());
    let open: Vec<Vec<usize>> = batch
        .envs()
        .iter()
        .enumerate()
        .map(|(r, e)| {
            if e.n_feasible() > 0 {
                vec![r]
            } else {
                Vec::new()
            }
        })
        .collect();
    let mut out = vec![Vec::new(); scenarios.len()];
    let mut input = BatchInput::default();
    for_each_precision(policy, &batch, &open, &mut input, |members, _, log_p| {
        let pairs = log_p.size()[1];
        let (values, indices) = log_p.topk(k.min(pairs as usize) as i64, -1, true, true);
        let values = float_rows(&values);
        let picked = pairs_of(&indices, n_targets);
        let per = values.len() / members.len();
        for (j, &i) in members.iter().enumerate() {
            out[i] = (j * per..(j + 1) * per)
                .filter(|&c| values[c].is_finite())
                .map(|c| picked[c])
                .collect();
        }
    });
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::generator::{GeneratorConfig, generate};

    #[test]
    fn rollouts_that_took_the_same_actions_share_one_forward_pass() {
        let a = generate(&GeneratorConfig::paper(6, 3), 1);
        let b = generate(&GeneratorConfig::paper(6, 3), 2);
        let mut batch = EnvBatch::new([&a, &a, &a, &a, &b, &b]);
        let feasible = |r: usize, batch: &EnvBatch| -> Vec<Pair> {
            let env = &batch.envs()[r];
            let n = env.scenario().n_targets();
            (0..env.mask().len())
                .filter(|&k| env.mask()[k])
                .map(|k| Pair {
                    uav: k / n,
                    target: k % n,
                })
                .collect()
        };
        let p = feasible(0, &batch)[0];
        let q = *feasible(0, &batch)
            .iter()
            .find(|q| q.uav != p.uav && q.target != p.target)
            .expect("a pair of another UAV and target");
        // Instance a: rollouts 0, 1 and 3 take p then q, rollout 2 takes q then p (the same
        // pairs in another order, which counts as another state). Instance b's rollouts 4
        // and 5 take the same pairs.
        let mut rewards = vec![0.0; 6];
        for (x, y) in [(p, q), (q, p)] {
            let b_pair = feasible(4, &batch)[0];
            let actions = [x, x, y, x, b_pair, b_pair];
            batch.step(&actions, &mut rewards).unwrap();
        }
        let open = vec![vec![0, 1, 2, 3], vec![4, 5]];
        let mut same_as = vec![usize::MAX; 6];
        let distinct = distinct_states(&batch, &open, &mut same_as);
        assert_eq!(distinct, [vec![0, 2], vec![4]]);
        assert_eq!(same_as, [0, 0, 2, 0, 4, 4]);
        // A rollout of one instance never stands in for another instance's.
        let distinct = distinct_states(&batch, &[vec![1], vec![5]], &mut same_as);
        assert_eq!(distinct, [vec![1], vec![5]]);
    }
}
