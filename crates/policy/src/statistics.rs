//! Batch-norm statistics per scale: what the decoders normalize a scale's states with.
//!
//! The learning pass normalizes with the statistics of its chunk, and a chunk holds one
//! scale's states, so every scale trains its own normalization. The running statistics a
//! checkpoint carries are one momentum average over all the scales a mixed run trained on,
//! which no scale's pass ever normalized with. Calibration re-estimates them for each scale
//! alone: the policy plays generated training instances of that scale (every p mode and
//! distance model in turn, the training tasks' own generator and rollouts). Those states go
//! through evaluation passes of at most [`CHUNK_PAIRS`] (state, pair) rows, as learning
//! chunks, in a seeded random order; each pass records every batch norm's mean and
//! variance in turn (a layer's batch is normalized with its own statistics before the next
//! layer sees it, as in the learning pass), and a scale's statistics are the mean over its
//! passes: what a running average over the learning chunks of that scale alone would be.
//!
//! A checkpoint stores them as `scale_statistics.{U}x{V}.{batch norm}.running_mean` and
//! `.running_var`; inference ([`crate::Policy::infer_log_probs`]) takes the statistics of
//! the state's scale where the checkpoint has them, its running statistics elsewhere.
//! Training never uses them: they describe the weights they were calibrated on, and
//! [`crate::TrainState::start`] drops them.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor};
use uav_model::DistanceModel;
use uav_model::generator::{Layout, PMode};
use uav_plan::TrainConfig;

use crate::learn::{CHUNK_PAIRS, stack_live_states};
use crate::network::Norm;
use crate::policy::Policy;
use crate::rollout::play_chunk;

/// One (mean, variance) per batch norm of the policy, in [`crate::PolicyNet::norm_names`]'
/// order.
pub type Statistics = Vec<(Tensor, Tensor)>;

/// Statistics by scale (UAVs, targets).
pub type ScaleStatistics = BTreeMap<(usize, usize), Statistics>;

/// The prefix of the statistics' tensor names in a checkpoint.
pub const PREFIX: &str = "scale_statistics";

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

/// `statistics` as named tensors for a checkpoint (on the CPU).
pub fn named(statistics: &ScaleStatistics, norm_names: &[String]) -> Vec<(String, Tensor)> {
    let mut out = Vec::new();
    for (&(u, v), layers) in statistics {
        for (name, (mean, var)) in norm_names.iter().zip(layers) {
            let base = format!("{PREFIX}.{u}x{v}.{name}");
            out.push((format!("{base}.running_mean"), mean.to_device(Device::Cpu)));
            out.push((format!("{base}.running_var"), var.to_device(Device::Cpu)));
        }
    }
    out
}

/// The statistics among a checkpoint's `tensors`: none where it has no tensor under
/// [`PREFIX`]; an error naming the tensor where a scale's name does not parse, one of its
/// batch norms is missing or a tensor has another size than `hidden`.
pub fn from_named(
    tensors: &[(String, Tensor)],
    norm_names: &[String],
    hidden: i64,
    device: Device,
) -> Result<ScaleStatistics, String> {
    let mut scales = Vec::new();
    for (name, _) in tensors {
        let Some(rest) = name.strip_prefix(&format!("{PREFIX}.")) else {
            continue;
        };
        let scale_name = rest.split('.').next().unwrap_or_default();
        let scale = Layout::Uniform.parse_scale(scale_name).ok_or_else(|| {
            format!("`{name}`: `{scale_name}` is not a scale (UAVsxTARGETS, for example 10x3)")
        })?;
        if !scales.contains(&scale) {
            scales.push(scale);
        }
    }
    let get = |name: &str| tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t);
    let mut out = ScaleStatistics::new();
    for (u, v) in scales {
        let mut layers = Vec::new();
        for norm in norm_names {
            let mut pair = Vec::new();
            for part in ["running_mean", "running_var"] {
                let name = format!("{PREFIX}.{u}x{v}.{norm}.{part}");
                let t = get(&name).ok_or_else(|| format!("missing tensor `{name}`"))?;
                if t.size() != [hidden] {
                    return Err(format!(
                        "`{name}` has shape {:?}, expected [{hidden}]",
                        t.size()
                    ));
                }
                pair.push(t.to_device(device).to_kind(Kind::Float));
            }
            let var = pair.pop().expect("two");
            layers.push((pair.pop().expect("two"), var));
        }
        out.insert((u, v), layers);
    }
    Ok(out)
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

    #[test]
    fn statistics_round_trip_through_named_tensors_and_bad_names_are_refused() {
        let policy = small();
        let names = policy.net.norm_names();
        let mut stats = ScaleStatistics::new();
        stats.insert(
            (4, 3),
            calibrate(
                &policy,
                (4, 3),
                &Calibration {
                    instances: 1,
                    rollouts: 2,
                    ..Calibration::default()
                },
            ),
        );
        let tensors = named(&stats, &names);
        assert_eq!(tensors.len(), 2 * names.len());
        let back = from_named(&tensors, &names, 16, Device::Cpu).unwrap();
        assert_eq!(back.keys().collect::<Vec<_>>(), vec![&(4, 3)]);
        for ((m0, v0), (m1, v1)) in stats[&(4, 3)].iter().zip(&back[&(4, 3)]) {
            assert!(m0.equal(m1) && v0.equal(v1));
        }
        let mut missing = named(&stats, &names);
        missing.pop();
        let e = from_named(&missing, &names, 16, Device::Cpu).unwrap_err();
        assert!(e.contains("missing tensor `scale_statistics.4x3."), "{e}");
        let mut bad = tensors;
        bad[0].0 = "scale_statistics.4by3.trunk.stack0.agent_wise.bn1.running_mean".into();
        let e = from_named(&bad, &names, 16, Device::Cpu).unwrap_err();
        assert!(e.contains("`4by3` is not a scale"), "{e}");
    }
}
