//! The three stages of a run, each appending its finished jobs to the process's jobs file:
//! the named policies the RL methods need (trained on the fleet when their checkpoint is
//! missing), the training jobs (one fleet run each, one after the other), and the solve
//! jobs (across the cores with rayon, `item.rs`; the exact solver's each in a process of
//! its own, `alone.rs`). A shard (`--shard K/N`) takes its share of the training and solve
//! jobs (`shard.rs`) and trains no policy.

use std::collections::HashMap;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use rayon::prelude::*;
use uav_plan::{RunFolder, read_curve};
use uav_report::{CurveRow, SolveRow};
use uav_solvers::Solver;

use super::alone::{runs_alone, solve_alone};
use super::item::solve_item;
use crate::experiment::{Experiment, PolicySource, SolveJob, TrainJob};
use crate::export::{Replace, export};
use crate::jobs::{Done, JobLog, Record, used_policies};
use crate::shard::{Shard, item_shards, work_items};
use crate::training::{Ended, Runner, train_to_total};

/// A stage stopped by Ctrl-C.
pub struct Interrupted;

/// What the stages of one process share.
pub struct Stages<'a> {
    pub exp: &'a Experiment,
    pub dir: &'a Path,
    /// What the run folder's jobs files held when the process started.
    pub done: &'a Done,
    pub log: &'a JobLog,
    pub stop: &'a AtomicBool,
    pub shard: Option<Shard>,
    /// `--batch` of the RL decoders.
    pub batch: usize,
}

/// A job id as a folder name.
fn folder_name(id: &str) -> String {
    id.chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "=.,-_".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect()
}

impl Stages<'_> {
    /// This process's solve work items, their done jobs left out.
    fn solve_items(&self) -> Vec<Vec<&SolveJob>> {
        let items = work_items(&self.exp.solve, self.batch);
        let shards = match self.shard {
            Some(s) => item_shards(&items, self.exp.train.len(), s.count),
            None => Vec::new(),
        };
        items
            .into_iter()
            .enumerate()
            .filter(|(j, _)| self.shard.is_none_or(|s| shards[*j] == s.index))
            .map(|(_, item)| {
                item.into_iter()
                    .filter(|job| !self.done.solve.contains_key(&job.id))
                    .collect::<Vec<_>>()
            })
            .filter(|item| !item.is_empty())
            .collect()
    }

    /// Stage 1: a checkpoint for every named policy this process's solve jobs use. A
    /// shard trains none: one that is missing is an error.
    pub fn policies(&self) -> anyhow::Result<Result<HashMap<String, PathBuf>, Interrupted>> {
        let used: Vec<&str> = match self.shard {
            None => used_policies(self.exp),
            Some(_) => {
                let mut used: Vec<&str> = self
                    .solve_items()
                    .iter()
                    .flatten()
                    .filter_map(|j| j.policy())
                    .collect();
                used.sort();
                used.dedup();
                used
            }
        };
        let mut out = HashMap::new();
        for name in used {
            if let Some(path) = self.done.policy(self.exp, name) {
                out.insert(name.to_string(), path);
                continue;
            }
            let PolicySource::Train { train, .. } = &self.exp.policies[name] else {
                unreachable!("a checkpoint source is always ready");
            };
            if let Some(shard) = self.shard {
                bail!(
                    "shard {shard}: policy `{name}` is not trained yet; `orchestrator run {} \
                     --dir {} --policies-only` trains it (the Slurm executor does, first)",
                    self.exp.file.display(),
                    self.dir.display()
                );
            }
            let target = train.checkpoint.clone().unwrap_or_else(|| {
                self.dir
                    .join("policies")
                    .join(format!("{name}.safetensors"))
            });
            let work = self.dir.join("policies").join(folder_name(name));
            eprintln!(
                "policy `{name}`: no checkpoint at {}; training it in {}",
                target.display(),
                work.display()
            );
            let (config, network) = train.config().map_err(anyhow::Error::msg)?;
            let ended =
                train_to_total(&config, network, &Runner::for_file(train), &work, self.stop)
                    .with_context(|| format!("training policy `{name}`"))?;
            if matches!(ended, Ended::Stopped { .. }) {
                return Ok(Err(Interrupted));
            }
            // Trained only because `target` was missing: a file that appeared there
            // meanwhile is not replaced.
            export(
                &RunFolder::new(&work).kept(config.keep),
                &target,
                Replace::Missing,
                false,
            )
            .with_context(|| format!("policy `{name}`"))?;
            println!(
                "policy `{name}`: exported to {} (trained in {})",
                target.display(),
                work.display()
            );
            self.log.append(&Record::Policy {
                name: name.to_string(),
                checkpoint: target.clone(),
            })?;
            out.insert(name.to_string(), target);
        }
        Ok(Ok(out))
    }

    /// Stage 2: this process's training jobs, one fleet run each.
    pub fn train_jobs(&self) -> anyhow::Result<Result<(), Interrupted>> {
        let jobs = &self.exp.train;
        for (i, job) in jobs.iter().enumerate() {
            if self.done.train.contains_key(&job.id) || self.shard.is_some_and(|s| !s.has_train(i))
            {
                continue;
            }
            let out = self.dir.join("train").join(folder_name(&job.id));
            eprintln!("training job {}/{}: {}", i + 1, jobs.len(), job.id);
            let (config, network) = job.train.config().map_err(anyhow::Error::msg)?;
            let ended = train_to_total(
                &config,
                network,
                &Runner::for_file(&job.train),
                &out,
                self.stop,
            )
            .with_context(|| format!("training job {}", job.id))?;
            if matches!(ended, Ended::Stopped { .. }) {
                return Ok(Err(Interrupted));
            }
            self.log.append(&Record::Train {
                job: job.id.clone(),
                rows: curve_rows(&RunFolder::new(&out), job)?,
            })?;
        }
        Ok(Ok(()))
    }

    /// Stage 3: this process's solve jobs across the cores.
    pub fn solve_jobs(
        &self,
        checkpoints: &HashMap<String, PathBuf>,
    ) -> anyhow::Result<Result<(), Interrupted>> {
        let items = self.solve_items();
        let todo: usize = items.iter().map(Vec::len).sum();
        // Jobs run in parallel on rayon's threads: one libtorch thread each.
        tch::set_num_threads(1);
        let bar = crate::progress::Progress::new("solve", "jobs", todo as u64);
        if todo > 0 {
            eprintln!(
                "solving {todo} jobs ({} done before) on {} threads",
                self.done.solve.len(),
                rayon::current_num_threads()
            );
        }
        items
            .par_iter()
            .map_init(HashMap::<String, Box<dyn Solver>>::new, |solvers, item| {
                if self.stop.load(Ordering::Relaxed) {
                    return Ok(());
                }
                let rows = match item.iter().all(|j| runs_alone(j)) {
                    true => item
                        .iter()
                        .map(|j| solve_alone(j).with_context(|| format!("job {}", j.id)))
                        .collect::<anyhow::Result<Vec<_>>>()?,
                    false => solve_item(item, checkpoints, solvers)
                        .with_context(|| format!("job {}", item[0].id))?,
                };
                for row in &rows {
                    self.log.append(&Record::Solve(Box::new(row.clone())))?;
                }
                bar.inc(rows.len() as u64);
                Ok(())
            })
            .collect::<anyhow::Result<()>>()?;
        bar.finish();
        if self.stop.load(Ordering::Relaxed) {
            return Ok(Err(Interrupted));
        }
        Ok(Ok(()))
    }
}

/// Every job's rows, in grid order, from what the jobs files hold; or how many of each
/// kind are missing.
pub fn gather(
    exp: &Experiment,
    done: &Done,
) -> Result<(Vec<CurveRow>, Vec<SolveRow>), (usize, usize)> {
    let missing = done.missing(exp);
    if missing != (0, 0) {
        return Err(missing);
    }
    let curves = exp
        .train
        .iter()
        .flat_map(|j| done.train[&j.id].iter().cloned())
        .collect();
    let rows = exp
        .solve
        .iter()
        .map(|j| done.solve[&j.id].clone())
        .collect();
    Ok((curves, rows))
}

/// A training job's curve as frame rows.
fn curve_rows(folder: &RunFolder, job: &TrainJob) -> anyhow::Result<Vec<CurveRow>> {
    let t = &job.train;
    Ok(read_curve(&folder.curve())?
        .into_iter()
        .map(|p| CurveRow {
            job: job.id.clone(),
            train_scales: t.scales.join("+"),
            baseline: t.baseline.as_str().into(),
            precision: t.precision.as_str().into(),
            step_fraction: t.step_fraction,
            seed: t.seed,
            episodes: t.episodes as u32,
            episodes_per_update: t.episodes_per_update as u32,
            samples_per_instance: t.samples_per_instance as u32,
            lr_policy: t.lr_policy,
            lr_critic: t.lr_critic,
            gamma: t.gamma,
            episode: p.episode as u32,
            scale: format!("{}x{}", p.scale.0, p.scale.1),
            sampled_effectiveness: p.sampled_effectiveness,
            loss: p.loss,
            critic_loss: p.critic_loss,
            entropy: p.entropy,
            validation_greedy: p.validation_greedy,
            validation_ratio: p.validation_ratio,
        })
        .collect())
}
