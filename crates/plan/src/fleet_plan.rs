//! The resolved plan of a fleet training run: what the orchestrator hands the learner and
//! every worker (as `OUT/fleet.json`), so all processes agree on the configuration.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use crate::task::{chunks_before, episodes_per_update, max_record_words, tasks_per_update};
use crate::{NetworkConfig, RunFolder, TaskWindow, TrainConfig};

#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FleetPlan {
    /// Names the run's shared-memory services.
    pub run_id: String,
    pub train: TrainConfig,
    pub network: NetworkConfig,
    /// Worker slots: slot s plays the tasks k with k % workers == s.
    pub workers: usize,
    /// Updates an episode's weights may be behind the learner's; 0 is synchronous.
    pub max_policy_lag: usize,
    /// The run's folder: curve, fleet CSV, checkpoint.
    pub out: PathBuf,
    /// Continue from this checkpoint (with its training state).
    pub resume_from: Option<PathBuf>,
    /// libtorch threads of the learner (workers use one each).
    pub learner_threads: usize,
    /// Slots played by workers on other hosts, over Zenoh (`orchestrator train --listen`).
    #[serde(default)]
    pub remote: Option<RemotePlan>,
}

/// Where the learner listens for remote workers, and which slots they play.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RemotePlan {
    /// The one Zenoh endpoint the learner binds, e.g. `tcp/10.0.0.1:7447`.
    pub listen: String,
    /// The run's secret (mode 600), which a remote worker must present.
    pub secret_file: PathBuf,
    /// The last `slots` of the plan's `workers` slots are remote.
    pub slots: usize,
    /// Remote workers the orchestrator starts itself, a command prefix each (`ssh HOST`,
    /// `srun -N1`): `PREFIX worker --connect LISTEN --secret-file SECRET`.
    #[serde(default)]
    pub launch: Vec<String>,
}

impl RemotePlan {
    /// The remote slots of a fleet of `workers` slots.
    pub fn slot_range(&self, workers: usize) -> std::ops::Range<usize> {
        workers.saturating_sub(self.slots)..workers
    }
}

impl FleetPlan {
    pub fn path_in(out: &Path) -> PathBuf {
        RunFolder::new(out).fleet_plan()
    }

    pub fn write(&self) -> std::io::Result<PathBuf> {
        let path = Self::path_in(&self.out);
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(&path, text)?;
        Ok(path)
    }

    pub fn read(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        serde_json::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))
    }

    /// Tasks per update.
    pub fn tasks_per_update(&self) -> usize {
        tasks_per_update(&self.train)
    }

    /// Episodes per update (tasks x rollouts each).
    pub fn episodes_per_update(&self) -> usize {
        episodes_per_update(&self.train)
    }

    /// Tasks that may be out at once: the current update's and `max_policy_lag` more.
    pub fn window_tasks(&self) -> usize {
        TaskWindow::width(self.tasks_per_update() as u64, self.max_policy_lag as u64) as usize
    }

    /// The window the weights after `updates` updates open, of a run of `total` tasks.
    pub fn window(&self, updates: u64, total: u64) -> TaskWindow {
        TaskWindow::opened_by(
            updates,
            self.tasks_per_update() as u64,
            self.max_policy_lag as u64,
            total,
        )
    }

    /// Whether an episode of weight `version` is too old for update `current`.
    pub fn is_stale(&self, version: u64, current: u64) -> bool {
        TaskWindow::is_stale(version, current, self.max_policy_lag as u64)
    }

    /// A task window in chunk numbers: the chunks whose first task lies in it (a window
    /// starts on an update, so no chunk straddles its start).
    pub fn chunk_window(&self, window: TaskWindow) -> TaskWindow {
        TaskWindow {
            first_needed: chunks_before(&self.train, window.first_needed),
            end: chunks_before(&self.train, window.end),
        }
    }

    /// Tasks that may be in flight or held at once: the window, plus one chunk's replay per
    /// worker (what the episode queue must hold so that no send ever waits on a full queue).
    pub fn outstanding_tasks(&self) -> usize {
        self.window_tasks() + self.workers * self.train.play_chunk.max(1)
    }

    /// The largest episode sample, in words.
    pub fn max_record_words(&self) -> usize {
        max_record_words(&self.train)
    }
}
