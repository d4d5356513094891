//! REINFORCE and REINFORCE with a critic baseline (Sec. 3.2, Algorithm 1), in one process.
//!
//! Each update plays `episodes_per_update` episodes in lockstep on fresh instances of one
//! training scale (the scales take turns), sampling from the current policy. For every step
//! t: G_t = sum_{k>t} gamma^(k-t-1) r_k; delta = G_t - v(s_t) (delta = G_t without the
//! critic); the critic descends (G_t - v(s_t))^2 and the actor ascends
//! gamma^t * delta * grad log pi(a_t | s_t), plus `entropy` times the policy's entropy.
//! Adam for both.
//!
//! Beyond the paper, `Baseline::Shared` plays `samples_per_instance` rollouts of every
//! instance and uses each rollout's E minus the mean E of its instance's rollouts as the
//! advantage of all its steps (the shared baseline of POMO-style training), which needs no
//! critic and suits an episode whose return is the objective itself.
//!
//! Every `validate_every` episodes the greedy decoder is scored on a fixed validation set.
//! Same seed, same configuration, one thread: the same curve, whether the run went in one
//! go or was stopped and resumed from its checkpoint.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};

use tch::{Kind, Tensor};
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::EnvBatch;
use uav_model::{Scenario, effectiveness};

use crate::decode::{Decoding, decode};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

use crate::adam::Adam;
use crate::policy::{BatchInput, Policy, PolicyError, sample_pairs};

/// Everything Algorithm 1 is configured by.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainConfig {
    pub episodes: usize,
    pub episodes_per_update: usize,
    pub lr_policy: f64,
    pub lr_critic: f64,
    pub gamma: f64,
    pub baseline: Baseline,
    /// Rollouts per instance in an update (the group of the shared baseline).
    pub samples_per_instance: usize,
    pub entropy: f64,
    pub seed: u64,
    /// Training scales (UAVs, targets), taken in turn by the updates.
    pub scales: Vec<(usize, usize)>,
    pub validation_instances: usize,
    pub validate_every: usize,
}

impl Default for TrainConfig {
    fn default() -> Self {
        TrainConfig {
            episodes: 1000,
            episodes_per_update: 1,
            lr_policy: 1e-5,
            lr_critic: 1e-5,
            gamma: 0.98,
            baseline: Baseline::Critic,
            samples_per_instance: 1,
            entropy: 0.0,
            seed: 0,
            scales: vec![(10, 3)],
            validation_instances: 20,
            validate_every: 100,
        }
    }
}

/// What REINFORCE subtracts from the return.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Baseline {
    /// Plain REINFORCE: delta = G_t.
    None,
    /// delta = G_t - v(s_t), the critic trained alongside (Algorithm 1).
    Critic,
    /// delta = E(rollout) - mean E of the instance's rollouts, for every step.
    Shared,
}

impl std::str::FromStr for Baseline {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "none" => Ok(Baseline::None),
            "critic" => Ok(Baseline::Critic),
            "shared" => Ok(Baseline::Shared),
            other => Err(format!(
                "unknown baseline `{other}` (expected none, critic or shared)"
            )),
        }
    }
}

/// One row of the training curve.
#[derive(Debug, Clone, PartialEq)]
pub struct CurveRow {
    pub episode: usize,
    pub scale: (usize, usize),
    pub sampled_effectiveness: f64,
    pub loss: f64,
    pub critic_loss: f64,
    pub entropy: f64,
    /// Mean greedy E on the validation set, on the episodes where it is measured.
    pub validation_greedy: Option<f64>,
}

pub const CURVE_HEADER: &str =
    "episode,scale,sampled_effectiveness,loss,critic_loss,entropy,validation_greedy";

impl CurveRow {
    pub fn csv(&self) -> String {
        format!(
            "{},{}x{},{},{},{},{},{}",
            self.episode,
            self.scale.0,
            self.scale.1,
            self.sampled_effectiveness,
            self.loss,
            self.critic_loss,
            self.entropy,
            self.validation_greedy
                .map_or(String::new(), |v| v.to_string())
        )
    }
}

/// Seeds of validation instances are far from the training stream's.
const VALIDATION_SEED: u64 = 1 << 40;

/// Where a training run stands: episodes done and both optimizers' state. Saved in the
/// checkpoint (`train.episode`, `adam_policy.*`, `adam_critic.*`) beside the weights, so
/// `--resume` continues with the same moments and episode count.
pub struct TrainState {
    pub episode: usize,
    pub opt_policy: Adam,
    pub opt_critic: Adam,
}

impl TrainState {
    pub fn new(policy: &Policy, config: &TrainConfig) -> Self {
        TrainState {
            episode: 0,
            opt_policy: Adam::new(&policy.policy_vs, config.lr_policy),
            opt_critic: Adam::new(&policy.critic_vs, config.lr_critic),
        }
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
        let episode = get("train.episode")
            .ok_or_else(|| err("no training state (`train.episode`): a policy saved for inference only cannot be resumed".into()))?
            .int64_value(&[0]);
        let mut state = TrainState::new(policy, config);
        state.episode = episode as usize;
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
            "train.episode".to_string(),
            Tensor::from_slice(&[self.episode as i64]),
        )];
        extra.extend(self.opt_policy.state("adam_policy"));
        extra.extend(self.opt_critic.state("adam_critic"));
        policy.save_with(path, extra)
    }
}

/// Trains `policy` in place for `config.episodes` more episodes from `state`; every curve
/// row goes to `curve` as it is made. Stops early, between updates, when `stop` is set
/// (Ctrl-C): `state` then says how far it got.
pub fn train(
    policy: &mut Policy,
    config: &TrainConfig,
    state: &mut TrainState,
    curve: &mut dyn Write,
    stop: &AtomicBool,
) -> Result<Vec<CurveRow>, PolicyError> {
    let first_episode = state.episode;
    let (vu, vv) = config.scales[0];
    let validation: Vec<Scenario> = (0..config.validation_instances as u64)
        .map(|k| generate(&GeneratorConfig::paper(vu, vv), VALIDATION_SEED + k))
        .collect();
    let per_update = config.episodes_per_update.max(1);
    let mut rows = Vec::new();
    let mut update = first_episode / per_update;
    while state.episode < first_episode + config.episodes && !stop.load(Ordering::Relaxed) {
        let scale = config.scales[update % config.scales.len()];
        let group = config.samples_per_instance.max(1);
        let scenarios: Vec<Scenario> = (0..per_update.div_ceil(group))
            .map(|k| {
                let seed = config
                    .seed
                    .wrapping_mul(1_000_003)
                    .wrapping_add((update * per_update + k) as u64);
                generate(&GeneratorConfig::paper(scale.0, scale.1), seed)
            })
            .collect();
        let scenarios: Vec<&Scenario> = scenarios
            .iter()
            .flat_map(|s| std::iter::repeat_n(s, group))
            .collect();
        // Each update draws its actions from its own stream of the seed, so a resumed run
        // continues exactly as the run it resumes would have.
        let mut rng = ChaCha8Rng::seed_from_u64(config.seed);
        rng.set_stream(update as u64);
        let stats = update_once(policy, config, &scenarios, state, &mut rng);
        for e in &stats.returns {
            state.episode += 1;
            let episode = state.episode;
            let validate =
                config.validate_every > 0 && episode.is_multiple_of(config.validate_every);
            let row = CurveRow {
                episode,
                scale,
                sampled_effectiveness: *e,
                loss: stats.loss,
                critic_loss: stats.critic_loss,
                entropy: stats.entropy,
                validation_greedy: validate.then(|| mean_greedy(policy, &validation)),
            };
            writeln!(curve, "{}", row.csv()).map_err(|e| PolicyError::Checkpoint {
                path: "training curve".into(),
                message: e.to_string(),
            })?;
            rows.push(row);
        }
        update += 1;
    }
    curve.flush().map_err(|e| PolicyError::Checkpoint {
        path: "training curve".into(),
        message: e.to_string(),
    })?;
    Ok(rows)
}

/// Mean E of the greedy decoder over `instances`.
pub fn mean_greedy(policy: &Policy, instances: &[Scenario]) -> f64 {
    let total: f64 = instances
        .iter()
        .map(|s| effectiveness(s, &decode(policy, s, Decoding::Greedy, 0)))
        .sum();
    total / instances.len().max(1) as f64
}

struct UpdateStats {
    returns: Vec<f64>,
    loss: f64,
    critic_loss: f64,
    entropy: f64,
}

fn update_once(
    policy: &Policy,
    config: &TrainConfig,
    scenarios: &[&Scenario],
    state: &mut TrainState,
    rng: &mut ChaCha8Rng,
) -> UpdateStats {
    let b = scenarios.len();
    let device = policy.device;
    let n_targets = scenarios[0].n_targets();
    let mut batch = EnvBatch::new(scenarios.iter().copied());
    let mut input = BatchInput::default();
    let mut rewards = vec![0.0; b];
    let (mut log_pi, mut values, mut entropies, mut alive, mut reward_rows) =
        (Vec::new(), Vec::new(), Vec::new(), Vec::new(), Vec::new());
    while !batch.all_done() {
        let live: Vec<f32> = batch
            .envs()
            .iter()
            .map(|e| if e.is_done() { 0.0 } else { 1.0 })
            .collect();
        let (x, m) = input.tensors(&batch, device);
        let lp = policy.net.log_probs(&x, &m, true);
        let p = lp.exp();
        let actions = tch::no_grad(|| sample_pairs(&p, n_targets, rng));
        let chosen: Vec<i64> = actions
            .iter()
            .map(|a| (a.uav * n_targets + a.target) as i64)
            .collect();
        let chosen = Tensor::from_slice(&chosen).view([-1, 1]).to_device(device);
        log_pi.push(lp.gather(1, &chosen, false).squeeze_dim(1));
        entropies.push(-(p * lp.masked_fill(&lp.isinf(), 0.0)).sum_dim_intlist(
            1,
            false,
            Kind::Float,
        ));
        if config.baseline == Baseline::Critic {
            values.push(policy.critic.value(&x, true));
        }
        batch
            .step(&actions, &mut rewards)
            .expect("sampled pairs are feasible");
        alive.push(Tensor::from_slice(&live).to_device(device));
        reward_rows.push(rewards.clone());
    }
    let steps = reward_rows.len();
    // G_t = r_t + gamma G_(t+1), r_t the reward of the step-t action.
    let mut returns = vec![vec![0f32; b]; steps];
    let mut next = vec![0f64; b];
    for t in (0..steps).rev() {
        for k in 0..b {
            next[k] = reward_rows[t][k] + config.gamma * next[k];
            returns[t][k] = next[k] as f32;
        }
    }
    let g = Tensor::from_slice(&returns.concat())
        .view([steps as i64, b as i64])
        .to_device(device);
    let alive = Tensor::stack(&alive, 0);
    let log_pi = Tensor::stack(&log_pi, 0);
    let entropy = Tensor::stack(&entropies, 0);
    let discount: Vec<f32> = (0..steps)
        .map(|t| config.gamma.powi(t as i32) as f32)
        .collect();
    let discount = Tensor::from_slice(&discount)
        .view([steps as i64, 1])
        .to_device(device);
    let n = b as f64;
    let (actor, critic_loss) = match config.baseline {
        Baseline::Critic => {
            let vals = Tensor::stack(&values, 0);
            let critic_loss = ((&g - &vals).square() * &alive).sum(Kind::Float) / n;
            let delta = &g - vals.detach();
            (
                -(discount * delta * &log_pi * &alive).sum(Kind::Float) / n,
                Some(critic_loss),
            )
        }
        Baseline::None => (
            -(discount * &g * &log_pi * &alive).sum(Kind::Float) / n,
            None,
        ),
        Baseline::Shared => {
            let group = config.samples_per_instance.max(1);
            let e: Vec<f64> = batch.envs().iter().map(|e| e.effectiveness()).collect();
            let adv: Vec<f32> = e
                .chunks(group)
                .flat_map(|c| {
                    let mean = c.iter().sum::<f64>() / c.len() as f64;
                    c.iter().map(move |x| (x - mean) as f32)
                })
                .collect();
            let adv = Tensor::from_slice(&adv)
                .view([1, b as i64])
                .to_device(device);
            (-(adv * &log_pi * &alive).sum(Kind::Float) / n, None)
        }
    };
    let ent = (entropy * &alive).sum(Kind::Float) / alive.sum(Kind::Float).clamp_min(1.0);
    let loss = &actor - &ent * config.entropy;
    state.opt_policy.backward_step(&loss);
    let critic_value = match critic_loss {
        Some(c) => {
            state.opt_critic.backward_step(&c);
            f64::try_from(c).unwrap_or(f64::NAN)
        }
        None => 0.0,
    };
    UpdateStats {
        returns: batch.envs().iter().map(|e| e.effectiveness()).collect(),
        loss: f64::try_from(loss).unwrap_or(f64::NAN),
        critic_loss: critic_value,
        entropy: f64::try_from(ent).unwrap_or(f64::NAN),
    }
}
