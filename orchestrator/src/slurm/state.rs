//! `slurm/slurm.json` of a run folder: how the run was submitted (the experiment file, its
//! `--set` overrides, the shard count) and every submission's Slurm job id, so that
//! `--resume` keeps the shards and `orchestrator status` finds the jobs and their logs.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

/// What the run folder's Slurm jobs are.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct SlurmRun {
    /// The experiment file, absolute.
    pub config: PathBuf,
    /// The `--set` overrides, as given.
    pub sets: Vec<String>,
    /// `--batch` of the RL decoders.
    pub batch: usize,
    /// N of every `--shard K/N`.
    pub shards: usize,
    /// The folder the jobs run in (relative paths of the experiment file start there).
    pub cwd: PathBuf,
    pub submissions: Vec<Submission>,
}

/// One `sbatch`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Submission {
    /// Slurm's job id (of the array, for shards).
    pub job: String,
    /// The shards it runs; empty: the named policies (`--policies-only`).
    pub shards: Vec<usize>,
    /// When (UTC, RFC 3339).
    pub at: String,
}

impl Submission {
    /// The Slurm id of shard `k`'s task in this submission (`JOB_K`), or the job's.
    pub fn task(&self, k: Option<usize>) -> String {
        match k {
            Some(k) => format!("{}_{k}", self.job),
            None => self.job.clone(),
        }
    }
}

impl SlurmRun {
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("slurm").join("slurm.json")
    }

    /// The run folder's Slurm record, if it was submitted to Slurm.
    pub fn read(dir: &Path) -> anyhow::Result<Option<SlurmRun>> {
        let path = Self::path(dir);
        if !path.exists() {
            return Ok(None);
        }
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("reading {}", path.display()))?;
        serde_json::from_str(&text)
            .map(Some)
            .with_context(|| format!("{}: not a Slurm run record", path.display()))
    }

    pub fn write(&self, dir: &Path) -> anyhow::Result<()> {
        let path = Self::path(dir);
        std::fs::write(&path, serde_json::to_string_pretty(self)? + "\n")
            .with_context(|| format!("writing {}", path.display()))
    }

    /// Every submission's Slurm job id.
    pub fn job_ids(&self) -> Vec<String> {
        self.submissions.iter().map(|s| s.job.clone()).collect()
    }

    /// The newest submission of shard `k` (None: of the named policies).
    pub fn newest(&self, k: Option<usize>) -> Option<&Submission> {
        self.submissions.iter().rev().find(|s| match k {
            Some(k) => s.shards.contains(&k),
            None => s.shards.is_empty(),
        })
    }

    /// The log file of a task (`sbatch --output`).
    pub fn log(dir: &Path, task: &str) -> PathBuf {
        dir.join("slurm").join(format!("{task}.log"))
    }
}
