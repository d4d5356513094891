//! Many environments stepped at once, across threads.

use rayon::prelude::*;

use super::env::{Env, InfeasibleAction, Pair};
use super::features::{FEATURES, FeatureScale, View};
use crate::Scenario;

/// A batch of environments, each on its own scenario (or the same one many times).
///
/// Steps and feature writes run in parallel on rayon's pool; each environment stays on
/// one thread per call, and nothing is allocated per step.
pub struct EnvBatch<'a> {
    envs: Vec<Env<'a>>,
    scales: Vec<FeatureScale>,
}

impl<'a> EnvBatch<'a> {
    pub fn new(scenarios: impl IntoIterator<Item = &'a Scenario>) -> Self {
        let (envs, scales) = scenarios
            .into_iter()
            .map(|s| (Env::new(s), FeatureScale::of(s)))
            .unzip();
        EnvBatch { envs, scales }
    }

    /// The same batch with environment k's features written in `views[k]` (decoding an
    /// instance in several orientations: [`View`]).
    pub fn in_views(mut self, views: &[View]) -> Self {
        assert_eq!(views.len(), self.envs.len(), "one view per environment");
        for (scale, &view) in self.scales.iter_mut().zip(views) {
            *scale = scale.in_view(view);
        }
        self
    }

    /// The view environment k's features are written in.
    pub fn view(&self, k: usize) -> View {
        self.scales[k].view
    }

    /// `k` copies of one scenario (for sampling K rollouts as a batch).
    pub fn repeat(scenario: &'a Scenario, k: usize) -> Self {
        Self::new(std::iter::repeat_n(scenario, k))
    }

    pub fn len(&self) -> usize {
        self.envs.len()
    }

    pub fn is_empty(&self) -> bool {
        self.envs.is_empty()
    }

    pub fn envs(&self) -> &[Env<'a>] {
        &self.envs
    }

    pub fn envs_mut(&mut self) -> &mut [Env<'a>] {
        &mut self.envs
    }

    /// Every environment's episode is over.
    pub fn all_done(&self) -> bool {
        self.envs.iter().all(Env::is_done)
    }

    pub fn reset(&mut self) {
        self.envs.par_iter_mut().for_each(Env::reset);
    }

    /// Steps every environment that is not done with its action; `rewards[k]` gets the
    /// reward (0 for a finished environment, whose action is ignored).
    pub fn step(&mut self, actions: &[Pair], rewards: &mut [f64]) -> Result<(), InfeasibleAction> {
        assert_eq!(actions.len(), self.envs.len(), "one action per environment");
        assert_eq!(rewards.len(), self.envs.len(), "one reward per environment");
        self.envs
            .par_iter_mut()
            .zip(actions.par_iter())
            .zip(rewards.par_iter_mut())
            .try_for_each(|((env, &a), r)| {
                *r = if env.is_done() { 0.0 } else { env.step(a)? };
                Ok(())
            })
    }

    /// Writes every environment's features, back to back, into `out`. All environments
    /// must have the same N_U x N_V (the layout of one tensor).
    pub fn write_features(&self, out: &mut [f32]) {
        self.write_features_of(0..self.envs.len(), out);
    }

    /// Writes the features of the environments at `indices`, back to back, into `out` (all
    /// of one N_U x N_V): the rollouts still deciding, without the finished ones.
    pub fn write_features_at(&self, indices: &[usize], out: &mut [f32]) {
        self.write_features_by(indices.len(), |i| indices[i], out);
    }

    /// Writes the features of environments `range`, back to back, into `out` (all of one
    /// N_U x N_V).
    pub fn write_features_of(&self, range: std::ops::Range<usize>, out: &mut [f32]) {
        self.write_features_by(range.len(), |i| range.start + i, out);
    }

    /// Writes the features of environments `env(0) .. env(n - 1)` into `out`, each on one
    /// thread of rayon's pool.
    fn write_features_by(&self, n: usize, env: impl Fn(usize) -> usize + Sync, out: &mut [f32]) {
        if n == 0 {
            return;
        }
        let s = self.envs[env(0)].scenario();
        let size = s.n_uavs() * s.n_targets() * FEATURES;
        assert_eq!(out.len(), size * n, "feature buffer size");
        out.par_chunks_mut(size.max(1))
            .enumerate()
            .for_each(|(i, chunk)| {
                let k = env(i);
                self.envs[k].write_features(&self.scales[k], chunk)
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::DistanceModel;
    use crate::scenario::tests::two_by_two;

    #[test]
    fn batch_steps_match_single_steps() {
        let s = two_by_two(DistanceModel::Sequential);
        let mut batch = EnvBatch::repeat(&s, 3);
        let actions = [
            Pair { uav: 0, target: 0 },
            Pair { uav: 0, target: 1 },
            Pair { uav: 1, target: 1 },
        ];
        let mut rewards = [0.0; 3];
        batch.step(&actions, &mut rewards).unwrap();
        for (a, r) in actions.iter().zip(rewards) {
            let mut env = Env::new(&s);
            assert_eq!(env.step(*a).unwrap(), r);
        }
        let mut feats = vec![0.0; 3 * 4 * FEATURES];
        batch.write_features(&mut feats);
        let mut one = vec![0.0; 4 * FEATURES];
        batch.envs()[2].write_features(&FeatureScale::of(&s), &mut one);
        assert_eq!(&feats[8 * FEATURES..], &one[..]);
    }
}
