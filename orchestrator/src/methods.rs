//! Every method by name: the classical and exact solvers of `uav-solvers`, the RL decoders
//! of `uav-policy` (`rl-greedy`, `rl-sample` / `rl-sample-K`), and any of them followed by
//! the local search (`{method}+polish`).

use std::path::PathBuf;
use std::sync::Mutex;

use anyhow::{Context, bail};
use tch::Device;
use uav_policy::{Decoding, Policy, Precision, RlSolver};
use uav_solvers::{METHODS, Polished, Solver, SolverOptions, by_name};

/// Where `solve` and `run` look for the policy when no checkpoint is named.
pub const DEFAULT_CHECKPOINT: &str = "checkpoints/policy-10x3.safetensors";

/// What the RL decoders need.
#[derive(Debug, Clone)]
pub struct RlOptions {
    pub checkpoint: PathBuf,
    /// K of a bare `rl-sample`.
    pub samples: usize,
    pub device: Device,
    /// Inference number format.
    pub precision: Precision,
}

impl Default for RlOptions {
    fn default() -> Self {
        RlOptions {
            checkpoint: PathBuf::from(DEFAULT_CHECKPOINT),
            samples: 10,
            device: Device::Cpu,
            precision: Precision::Auto,
        }
    }
}

/// The decoding an RL method name asks for, if it is one.
fn rl_decoding(name: &str, rl: &RlOptions) -> Option<anyhow::Result<Decoding>> {
    if name == "rl-greedy" {
        return Some(Ok(Decoding::Greedy));
    }
    let rest = name.strip_prefix("rl-sample")?;
    Some(match rest {
        "" => Ok(Decoding::Sample(rl.samples)),
        _ => match rest.strip_prefix('-').and_then(|k| k.parse::<usize>().ok()) {
            Some(k) if k > 0 => Ok(Decoding::Sample(k)),
            _ => Err(anyhow::anyhow!(
                "`{name}`: expected rl-sample-K with K >= 1"
            )),
        },
    })
}

/// Is `name` a method this program knows? (Loads nothing.)
pub fn known(name: &str) -> bool {
    let base = name.strip_suffix("+polish").unwrap_or(name);
    METHODS.contains(&base) || rl_decoding(base, &RlOptions::default()).is_some_and(|d| d.is_ok())
}

pub fn names() -> String {
    format!(
        "{}, rl-greedy, rl-sample-K; each also as `+polish`",
        METHODS.join(", ")
    )
}

/// The solver called `name`.
pub fn build(
    name: &str,
    options: &SolverOptions,
    rl: &RlOptions,
) -> anyhow::Result<Box<dyn Solver>> {
    if let Some(inner) = name.strip_suffix("+polish") {
        return Ok(Box::new(Polished {
            inner: build(inner, options, rl)?,
            budget: options.polish_budget,
        }));
    }
    if let Some(decoding) = rl_decoding(name, rl) {
        let decoding = decoding?;
        if !rl.checkpoint.exists() {
            bail!(
                "{name}: no checkpoint at {} (train one with `orchestrator train experiments/train-10x3.toml` or pass --checkpoint)",
                rl.checkpoint.display()
            );
        }
        let mut policy = Policy::load(&rl.checkpoint, rl.device)
            .with_context(|| format!("{name}: loading the policy"))?;
        policy.set_precision(rl.precision)?;
        return Ok(Box::new(RlSolver {
            policy: Mutex::new(policy),
            decoding,
        }));
    }
    by_name(name, options)
        .map_err(|_| anyhow::anyhow!("unknown method `{name}` (known: {})", names()))
}
