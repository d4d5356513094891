//! The sizes a record is laid out by, and where its sections lie ([`super::record`]).

use super::features::FEATURES;
use crate::Scenario;

/// The sizes a record is laid out by.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RecordShape {
    pub steps_cap: usize,
    pub rollouts: usize,
    pub n_uavs: usize,
    pub n_targets: usize,
}

/// Byte offsets of the sections and the total size in words.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Layout {
    pub mask: usize,
    pub actions: usize,
    pub rewards: usize,
    pub log_probs: usize,
    pub effectiveness: usize,
    pub words: usize,
}

fn round8(bytes: usize) -> usize {
    bytes.div_ceil(8) * 8
}

impl RecordShape {
    /// The shape for `rollouts` rollouts of `s`.
    pub fn of(s: &Scenario, rollouts: usize) -> Self {
        RecordShape {
            steps_cap: s
                .uavs
                .iter()
                .map(|u| u.attacks as usize)
                .sum::<usize>()
                .max(1),
            rollouts,
            n_uavs: s.n_uavs(),
            n_targets: s.n_targets(),
        }
    }

    pub fn pairs(&self) -> usize {
        self.n_uavs * self.n_targets
    }

    /// (step, rollout) rows.
    pub(super) fn rows(&self) -> usize {
        self.steps_cap * self.rollouts
    }

    pub(super) fn layout(&self) -> Layout {
        let rows = self.rows();
        let mask = round8(rows * self.pairs() * FEATURES * 4);
        let actions = mask + round8(rows * self.pairs());
        let rewards = actions + round8(rows * 4);
        let log_probs = rewards + round8(rows * 4);
        let effectiveness = log_probs + round8(rows * 4);
        let end = effectiveness + self.rollouts * 8;
        Layout {
            mask,
            actions,
            rewards,
            log_probs,
            effectiveness,
            words: end / 8,
        }
    }

    /// The record's size in `u64` words.
    pub fn words(&self) -> usize {
        self.layout().words
    }

    /// Features per (step, rollout) row.
    pub fn features_per_row(&self) -> usize {
        self.pairs() * FEATURES
    }
}
