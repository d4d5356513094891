//! A policy and its critic on one device, with safetensors checkpoints.
//!
//! A checkpoint is one `.safetensors` file: the policy's tensors under `policy.`, the
//! critic's under `critic.` (PyTorch-style dotted names, batch-norm running statistics
//! included) and the network sizes as the int64 tensor `config` = [hidden, stacks, heads,
//! ff], so `safetensors.torch.load_file` opens it as it is. A calibrated checkpoint also
//! has batch-norm statistics per scale under `scale_statistics.` ([`crate::statistics`]).

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use tch::{Device, Kind, Tensor, nn};
use uav_model::sim::{Env, EnvBatch, FEATURES, FeatureScale, Pair};

use crate::hardware::native_bf16;
use crate::network::{CriticNet, NetworkConfig, Norm, PolicyNet};
use crate::statistics::{self, ScaleStatistics};
use uav_plan::TrainPrecision;

/// Errors of the policy crate.
#[derive(Debug, thiserror::Error)]
pub enum PolicyError {
    #[error("{path}: {message}")]
    Checkpoint { path: String, message: String },
    #[error(transparent)]
    Torch(#[from] tch::TchError),
    /// Where the records come from failed (the fleet's transport).
    #[error("rollouts: {0}")]
    Source(String),
}

pub struct Policy {
    pub config: NetworkConfig,
    pub device: Device,
    pub policy_vs: nn::VarStore,
    pub critic_vs: nn::VarStore,
    pub net: PolicyNet,
    pub critic: CriticNet,
    precision: Precision,
    /// A bfloat16 copy of `net` for inference, made by [`Policy::set_precision`].
    half: Option<(nn::VarStore, PolicyNet)>,
    /// The batch-norm statistics inference uses at these scales instead of the running
    /// ones ([`crate::statistics`]); empty unless calibrated.
    pub scale_statistics: ScaleStatistics,
}

/// The number format of inference (training is always f32).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Precision {
    F32,
    Bf16,
    /// bfloat16 where a forward pass covers at least [`BF16_MIN_PAIRS`] pairs on a device
    /// that computes bfloat16 natively ([`native_bf16`]), f32 everywhere else.
    #[default]
    Auto,
}

/// Below about this many (state, pair) rows per forward pass libtorch's per-operation cost
/// dominates and bfloat16 is slower than f32 on CPU; above it bfloat16 (AMX) is 1.4x faster at
/// one 50x10 state and 2.7x at ten (`cargo run --release -p uav-policy --example precision`).
pub const BF16_MIN_PAIRS: i64 = 500;

impl std::str::FromStr for Precision {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "f32" => Ok(Precision::F32),
            "bf16" => Ok(Precision::Bf16),
            "auto" => Ok(Precision::Auto),
            other => Err(format!(
                "unknown precision `{other}` (expected f32, bf16 or auto)"
            )),
        }
    }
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
            precision: Precision::F32,
            half: None,
            scale_statistics: ScaleStatistics::new(),
        }
    }

    /// Chooses the inference precision. A bfloat16 copy of the current weights is made
    /// here, so call it again after the weights change (training keeps f32 itself). Auto
    /// makes none where the device would only emulate bfloat16, so it decodes in f32 there.
    pub fn set_precision(&mut self, precision: Precision) -> Result<(), PolicyError> {
        self.precision = precision;
        let emulated = precision == Precision::Auto && !native_bf16(self.device);
        if precision == Precision::F32 || emulated {
            self.half = None;
            return Ok(());
        }
        match &mut self.half {
            // Refreshed in place (rounded to bfloat16 by the copy): training does this after
            // every update.
            Some((vs, _)) => vs.copy(&self.policy_vs)?,
            None => {
                let mut vs = nn::VarStore::new(self.device);
                let net = PolicyNet::new(vs.root(), &self.config);
                vs.copy(&self.policy_vs)?;
                vs.bfloat16();
                self.half = Some((vs, net));
            }
        }
        Ok(())
    }

    /// The precision training plays in: bfloat16 for a bfloat16 learning pass, else f32.
    pub fn play_precision(train: TrainPrecision) -> Precision {
        match train {
            TrainPrecision::F32 => Precision::F32,
            TrainPrecision::Bf16 => Precision::Bf16,
        }
    }

    /// A copy of the policy network (weights and batch-norm statistics) on the same device,
    /// decoding in the same precision; its critic is fresh. What an RL teacher decodes with
    /// while the original trains on.
    pub fn decoding_copy(&self) -> Result<Policy, PolicyError> {
        let mut copy = Policy::new(self.config, self.device);
        copy.policy_vs.copy(&self.policy_vs)?;
        copy.scale_statistics = self
            .scale_statistics
            .iter()
            .map(|(&scale, layers)| {
                let layers = layers.iter().map(|(m, v)| (m.copy(), v.copy())).collect();
                (scale, layers)
            })
            .collect();
        copy.set_precision(self.precision)?;
        Ok(copy)
    }

    /// The policy network's tensors (weights and batch-norm statistics) as one flat vector,
    /// in the order of their sorted names: what the learner ships to the workers.
    pub fn flat_weights(&self) -> Vec<f32> {
        let mut out = Vec::new();
        for (_, t) in sorted_variables(&self.policy_vs) {
            out.extend(
                Vec::<f32>::try_from(t.to_device(Device::Cpu).view([-1])).expect("f32 weights"),
            );
        }
        out
    }

    /// Loads what [`Policy::flat_weights`] wrote (from a policy of the same sizes).
    pub fn load_flat_weights(&mut self, flat: &[f32]) -> Result<(), PolicyError> {
        let vars = sorted_variables(&self.policy_vs);
        let total: i64 = vars.iter().map(|(_, t)| t.numel() as i64).sum();
        if total as usize != flat.len() {
            return Err(PolicyError::Checkpoint {
                path: "flat weights".into(),
                message: format!("{} floats for a policy of {total}", flat.len()),
            });
        }
        let mut at = 0;
        tch::no_grad(|| {
            for (_, mut var) in vars {
                let n = var.numel();
                let src = Tensor::from_slice(&flat[at..at + n]).view(var.size().as_slice());
                var.copy_(&src.to_device(self.device));
                at += n;
            }
        });
        if self.precision != Precision::F32 {
            self.set_precision(self.precision)?;
        }
        Ok(())
    }

    /// Log-probabilities `[B, U * V]` in f32 for decoding: evaluation mode, no gradient, in
    /// the chosen precision, normalized with the statistics of the states' scale where the
    /// policy has them ([`Policy::scale_statistics`]), else with the running ones.
    pub fn infer_log_probs(&self, x: &Tensor, mask: &Tensor) -> Tensor {
        let half = self.uses_bf16(x.size()[..3].iter().product::<i64>());
        self.infer_log_probs_in(x, mask, half)
    }

    /// Whether a forward pass over `rows` (state, pair) rows runs in bfloat16.
    pub fn uses_bf16(&self, rows: i64) -> bool {
        self.half.is_some() && (self.precision == Precision::Bf16 || rows >= BF16_MIN_PAIRS)
    }

    /// [`Policy::infer_log_probs`] in the number format given: bfloat16 when `bf16` (and
    /// a bfloat16 copy exists), else f32.
    pub fn infer_log_probs_in(&self, x: &Tensor, mask: &Tensor, bf16: bool) -> Tensor {
        let size = x.size();
        let scale = (size[1] as usize, size[2] as usize);
        let norm = match self.scale_statistics.get(&scale) {
            Some(stats) => Norm::Given(stats),
            None => Norm::Running,
        };
        tch::no_grad(|| match &self.half {
            Some((_, half)) if bf16 => half.log_probs_norm(&x.to_kind(Kind::BFloat16), mask, norm),
            _ => self.net.log_probs_norm(x, mask, norm),
        })
    }

    /// A fresh policy whose initial weights are drawn from `seed` on the Rust side
    /// (ChaCha8, Box-Muller), so that threads seeding policies at once never share
    /// libtorch's global generator. Every matrix gets N(0, 1/fan-in) in name order; biases,
    /// batch-norm scales and statistics keep their constant starts.
    pub fn seeded(config: NetworkConfig, device: Device, seed: u64) -> Self {
        let policy = Policy::new(config, device);
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for vs in [&policy.policy_vs, &policy.critic_vs] {
            let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
            vars.sort_by(|a, b| a.0.cmp(&b.0));
            for (_, mut var) in vars {
                let &[rows, fan_in] = var.size().as_slice() else {
                    continue;
                };
                let std = 1.0 / (fan_in as f64).sqrt();
                let values: Vec<f32> = (0..rows * fan_in)
                    .map(|_| {
                        let (u1, u2): (f64, f64) = (1.0 - rng.random::<f64>(), rng.random());
                        ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos() * std) as f32
                    })
                    .collect();
                let init = Tensor::from_slice(&values)
                    .view([rows, fan_in])
                    .to_device(device);
                tch::no_grad(|| var.copy_(&init));
            }
        }
        policy
    }

    pub fn save(&self, path: impl AsRef<Path>) -> Result<(), PolicyError> {
        self.save_with(path, Vec::new())
    }

    /// Saves the policy and critic and `extra` named tensors (a training state) in one file.
    pub fn save_with(
        &self,
        path: impl AsRef<Path>,
        extra: Vec<(String, Tensor)>,
    ) -> Result<(), PolicyError> {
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
        named.extend(statistics::named(
            &self.scale_statistics,
            &self.net.norm_names(),
        ));
        named.extend(
            extra
                .into_iter()
                .map(|(n, t)| (n, t.to_device(Device::Cpu))),
        );
        // Written next to the target and renamed over it, so a crash mid-write never leaves
        // a torn checkpoint.
        let path = path.as_ref();
        let partial = path.with_extension("safetensors.partial");
        Tensor::write_safetensors(&named, &partial)?;
        std::fs::rename(&partial, path).map_err(|e| PolicyError::Checkpoint {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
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
        let mut policy = Policy::new(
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
        let norm_names = policy.net.norm_names();
        policy.scale_statistics =
            statistics::from_named(&tensors, &norm_names, hidden, device).map_err(err)?;
        Ok(policy)
    }
}

fn sorted_variables(vs: &nn::VarStore) -> Vec<(String, Tensor)> {
    let mut vars: Vec<(String, Tensor)> = vs.variables().into_iter().collect();
    vars.sort_by(|a, b| a.0.cmp(&b.0));
    vars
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

/// Reusable buffers that turn environments of one N_U x N_V (some rows of a batch) into the
/// network's input `[B, U, V, 12]` and mask `[B, U * V]`.
#[derive(Debug, Default)]
pub struct BatchInput {
    features: Vec<f32>,
    mask: Vec<bool>,
}

impl BatchInput {
    /// The input of the environments at `rows` of `batch`, in that order.
    pub fn tensors_of(
        &mut self,
        batch: &EnvBatch,
        rows: &[usize],
        device: Device,
    ) -> (Tensor, Tensor) {
        let s = batch.envs()[rows[0]].scenario();
        let (u, v) = (s.n_uavs(), s.n_targets());
        self.features.resize(rows.len() * u * v * FEATURES, 0.0);
        self.mask.clear();
        batch.write_features_at(rows, &mut self.features);
        for &r in rows {
            self.mask.extend_from_slice(batch.envs()[r].mask());
        }
        let (b, u, v) = (rows.len() as i64, u as i64, v as i64);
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

/// The distinct sizes (N_U, N_V) among `sizes`, in order of first appearance: the batches
/// that instances or records of several sizes are cut into.
pub(crate) fn sizes_in_order(
    sizes: impl IntoIterator<Item = (usize, usize)>,
) -> Vec<(usize, usize)> {
    let mut out = Vec::new();
    for size in sizes {
        if !out.contains(&size) {
            out.push(size);
        }
    }
    out
}

/// An index drawn from the probabilities `row` (not necessarily normalized).
pub fn sample_index(row: &[f32], rng: &mut impl rand::Rng) -> usize {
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
    pick
}

/// Probabilities of every pair in the inference precision, for inspection and tests.
pub fn probabilities(policy: &Policy, x: &Tensor, mask: &Tensor) -> Tensor {
    policy.infer_log_probs(x, mask).exp()
}
