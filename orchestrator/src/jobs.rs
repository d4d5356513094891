//! The jobs files of a run folder: every finished job, one JSON line each.
//!
//! A process appends to a file of its own, so no two processes write one file: `jobs.jsonl`
//! for a local run, `jobs-shard{K}of{N}.jsonl` for shard K of N (`--shard`), and
//! `jobs-policies.jsonl` for the named policies trained ahead of a sharded run. What a run
//! has done is the union of all of them.

use std::collections::HashMap;
use std::io::{Read as _, Seek as _, SeekFrom, Write as _};
use std::path::{Path, PathBuf};
use std::sync::Mutex;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use uav_report::{CurveRow, SolveRow};

use crate::experiment::{Experiment, PolicySource};

/// The local run's jobs file.
pub const LOCAL: &str = "jobs.jsonl";
/// The jobs file of the named policies of a sharded run.
pub const POLICIES: &str = "jobs-policies.jsonl";

/// The jobs file of shard `index` of `count`.
pub fn shard_file(index: usize, count: usize) -> String {
    format!("jobs-shard{index}of{count}.jsonl")
}

/// The jobs files in `dir`, in name order.
pub fn files(dir: &Path) -> Vec<PathBuf> {
    let mut files: Vec<PathBuf> = std::fs::read_dir(dir)
        .into_iter()
        .flatten()
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            p.file_name()
                .and_then(|n| n.to_str())
                .is_some_and(|n| n.starts_with("jobs") && n.ends_with(".jsonl"))
        })
        .collect();
    files.sort();
    files
}

/// One line of a jobs file: a finished job.
#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Record {
    /// A named policy is ready at `checkpoint`.
    Policy { name: String, checkpoint: PathBuf },
    /// A training job's curve.
    Train { job: String, rows: Vec<CurveRow> },
    /// A solve job's row.
    Solve(Box<SolveRow>),
}

/// What the jobs files of a run folder hold.
#[derive(Default)]
pub struct Done {
    pub policies: HashMap<String, PathBuf>,
    pub train: HashMap<String, Vec<CurveRow>>,
    pub solve: HashMap<String, SolveRow>,
    /// How many records each job id has, over all files (a job done twice shows here).
    pub records: HashMap<String, usize>,
}

impl Done {
    /// Reads every jobs file of `dir`. A torn line (a process killed mid-write) is
    /// dropped: that job runs again.
    pub fn read(dir: &Path) -> anyhow::Result<Done> {
        let mut done = Done::default();
        for path in files(dir) {
            let text = std::fs::read_to_string(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            for record in text.lines().filter_map(|l| serde_json::from_str(l).ok()) {
                done.add(record);
            }
        }
        Ok(done)
    }

    fn add(&mut self, record: Record) {
        let id = match record {
            Record::Policy { name, checkpoint } => {
                self.policies.insert(name.clone(), checkpoint);
                format!("policy:{name}")
            }
            Record::Train { job, rows } => {
                self.train.insert(job.clone(), rows);
                job
            }
            Record::Solve(row) => {
                let id = row.job.clone();
                self.solve.insert(id.clone(), *row);
                id
            }
        };
        *self.records.entry(id).or_default() += 1;
    }

    /// The jobs of `exp` not done yet: (training jobs, solve jobs).
    pub fn missing(&self, exp: &Experiment) -> (usize, usize) {
        let train = exp
            .train
            .iter()
            .filter(|j| !self.train.contains_key(&j.id))
            .count();
        let solve = exp
            .solve
            .iter()
            .filter(|j| !self.solve.contains_key(&j.id))
            .count();
        (train, solve)
    }
}

/// The jobs files of a run folder read as they grow, for a waiting process that looks
/// often: each look parses only the whole lines appended since the last one (a torn last
/// line waits for its end, and is dropped as [`Done::read`] drops it).
#[derive(Default)]
pub struct Follow {
    /// Bytes of each file taken so far.
    taken: HashMap<PathBuf, u64>,
    pub done: Done,
}

impl Follow {
    /// Takes what the files gained since the last look; whether there was anything.
    pub fn look(&mut self, dir: &Path) -> anyhow::Result<bool> {
        use std::io::{Read, Seek, SeekFrom};
        let mut grew = false;
        for path in files(dir) {
            let at = self.taken.get(&path).copied().unwrap_or(0);
            let len = std::fs::metadata(&path).map_or(0, |m| m.len());
            if len < at {
                // Jobs files are only appended to; one that shrank is read afresh, all of it.
                *self = Follow::default();
                return self.look(dir).map(|_| true);
            }
            if len == at {
                continue;
            }
            let mut file = std::fs::File::open(&path)
                .with_context(|| format!("reading {}", path.display()))?;
            file.seek(SeekFrom::Start(at))?;
            let mut bytes = Vec::new();
            file.take(len - at).read_to_end(&mut bytes)?;
            let Some(end) = bytes.iter().rposition(|&b| b == b'\n') else {
                continue;
            };
            let text = String::from_utf8_lossy(&bytes[..end]);
            for record in text.lines().filter_map(|l| serde_json::from_str(l).ok()) {
                self.done.add(record);
            }
            self.taken.insert(path, at + end as u64 + 1);
            grew = true;
        }
        Ok(grew)
    }
}

/// The named policies the solve jobs use, each once, in name order.
pub fn used_policies(exp: &Experiment) -> Vec<&str> {
    let mut used: Vec<&str> = exp.solve.iter().filter_map(|j| j.policy()).collect();
    used.sort();
    used.dedup();
    used
}

impl Done {
    /// Named policy `name`'s checkpoint when it is ready: a checkpoint file, a training
    /// file's existing `checkpoint`, or the one this run trained.
    pub fn policy(&self, exp: &Experiment, name: &str) -> Option<PathBuf> {
        match &exp.policies[name] {
            PolicySource::Checkpoint(path) => Some(path.clone()),
            PolicySource::Train { train, .. } => train
                .checkpoint
                .iter()
                .chain(self.policies.get(name))
                .find(|c| c.exists())
                .cloned(),
        }
    }

    /// The named policies the solve jobs use that are not ready.
    pub fn missing_policies<'a>(&self, exp: &'a Experiment) -> Vec<&'a str> {
        used_policies(exp)
            .into_iter()
            .filter(|name| self.policy(exp, name).is_none())
            .collect()
    }
}

/// Appends records to one jobs file, a line each, from any thread.
pub struct JobLog {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

impl JobLog {
    /// Opens `path` for appending. A torn last line is ended first, so the next record
    /// starts a line of its own.
    pub fn open(path: PathBuf) -> anyhow::Result<JobLog> {
        let mut file = std::fs::OpenOptions::new()
            .create(true)
            .read(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        let len = file.metadata()?.len();
        if len > 0 {
            let mut last = [0u8];
            file.seek(SeekFrom::Start(len - 1))?;
            file.read_exact(&mut last)?;
            if last[0] != b'\n' {
                file.write_all(b"\n")
                    .with_context(|| format!("writing {}", path.display()))?;
            }
        }
        Ok(JobLog {
            path,
            file: Mutex::new(file),
        })
    }

    pub fn path(&self) -> &Path {
        &self.path
    }

    pub fn append(&self, record: &Record) -> anyhow::Result<()> {
        let mut line = serde_json::to_string(record)?;
        line.push('\n');
        let mut file = self.file.lock().expect("the job log's lock");
        file.write_all(line.as_bytes())
            .and_then(|_| file.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Appends a policy record named `name` to the jobs file at `path`, as a job would.
    fn append(path: &Path, name: &str) {
        let record = Record::Policy {
            name: name.into(),
            checkpoint: PathBuf::from("p.safetensors"),
        };
        JobLog::open(path.to_path_buf())
            .unwrap()
            .append(&record)
            .unwrap();
    }

    /// Cuts a record short at the end of the file at `path`, as a killed process would.
    fn tear(path: &Path) {
        let mut text = std::fs::read_to_string(path).unwrap();
        text.push_str(r#"{"kind":"policy","na"#);
        std::fs::write(path, text).unwrap();
    }

    fn names(done: &Done) -> Vec<String> {
        let mut n: Vec<String> = done.policies.keys().cloned().collect();
        n.sort();
        n
    }

    #[test]
    fn a_torn_line_is_dropped_and_the_next_record_starts_a_line() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join(LOCAL);
        append(&path, "a");
        tear(&path);
        append(&path, "b");
        append(&dir.path().join(shard_file(1, 2)), "c");
        let done = Done::read(dir.path()).unwrap();
        assert_eq!(names(&done), ["a", "b", "c"]);
        assert!(done.records.values().all(|&n| n == 1));
    }

    #[test]
    fn following_the_files_as_they_grow_takes_what_reading_them_takes() {
        let dir = tempfile::tempdir().unwrap();
        let mut follow = Follow::default();
        assert!(!follow.look(dir.path()).unwrap());
        let path = dir.path().join(shard_file(0, 2));
        append(&path, "a");
        assert!(follow.look(dir.path()).unwrap());
        assert!(!follow.look(dir.path()).unwrap(), "nothing new");
        // A record half written waits for its line's end; a torn one is dropped.
        tear(&path);
        assert!(!follow.look(dir.path()).unwrap());
        append(&path, "b");
        append(&dir.path().join(shard_file(1, 2)), "c");
        assert!(follow.look(dir.path()).unwrap());
        let read = Done::read(dir.path()).unwrap();
        assert_eq!(names(&follow.done), ["a", "b", "c"]);
        assert_eq!(names(&follow.done), names(&read));
        assert_eq!(follow.done.records, read.records);
        // A file that shrank is read afresh.
        std::fs::write(&path, "").unwrap();
        assert!(follow.look(dir.path()).unwrap());
        assert_eq!(names(&follow.done), ["c"]);
    }
}
