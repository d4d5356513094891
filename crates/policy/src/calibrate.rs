//! Calibration: each scale's own batch-norm statistics ([`crate::statistics`]), as the
//! learning pass normalized that scale's states.
//!
//! The policy plays generated training instances of the scale (every p mode and distance
//! model in turn, the training tasks' own generator and rollouts). Those states go through
//! evaluation passes of at most [`CHUNK_PAIRS`] (state, pair) rows, as learning chunks, in
//! a seeded random order; each pass records every batch norm's mean and variance in turn (a
//! layer's batch is normalized with its own statistics before the next layer sees it, as in
//! the learning pass), and a scale's statistics are the mean over its passes: what a running
//! average over the learning chunks of that scale alone would be.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};
use uav_model::DistanceModel;
use uav_model::generator::PMode;
use uav_plan::TrainConfig;

use crate::learn::{CHUNK_PAIRS, stack_live_states};
use crate::network::Norm;
use crate::policy::Policy;
use crate::rollout::play_chunk;
use crate::statistics::Statistics;

/// How a scale's statistics are estimated.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Calibration {
    /// Generated instances per scale: the p modes and distance models take turns over
    /// them, as over a training run's tasks.
    pub instances: u64,
    /// Sampled rollouts of each.
    pub rollouts: usize,
    /// The instances' and the rollouts' seed (a training file's `seed`: instance k of the
    /// scale is the scenario seed `seed * 1000003 + k`, the same stream as training tasks).
    pub seed: u64,
    /// The most (state, pair) rows of one recording pass, as of one learning chunk: the
    /// played states go through in passes of this size, in a seeded random order, and
    /// the statistics are the mean of the passes' batch statistics.
    pub max_pairs: usize,
}

impl Default for Calibration {
    fn default() -> Self {
        Calibration {
            instances: 24,
            rollouts: 8,
            seed: 31,
            max_pairs: CHUNK_PAIRS,
        }
    }
}

/// The statistics of `scale`'s states as `policy` plays them (in its inference precision,
/// with the statistics it has), estimated in f32 as [`Calibration`] says.
pub fn calibrate(policy: &Policy, scale: (usize, usize), calibration: &Calibration) -> Statistics {
    let config = TrainConfig {
        scales: vec![scale],
        p_modes: vec![PMode::Pair, PMode::Constant, PMode::Uav],
        distance_models: vec![DistanceModel::Sequential, DistanceModel::FromStart],
        samples_per_instance: calibration.rollouts.max(1),
        seed: calibration.seed,
        ..TrainConfig::default()
    };
    let bufs = play_chunk(policy, &config, 0..calibration.instances.max(1));
    let records: Vec<_> = bufs.iter().map(|b| b.record()).collect();
    let refs: Vec<_> = records.iter().collect();
    let (x, mask) = stack_live_states(&refs, Device::Cpu);
    let states = x.size()[0];
    // The states in a seeded random order, cut into passes of at most `max_pairs` rows;
    // the last, shorter pass is kept only where it is the only one.
    let per_pass = ((calibration.max_pairs / (scale.0 * scale.1)).max(1) as i64).min(states.max(1));
    let mut order: Vec<i64> = (0..states).collect();
    order.shuffle(&mut ChaCha8Rng::seed_from_u64(calibration.seed));
    let passes = (states / per_pass).max(1);
    let h = policy.config.hidden;
    let fresh = || -> Statistics {
        policy
            .net
            .norm_names()
            .iter()
            .map(|_| {
                (
                    Tensor::zeros([h], (Kind::Float, policy.device)),
                    Tensor::zeros([h], (Kind::Float, policy.device)),
                )
            })
            .collect()
    };
    let mut sum = fresh();
    tch::no_grad(|| {
        for pass in order.chunks(per_pass as usize).take(passes as usize) {
            let index = Tensor::from_slice(pass);
            let recorded = fresh();
            let _ = policy.net.log_probs_norm(
                &x.index_select(0, &index).to_device(policy.device),
                &mask.index_select(0, &index).to_device(policy.device),
                Norm::Record(&recorded),
            );
            for ((mean, var), (m, v)) in sum.iter_mut().zip(&recorded) {
                *mean += m;
                *var += v;
            }
        }
    });
    sum.into_iter()
        .map(|(mean, var)| (mean / passes as f64, var / passes as f64))
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::NetworkConfig;

    fn small() -> Policy {
        Policy::seeded(
            NetworkConfig {
                hidden: 16,
                stacks: 1,
                heads: 2,
                ff: 32,
            },
            Device::Cpu,
            3,
        )
    }

    #[test]
    fn calibrated_statistics_are_the_batch_statistics_of_each_layer() {
        let policy = small();
        let calibration = Calibration {
            instances: 2,
            rollouts: 2,
            ..Calibration::default()
        };
        let stats = calibrate(&policy, (4, 3), &calibration);
        assert_eq!(stats.len(), policy.net.norm_names().len());
        // The first batch norm's input is the embedding plus its attention: its statistics
        // differ from the fresh running ones (0 and 1), and the variances are positive.
        for (mean, var) in &stats {
            assert!(var.min().double_value(&[]) > 0.0);
            assert!(mean.abs().max().double_value(&[]) > 0.0);
        }
        // The layers' own running statistics are left as they were.
        for (name, t) in policy.policy_vs.variables() {
            if name.ends_with("running_mean") {
                assert_eq!(t.abs().max().double_value(&[]), 0.0, "{name}");
            }
        }
    }

    #[test]
    fn every_played_state_counts_whatever_the_pass_size() {
        let policy = small();
        let calibration = Calibration {
            instances: 2,
            rollouts: 2,
            ..Calibration::default()
        };
        let one_pass = calibrate(
            &policy,
            (4, 3),
            &Calibration {
                max_pairs: usize::MAX,
                ..calibration
            },
        );
        // One state (12 rows) a pass: the first batch norm sees each state's rows alone
        // (its input does not depend on another layer's normalization), and the mean of
        // the passes' means is the mean over every row of one pass.
        let per_state = calibrate(
            &policy,
            (4, 3),
            &Calibration {
                max_pairs: 12,
                ..calibration
            },
        );
        let (mean_all, var_all) = &one_pass[0];
        let (mean_states, var_states) = &per_state[0];
        assert!(mean_all.allclose(mean_states, 1e-4, 1e-5, false));
        // The variance within a state is not the variance over the states.
        assert!(!var_all.allclose(var_states, 1e-3, 1e-3, false));
    }
}
