//! Training tasks.
//!
//! Training is a sequence of tasks 0, 1, 2, ...; update u learns from tasks
//! u*G .. u*G + G - 1, G = episodes_per_update / samples_per_instance. A task is R =
//! samples_per_instance rollouts of one scenario: the scenario, its scale and the random
//! stream its actions are drawn from all follow from (seed, task index) alone.
//!
//! Tasks are played in chunks: each update's tasks cut into runs of `play_chunk` (the last
//! may be shorter), numbered across updates. The tasks of a chunk are played together as one
//! batch, so what a task records depends on its chunk, and any process that plays a chunk
//! records the same episodes from the same weights.

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use uav_model::generator::{GeneratorConfig, PMode, generate};
use uav_model::sim::RecordShape;
use uav_model::{DistanceModel, Scenario};

use crate::TrainConfig;

/// What a task index stands for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Task {
    pub index: u64,
    /// (UAVs, targets): the training scales take turns by task.
    pub scale: (usize, usize),
    /// The p mode and the distance model: each takes its turn after a round of the ones
    /// before (scales, then p modes), so every combination comes up equally often.
    pub p_mode: PMode,
    pub distance_model: DistanceModel,
    pub scenario_seed: u64,
    pub rollouts: usize,
}

impl Task {
    pub fn new(config: &TrainConfig, index: u64) -> Self {
        let i = index as usize;
        let (s, p) = (config.scales.len(), config.p_modes.len().max(1));
        Task {
            index,
            scale: config.scales[i % s],
            p_mode: config.p_modes.get((i / s) % p).copied().unwrap_or_default(),
            distance_model: config
                .distance_models
                .get((i / (s * p)) % config.distance_models.len().max(1))
                .copied()
                .unwrap_or_default(),
            scenario_seed: config.seed.wrapping_mul(1_000_003).wrapping_add(index),
            rollouts: config.samples_per_instance.max(1),
        }
    }

    pub fn scenario(&self) -> Scenario {
        let generator = GeneratorConfig {
            p_mode: self.p_mode,
            distance_model: self.distance_model,
            ..GeneratorConfig::paper(self.scale.0, self.scale.1)
        };
        generate(&generator, self.scenario_seed)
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

/// Chunks per update.
pub fn chunks_per_update(config: &TrainConfig) -> usize {
    tasks_per_update(config).div_ceil(config.play_chunk.max(1))
}

/// (tasks per update, tasks per chunk, chunks per update).
fn chunking(config: &TrainConfig) -> (u64, u64, u64) {
    (
        tasks_per_update(config) as u64,
        config.play_chunk.max(1) as u64,
        chunks_per_update(config) as u64,
    )
}

/// The tasks of chunk `number`.
pub fn chunk_tasks(config: &TrainConfig, number: u64) -> std::ops::Range<u64> {
    let (g, c, per) = chunking(config);
    let (update, k) = (number / per, number % per);
    let first = update * g + k * c;
    first..(first + c).min((update + 1) * g)
}

/// How many chunks start before task `task`: the chunks of tasks `0 .. task`, counting
/// one that `task` cuts.
pub fn chunks_before(config: &TrainConfig, task: u64) -> u64 {
    let (g, c, per) = chunking(config);
    (task / g) * per + (task % g).div_ceil(c)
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn chunks_cut_each_update_and_cover_every_task_once() {
        // 64 episodes of 8 rollouts: 8 tasks per update, in chunks of 3, 3 and 2.
        let config = TrainConfig {
            episodes_per_update: 64,
            samples_per_instance: 8,
            play_chunk: 3,
            ..TrainConfig::default()
        };
        assert_eq!(chunks_per_update(&config), 3);
        assert_eq!(chunk_tasks(&config, 0), 0..3);
        assert_eq!(chunk_tasks(&config, 2), 6..8);
        assert_eq!(chunk_tasks(&config, 3), 8..11);
        let mut next = 0;
        for number in 0..30 {
            let tasks = chunk_tasks(&config, number);
            assert_eq!(tasks.start, next, "chunk {number}");
            assert!(!tasks.is_empty());
            assert_eq!(chunks_before(&config, tasks.start), number);
            assert_eq!(chunks_before(&config, tasks.end), number + 1);
            next = tasks.end;
        }
    }

    #[test]
    fn every_family_comes_up_equally_often() {
        let config = TrainConfig {
            scales: vec![(10, 3), (100, 20)],
            p_modes: vec![PMode::Pair, PMode::Uav, PMode::Constant],
            distance_models: vec![DistanceModel::Sequential, DistanceModel::FromStart],
            ..TrainConfig::default()
        };
        let mut seen = Vec::new();
        for i in 0..24 {
            let t = Task::new(&config, i);
            seen.push((t.scale, t.p_mode, t.distance_model));
        }
        for family in &seen {
            assert_eq!(seen.iter().filter(|f| *f == family).count(), 2);
        }
        assert_eq!(seen[..12].iter().filter(|f| **f == seen[0]).count(), 1);
        // The scenario follows the task's family; 20 targets are laid out uniformly.
        let t = Task::new(&config, 2 * 3 + 1);
        assert_eq!(
            (t.scale, t.p_mode, t.distance_model),
            ((100, 20), PMode::Pair, DistanceModel::FromStart)
        );
        let s = t.scenario();
        assert_eq!((s.n_uavs(), s.n_targets()), (100, 20));
        assert_eq!(s.distance_model, DistanceModel::FromStart);
        let c = Task::new(&config, 4).scenario();
        assert_eq!(c.n_targets(), 3);
        let p: Vec<f64> = c.p_rows().concat();
        assert!(p.iter().all(|&x| x == p[0]), "constant p");
    }
}
