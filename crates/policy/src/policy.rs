//! A policy and its critic on one device, with safetensors checkpoints.
//!
//! A checkpoint is one `.safetensors` file: the policy's tensors under `policy.`, the
//! critic's under `critic.` (PyTorch-style dotted names, batch-norm running statistics
//! included) and the network sizes as the int64 tensor `config` = [hidden, stacks, heads,
//! ff], so `safetensors.torch.load_file` opens it as it is.

use std::path::Path;

use tch::{Device, Kind, Tensor, nn};
use uav_model::sim::{Env, EnvBatch, FEATURES, FeatureScale, Pair};

use crate::network::{CriticNet, NetworkConfig, PolicyNet};

/// Errors of the policy crate.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{path}: {message}")]
    Checkpoint { path: String, message: String },
    #[error(transparent)]
    Torch(#[from] tch::TchError),
}

pub struct Policy {
    pub config: NetworkConfig,
    pub device: Device,
    pub policy_vs: nn::VarStore,
    pub critic_vs: nn::VarStore,
    pub net: PolicyNet,
    pub critic: CriticNet,
}

impl Policy {
    /// A freshly initialized policy and critic.
    pub fn new(config: NetworkConfig, device: Device) -> Self {
        let policy_vs = nn::VarStore::new(device);
        let critic_vs = nn::VarStore::new(device);
        let net = PolicyNet::new(policy_vs.root(), &config);
        let critic = CriticNet::new(critic_vs.root(), &config);
        Policy {
            config,
            device,
            policy_vs,
            critic_vs,
            net,
            critic,
        }
    }

    /// A fresh policy whose initial weights are drawn from `seed`.
    pub fn seeded(config: NetworkConfig, device: Device, seed: u64) -> Self {
        tch::manual_seed(seed as i64);
        Policy::new(config, device)
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PolicyError> {
        let c = self.config;
        let mut named: Vec<(String, Tensor)> = vec![(
            "config".into(),
            Tensor::from_slice(&[c.hidden, c.stacks, c.heads, c.ff]),
        )];
        for (prefix, vs) in [("policy", &self.policy_vs), ("critic", &self.critic_vs)] {
            let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
            vars.sort_by(|a, b| a.0.cmp(&b.0));
            named.extend(
                vars.into_iter()
                    .map(|(n, t)| (format!("{prefix}.{n}"), t.to_device(Device::Cpu))),
            );
        }
        Tensor::write_safetensors(&named, path.as_ref())?;
        Ok(())
    }

    pub fn load(path: impl AsRef<Path>, device: Device) -> Result<Self, PolicyError> {
        let path = path.as_ref();
        let err = |message: String| PolicyError::Checkpoint {
            path: path.display().to_string(),
            message,
        };
        let tensors = Tensor::read_safetensors(path).map_err(|e| err(e.to_string()))?;
        let get = |name: &str| tensors.iter().find(|(n, _)| n == name).map(|(_, t)| t);
        let config = get("config")
            .ok_or_else(|| err("no `config` tensor: not a policy checkpoint".into()))?;
        let sizes = Vec::<i64>::try_from(config).map_err(|e| err(e.to_string()))?;
        let [hidden, stacks, heads, ff] = sizes[..] else {
            return Err(err(format!(
                "`config` has {} entries, expected 4",
                sizes.len()
            )));
        };
        let policy = Policy::new(
            NetworkConfig {
                hidden,
                stacks,
                heads,
                ff,
            },
            device,
        );
        tch::no_grad(|| -> Result<(), PolicyError> {
            for (prefix, vs) in [("policy", &policy.policy_vs), ("critic", &policy.critic_vs)] {
                for (name, mut var) in vs.variables() {
                    let src = get(&format!("{prefix}.{name}"))
                        .ok_or_else(|| err(format!("missing tensor `{prefix}.{name}`")))?;
                    if src.size() != var.size() {
                        return Err(err(format!(
                            "`{prefix}.{name}` has shape {:?}, expected {:?}",
                            src.size(),
                            var.size()
                        )));
                    }
                    var.copy_(&src.to_device(device).to_kind(var.kind()));
                }
            }
            Ok(())
        })?;
        Ok(policy)
    }
}

/// The features of one environment as a `[1, U, V, 12]` tensor and its mask `[1, U * V]`.
pub fn state_tensors(
    env: &Env,
    scale: &FeatureScale,
    buf: &mut Vec<f32>,
    device: Device,
) -> (Tensor, Tensor) {
    let s = env.scenario();
    let (u, v) = (s.n_uavs() as i64, s.n_targets() as i64);
    buf.resize((u * v) as usize * FEATURES, 0.0);
    env.write_features(scale, buf);
    let x = Tensor::from_slice(buf)
        .view([1, u, v, FEATURES as i64])
        .to_device(device);
    let mask = Tensor::from_slice(env.mask())
        .view([1, u * v])
        .to_device(device);
    (x, mask)
}

/// Reusable buffers that turn a batch of environments of one N_U x N_V into the network's
/// input `[B, U, V, 12]` and mask `[B, U * V]`.
#[derive(Debug, Default)]
pub struct BatchInput {
    features: Vec<f32>,
    mask: Vec<bool>,
}

impl BatchInput {
    pub fn tensors(&mut self, batch: &EnvBatch, device: Device) -> (Tensor, Tensor) {
        let b = batch.len();
        let s = batch.envs()[0].scenario();
        let (u, v) = (s.n_uavs(), s.n_targets());
        self.features.resize(b * u * v * FEATURES, 0.0);
        self.mask.resize(b * u * v, false);
        batch.write_features(&mut self.features);
        for (m, env) in self.mask.chunks_exact_mut(u * v).zip(batch.envs()) {
            m.copy_from_slice(env.mask());
        }
        let (b, u, v) = (b as i64, u as i64, v as i64);
        let x = Tensor::from_slice(&self.features)
            .view([b, u, v, FEATURES as i64])
            .to_device(device);
        let mask = Tensor::from_slice(&self.mask)
            .view([b, u * v])
            .to_device(device);
        (x, mask)
    }
}

/// Flat pair indices (UAV-major, one per row of a batch) back to pairs.
pub fn pairs_of(indices: &Tensor, n_targets: usize) -> Vec<Pair> {
    let flat =
        Vec::<i64>::try_from(indices.reshape([-1]).to_device(Device::Cpu)).expect("int64 indices");
    flat.iter()
        .map(|&k| Pair {
            uav: k as usize / n_targets,
            target: k as usize % n_targets,
        })
        .collect()
}

/// One pair per row of `probs` `[B, A]`, drawn from `rng`: sampling on the Rust side keeps
/// each decoder's draws its own, whatever else uses libtorch's global generator meanwhile
/// (parallel solves share it).
pub fn sample_pairs(probs: &Tensor, n_targets: usize, rng: &mut impl rand::Rng) -> Vec<Pair> {
    let a = probs.size()[1] as usize;
    let flat = Vec::<f32>::try_from(
        probs
            .to_kind(tch::Kind::Float)
            .reshape([-1])
            .to_device(Device::Cpu),
    )
    .expect("float probabilities");
    flat.chunks_exact(a)
        .map(|row| {
            let total: f64 = row.iter().map(|&p| p as f64).sum();
            let mut left = rng.random::<f64>() * total;
            // The last pair with positive probability catches rounding at the top end.
            let mut pick = row.iter().rposition(|&p| p > 0.0).unwrap_or(0);
            for (k, &p) in row.iter().enumerate() {
                if p > 0.0 && left < p as f64 {
                    pick = k;
                    break;
                }
                left -= p as f64;
            }
            Pair {
                uav: pick / n_targets,
                target: pick % n_targets,
            }
        })
        .collect()
}

/// Probabilities of every pair, for inspection and tests.
pub fn probabilities(policy: &Policy, x: &Tensor, mask: &Tensor) -> Tensor {
    tch::no_grad(|| {
        policy
            .net
            .log_probs(x, mask, false)
            .exp()
            .to_kind(Kind::Float)
    })
}
