//! The files of a training run's folder, named in one place.

use std::path::{Path, PathBuf};

/// A training run's folder (`train --out`, a training job's folder of `orchestrator run`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunFolder {
    pub dir: PathBuf,
}

impl RunFolder {
    pub fn new(dir: impl Into<PathBuf>) -> Self {
        RunFolder { dir: dir.into() }
    }

    /// The policy with its training state, written after every chunk and on Ctrl-C.
    pub fn checkpoint(&self) -> PathBuf {
        self.dir.join("policy.safetensors")
    }

    /// The policy of the best validation so far (without training state), with
    /// `keep = "best"`.
    pub fn best(&self) -> PathBuf {
        self.dir.join("best.safetensors")
    }

    /// The policy a finished run exports: the best validated one with `keep = "best"`
    /// (where one was saved), else the last.
    pub fn kept(&self, keep: crate::Keep) -> PathBuf {
        match keep {
            crate::Keep::Best if self.best().exists() => self.best(),
            _ => self.checkpoint(),
        }
    }

    /// The training curve, one line per episode.
    pub fn curve(&self) -> PathBuf {
        self.dir.join("curve.csv")
    }

    /// The plan every fleet process reads.
    pub fn fleet_plan(&self) -> PathBuf {
        self.dir.join("fleet.json")
    }

    /// The fleet processes' log.
    pub fn fleet_log(&self) -> PathBuf {
        self.dir.join("fleet.log")
    }

    /// The supervisor's per-second record of the fleet.
    pub fn fleet_csv(&self) -> PathBuf {
        self.dir.join("fleet.csv")
    }

    /// What each worker slot did: episodes, restarts.
    pub fn workers(&self) -> PathBuf {
        self.dir.join("workers.json")
    }

    /// The run's secret for remote workers (mode 600), when none was given.
    pub fn remote_secret(&self) -> PathBuf {
        self.dir.join("remote.secret")
    }

    /// The learner's user-password dictionary for remote workers (mode 600).
    pub fn remote_users(&self) -> PathBuf {
        self.dir.join("remote.users")
    }

    /// The learner's counters of the whole run.
    pub fn learner_summary(&self) -> PathBuf {
        self.dir.join("learner-summary.json")
    }
}

impl AsRef<Path> for RunFolder {
    fn as_ref(&self) -> &Path {
        &self.dir
    }
}
