//! Training tasks.
//!
//! Training is a sequence of tasks 0, 1, 2, ...; update u learns from tasks
//! u*G .. u*G + G - 1, G = episodes_per_update / samples_per_instance. A task is R =
//! samples_per_instance rollouts of one scenario: the scenario, its scale and the random
//! stream its actions are drawn from all follow from (seed, task index) alone, so any
//! process that plays a task records the same episodes from the same weights.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use uav_model::Scenario;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::RecordShape;

use crate::TrainConfig;

/// What a task index stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub index: u64,
    /// (UAVs, targets): the training scales take turns by task.
    pub scale: (usize, usize),
    pub scenario_seed: u64,
    pub rollouts: usize,
}

impl Task {
    pub fn new(config: &TrainConfig, index: u64) -> Self {
        Task {
            index,
            scale: config.scales[index as usize % config.scales.len()],
            scenario_seed: config.seed.wrapping_mul(1_000_003).wrapping_add(index),
            rollouts: config.samples_per_instance.max(1),
        }
    }

    pub fn scenario(&self) -> Scenario {
        generate(
            &GeneratorConfig::paper(self.scale.0, self.scale.1),
            self.scenario_seed,
        )
    }

    /// The stream the task's actions are drawn from.
    pub fn rng(&self, seed: u64) -> ChaCha8Rng {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(self.index);
        rng
    }
}

/// Tasks per update.
pub fn tasks_per_update(config: &TrainConfig) -> usize {
    config
        .episodes_per_update
        .max(1)
        .div_ceil(config.samples_per_instance.max(1))
}

/// Episodes per update: its tasks times their rollouts.
pub fn episodes_per_update(config: &TrainConfig) -> usize {
    tasks_per_update(config) * config.samples_per_instance.max(1)
}

/// The largest record any task of `config` can produce, in words (every UAV with the most
/// attacks of any type): what the fleet sizes its shared-memory samples by.
pub fn max_record_words(config: &TrainConfig) -> usize {
    config
        .scales
        .iter()
        .map(|&(u, v)| {
            let generator = GeneratorConfig::paper(u, v);
            let most = generator
                .uav_types
                .iter()
                .map(|t| t.attacks)
                .max()
                .unwrap_or(1);
            RecordShape {
                steps_cap: (u * most as usize).max(1),
                rollouts: config.samples_per_instance.max(1),
                n_uavs: u,
                n_targets: v,
            }
            .words()
        })
        .max()
        .unwrap_or(1)
}
