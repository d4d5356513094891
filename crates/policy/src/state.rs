//! Where a training run stands, and its place in the checkpoint: the episode count and both
//! optimizers' moments, saved beside the weights so that `--resume` continues exactly.

use std::path::Path;

use tch::Tensor;
use uav_plan::{NetworkConfig, TrainConfig, TrainPrecision};

use crate::adam::Adam;
use crate::bf16::Bf16Copy;
use crate::policy::{Policy, PolicyError};

/// The checkpoint's tensor that holds the episodes done.
const EPISODE: &str = "train.episode";
/// ... and the one that holds the best validation ratio so far (with `keep = "best"`).
const BEST_RATIO: &str = "train.best_ratio";

/// Where a training run stands: episodes done and both optimizers' state. Saved in the
/// checkpoint (`train.episode`, `adam_policy.*`, `adam_critic.*`) beside the weights, so
/// `--resume` continues with the same moments and episode count.
pub struct TrainState {
    pub episode: usize,
    pub opt_policy: Adam,
    pub opt_critic: Adam,
    /// The bfloat16 copy the learning passes run on, with `precision = "bf16"`.
    pub bf16: Option<Bf16Copy>,
    /// The highest validation ratio so far, whose policy `keep = "best"` saved.
    pub best_ratio: Option<f64>,
}

impl TrainState {
    pub fn new(policy: &Policy, config: &TrainConfig) -> Self {
        TrainState {
            episode: 0,
            opt_policy: Adam::new(&policy.policy_vs, config.lr_policy),
            opt_critic: Adam::new(&policy.critic_vs, config.lr_critic),
            bf16: (config.precision == TrainPrecision::Bf16).then(|| Bf16Copy::new(policy)),
            best_ratio: None,
        }
    }

    /// A run's policy and state: resumed from the checkpoint `resume_from`, or fresh: the
    /// weights of `config.init_from` where it names a checkpoint (of `network`'s sizes),
    /// else drawn from `config.seed`.
    pub fn start(
        config: &TrainConfig,
        network: NetworkConfig,
        device: tch::Device,
        resume_from: Option<&Path>,
    ) -> Result<(Policy, Self), PolicyError> {
        Ok(match resume_from {
            Some(path) => {
                let mut policy = Policy::load(path, device)?;
                policy.scale_statistics.clear();
                let state = TrainState::resume(&policy, config, path)?;
                (policy, state)
            }
            None => {
                let policy = match &config.init_from {
                    Some(path) => {
                        let mut policy = Policy::load(path, device)?;
                        // Calibrated for the weights as they are: the first update makes
                        // them stale, and play must be what the learning pass recomputes.
                        policy.scale_statistics.clear();
                        if policy.config != network {
                            return Err(PolicyError::Checkpoint {
                                path: path.display().to_string(),
                                message: format!(
                                    "`init_from`: its network is {:?}, the run's {:?}",
                                    policy.config, network
                                ),
                            });
                        }
                        policy
                    }
                    None => Policy::seeded(network, device, config.seed),
                };
                let state = TrainState::new(&policy, config);
                (policy, state)
            }
        })
    }

    /// The state saved in the checkpoint at `path` (whose weights `policy` was loaded from).
    /// A checkpoint without one (a policy saved for inference only) is an error.
    pub fn resume(policy: &Policy, config: &TrainConfig, path: &Path) -> Result<Self, PolicyError> {
        let err = |message: String| PolicyError::Checkpoint {
            path: path.display().to_string(),
            message,
        };
        let tensors = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?;
        let get = |name: &str| tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t);
        let episode = get(EPISODE)
            .ok_or_else(|| err("no training state (`train.episode`): a policy saved for inference only cannot be resumed".into()))?
            .int64_value(&[0]);
        let mut state = TrainState::new(policy, config);
        state.episode = episode as usize;
        state.best_ratio = get(BEST_RATIO).map(|t| t.double_value(&[0]));
        state
            .opt_policy
            .load_state("adam_policy", get)
            .map_err(err)?;
        state
            .opt_critic
            .load_state("adam_critic", get)
            .map_err(err)?;
        Ok(state)
    }

    /// Saves `policy` with this state.
    pub fn save(&self, policy: &Policy, path: &Path) -> Result<(), PolicyError> {
        let mut extra = vec![(
            EPISODE.to_string(),
            Tensor::from_slice(&[self.episode as i64]),
        )];
        if let Some(best) = self.best_ratio {
            extra.push((BEST_RATIO.to_string(), Tensor::from_slice(&[best])));
        }
        extra.extend(self.opt_policy.state("adam_policy"));
        extra.extend(self.opt_critic.state("adam_critic"));
        policy.save_with(path, extra)
    }
}

/// The episodes a training checkpoint has done, without loading its weights.
pub fn episodes_done(path: &Path) -> Result<usize, PolicyError> {
    let err = |message: String| PolicyError::Checkpoint {
        path: path.display().to_string(),
        message,
    };
    let tensors = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?;
    let (_, t) = tensors
        .iter()
        .find(|(n, _)| n == EPISODE)
        .ok_or_else(|| err("no training state".into()))?;
    Ok(t.int64_value(&[0]) as usize)
}
