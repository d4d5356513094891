//! `orchestrator run`: an experiment file, end to end.
//!
//! Three stages, each resumable: the named policies the RL methods need (trained on the
//! fleet when their checkpoint is missing), the training jobs of `[train]` (one fleet run
//! each, one after the other), and the solve jobs of `[solve]` (across the cores with
//! rayon). Every finished job is appended to `jobs.jsonl` in the run folder
//! `{out}/{name}/{timestamp}/` as it finishes; Ctrl-C lets the jobs in progress finish,
//! keeps them and stops; `--resume` continues the newest run folder of the experiment and
//! runs only what `jobs.jsonl` does not hold. At the end the rows become Polars frames
//! (`results.parquet`, `curves.parquet`), and the reports are drawn from them
//! (`orchestrator report` redraws them).

use std::collections::HashMap;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};
use uav_model::Scenario;
use uav_model::generator::generate;
use uav_model::swarm_cost;
use uav_plan::{RunFolder, read_curve};
use uav_policy::PolicyCheckpoint;
use uav_report::frames::{curve_frame, solve_frame, write_parquet};
use uav_report::{CURVES, CurveRow, RESULTS, RunReport, SolveRow, write_reports};
use uav_solvers::{Solved, Solver, solve_timed_batch};

use crate::experiment::{Experiment, Override, PolicySource, SolveJob, TrainJob, p_mode_name};
use crate::export::{Replace, export};
use crate::training::{Ended, Runner, train_to_total};

#[derive(clap::Args)]
pub struct Args {
    /// The experiment file, e.g. experiments/table5.toml.
    config: PathBuf,
    /// Results root: the run goes to OUT/{name}/{timestamp}/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Continue the newest run folder of this experiment under OUT: finished jobs are
    /// kept, the others are run.
    #[arg(long)]
    resume: bool,
    /// Replace or add a key before the file is checked: `solve.KEY=VALUE` or
    /// `solve.grid.KEY=[...]` (also `train.`), e.g. `--set train.grid.scale='["10x10"]'`.
    /// Repeatable; the manifest records it.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    set: Vec<Override>,
    /// RL methods: decode up to N instances of one grid point (its repeats) as one batch;
    /// 0 (the default): all of them; 1: one by one. A row's `seconds` is then the batch's
    /// wall time divided by its instances, and its `batch` says how many.
    #[arg(long, default_value_t = 0)]
    batch: usize,
}

/// One line of `jobs.jsonl`: a finished job.
#[derive(Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
enum Record {
    /// A named policy is ready at `checkpoint`.
    Policy { name: String, checkpoint: PathBuf },
    /// A training job's curve.
    Train { job: String, rows: Vec<CurveRow> },
    /// A solve job's row.
    Solve(Box<SolveRow>),
}

/// What `jobs.jsonl` holds.
#[derive(Default)]
struct Done {
    policies: HashMap<String, PathBuf>,
    train: HashMap<String, Vec<CurveRow>>,
    solve: HashMap<String, SolveRow>,
}

impl Done {
    /// Reads `jobs.jsonl`. A torn last line (the run was killed mid-write) is dropped:
    /// that job runs again.
    fn read(path: &Path) -> anyhow::Result<Done> {
        let mut done = Done::default();
        if !path.exists() {
            return Ok(done);
        }
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        for record in text.lines().filter_map(|l| serde_json::from_str(l).ok()) {
            match record {
                Record::Policy { name, checkpoint } => {
                    done.policies.insert(name, checkpoint);
                }
                Record::Train { job, rows } => {
                    done.train.insert(job, rows);
                }
                Record::Solve(row) => {
                    done.solve.insert(row.job.clone(), *row);
                }
            }
        }
        Ok(done)
    }
}

/// Appends records to `jobs.jsonl`, one line each, from any thread.
struct JobLog {
    path: PathBuf,
    file: Mutex<std::fs::File>,
}

impl JobLog {
    fn open(path: PathBuf) -> anyhow::Result<JobLog> {
        let file = std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&path)
            .with_context(|| format!("opening {}", path.display()))?;
        Ok(JobLog {
            path,
            file: Mutex::new(file),
        })
    }

    fn append(&self, record: &Record) -> anyhow::Result<()> {
        let mut line = serde_json::to_string(record)?;
        line.push('\n');
        let mut file = self.file.lock().expect("the job log's lock");
        file.write_all(line.as_bytes())
            .and_then(|_| file.flush())
            .with_context(|| format!("writing {}", self.path.display()))
    }
}

/// The newest run folder of experiment `name` under `out`.
fn newest_run(out: &Path, name: &str) -> anyhow::Result<PathBuf> {
    let root = out.join(name);
    let mut dirs: Vec<PathBuf> = std::fs::read_dir(&root)
        .with_context(|| format!("--resume: no runs of `{name}` under {}", root.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.join("jobs.jsonl").exists())
        .collect();
    dirs.sort();
    dirs.pop().with_context(|| {
        format!(
            "--resume: no run folder with a jobs.jsonl under {}",
            root.display()
        )
    })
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

/// A stage stopped by Ctrl-C.
struct Interrupted;

/// What the stages give: the curves and the solve rows, or an interruption.
type Staged = Result<(Vec<CurveRow>, Vec<SolveRow>), Interrupted>;

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    // Everything is checked before anything is written.
    let exp = Experiment::read_with(&args.config, &args.set)?;
    let dir = if args.resume {
        newest_run(&args.out, &exp.name)?
    } else {
        args.out
            .join(&exp.name)
            .join(chrono::Utc::now().format("%Y%m%d-%H%M%S").to_string())
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let done = Done::read(&dir.join("jobs.jsonl"))?;
    let log = JobLog::open(dir.join("jobs.jsonl"))?;
    let earlier_wall = crate::manifest::read_wall(&dir);
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let started = std::time::Instant::now();
    eprintln!(
        "{}: {} training jobs, {} solve jobs; results in {}",
        exp.name,
        exp.train.len(),
        exp.solve.len(),
        dir.display()
    );
    let stages = (|| -> anyhow::Result<Staged> {
        let checkpoints = match policies(&exp, &dir, &done, &log, &stop)? {
            Ok(c) => c,
            Err(i) => return Ok(Err(i)),
        };
        let curves = match train_jobs(&exp.train, &dir, &done, &log, &stop)? {
            Ok(c) => c,
            Err(i) => return Ok(Err(i)),
        };
        let rows = match solve_jobs(&exp.solve, args.batch, &checkpoints, &done, &log, &stop)? {
            Ok(r) => r,
            Err(i) => return Ok(Err(i)),
        };
        Ok(Ok((curves, rows)))
    })()?;
    let wall = earlier_wall + started.elapsed().as_secs_f64();
    let Ok((curves, rows)) = stages else {
        crate::manifest::write(&exp, &dir, wall, false)?;
        eprintln!(
            "interrupted: the finished jobs are in {}; continue with `orchestrator run {} --resume{}`",
            dir.join("jobs.jsonl").display(),
            args.config.display(),
            if args.out == Path::new("results") {
                String::new()
            } else {
                format!(" --out {}", args.out.display())
            }
        );
        return Ok(ExitCode::from(130));
    };
    if !exp.solve.is_empty() {
        write_parquet(&mut solve_frame(&rows)?, &dir.join(RESULTS))?;
    }
    if !exp.train.is_empty() {
        write_parquet(&mut curve_frame(&curves)?, &dir.join(CURVES))?;
    }
    let manifest = crate::manifest::write(&exp, &dir, wall, true)?;
    let report = RunReport {
        dir: dir.clone(),
        name: exp.name.clone(),
        source: manifest.source,
        kinds: exp.reports.clone(),
    };
    let written = write_reports(&report)?;
    println!(
        "{}: {} solves, {} training curves in {:.1} s; wrote {} files in {}",
        exp.name,
        rows.len(),
        exp.train.len(),
        wall,
        written.files.len() + 2,
        dir.display()
    );
    Ok(ExitCode::SUCCESS)
}

/// Stage 1: a checkpoint for every named policy the solve jobs use.
fn policies(
    exp: &Experiment,
    dir: &Path,
    done: &Done,
    log: &JobLog,
    stop: &AtomicBool,
) -> anyhow::Result<Result<HashMap<String, PathBuf>, Interrupted>> {
    let mut used: Vec<&str> = exp.solve.iter().filter_map(|j| j.policy()).collect();
    used.sort();
    used.dedup();
    let mut out = HashMap::new();
    for name in used {
        let path = match &exp.policies[name] {
            PolicySource::Checkpoint(path) => path.clone(),
            PolicySource::Train { train, .. } => match (&train.checkpoint, done.policies.get(name))
            {
                (Some(c), _) if c.exists() => c.clone(),
                (_, Some(c)) if c.exists() => c.clone(),
                _ => {
                    let target = train.checkpoint.clone().unwrap_or_else(|| {
                        dir.join("policies").join(format!("{name}.safetensors"))
                    });
                    let work = dir.join("policies").join(folder_name(name));
                    eprintln!(
                        "policy `{name}`: no checkpoint at {}; training it in {}",
                        target.display(),
                        work.display()
                    );
                    let (config, network) = train.config().map_err(anyhow::Error::msg)?;
                    let ended =
                        train_to_total(&config, network, &Runner::for_file(train), &work, stop)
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
                    log.append(&Record::Policy {
                        name: name.to_string(),
                        checkpoint: target.clone(),
                    })?;
                    target
                }
            },
        };
        out.insert(name.to_string(), path);
    }
    Ok(Ok(out))
}

/// Stage 2: the training jobs, one fleet run each; their curves.
fn train_jobs(
    jobs: &[TrainJob],
    dir: &Path,
    done: &Done,
    log: &JobLog,
    stop: &AtomicBool,
) -> anyhow::Result<Result<Vec<CurveRow>, Interrupted>> {
    let mut curves = Vec::new();
    for (i, job) in jobs.iter().enumerate() {
        if let Some(rows) = done.train.get(&job.id) {
            curves.extend(rows.iter().cloned());
            continue;
        }
        let out = dir.join("train").join(folder_name(&job.id));
        eprintln!("training job {}/{}: {}", i + 1, jobs.len(), job.id);
        let (config, network) = job.train.config().map_err(anyhow::Error::msg)?;
        let ended = train_to_total(&config, network, &Runner::for_file(&job.train), &out, stop)
            .with_context(|| format!("training job {}", job.id))?;
        if matches!(ended, Ended::Stopped { .. }) {
            return Ok(Err(Interrupted));
        }
        let rows = curve_rows(&RunFolder::new(&out), job)?;
        log.append(&Record::Train {
            job: job.id.clone(),
            rows: rows.clone(),
        })?;
        curves.extend(rows);
    }
    Ok(Ok(curves))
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

/// Stage 3: the solve jobs across the cores; every row in job order.
fn solve_jobs(
    jobs: &[SolveJob],
    batch: usize,
    checkpoints: &HashMap<String, PathBuf>,
    done: &Done,
    log: &JobLog,
    stop: &AtomicBool,
) -> anyhow::Result<Result<Vec<SolveRow>, Interrupted>> {
    let mut todo: Vec<&SolveJob> = jobs
        .iter()
        .filter(|j| !done.solve.contains_key(&j.id))
        .collect();
    // Run the methods of an instance together, so the threads mostly run different methods
    // side by side (a MILP beside a policy's forward passes). In grid order they ran the
    // same RL decoder side by side, and each RL job took about 1.5 times as long (Table 5,
    // rl-sample-10 at 50x10: 137 s against 88 s). The results keep the grid's order.
    todo.sort_by(|a, b| a.instance.cmp(&b.instance));
    // Jobs run in parallel on rayon's threads: one libtorch thread each.
    tch::set_num_threads(1);
    let bar = crate::progress::Progress::new("solve", "jobs", todo.len() as u64);
    if !todo.is_empty() {
        eprintln!(
            "solving {} jobs ({} done before) on {} threads",
            todo.len(),
            jobs.len() - todo.len(),
            rayon::current_num_threads()
        );
    }
    let fresh = work_items(&todo, batch)
        .par_iter()
        .map_init(HashMap::<String, Box<dyn Solver>>::new, |solvers, item| {
            if stop.load(Ordering::Relaxed) {
                return Ok(Vec::new());
            }
            let rows = solve_item(item, checkpoints, solvers)
                .with_context(|| format!("job {}", item[0].id))?;
            for row in &rows {
                log.append(&Record::Solve(Box::new(row.clone())))?;
            }
            bar.inc(rows.len() as u64);
            Ok(rows)
        })
        .collect::<anyhow::Result<Vec<Vec<SolveRow>>>>()?;
    bar.finish();
    if stop.load(Ordering::Relaxed) {
        return Ok(Err(Interrupted));
    }
    let mut fresh: HashMap<String, SolveRow> = fresh
        .into_iter()
        .flatten()
        .map(|r| (r.job.clone(), r))
        .collect();
    Ok(Ok(jobs
        .iter()
        .map(|j| {
            fresh
                .remove(&j.id)
                .or_else(|| done.solve.get(&j.id).cloned())
                .expect("every job is solved")
        })
        .collect()))
}

/// What one thread solves at once: one job, or the jobs an RL decoder solves as one batch
/// (one method, one grid point's repeats, at most `batch` of them; 0: all), in the order
/// of their first job.
fn work_items<'a>(todo: &[&'a SolveJob], batch: usize) -> Vec<Vec<&'a SolveJob>> {
    let mut items: Vec<Vec<&SolveJob>> = Vec::new();
    let mut open: HashMap<(&str, &str), usize> = HashMap::new();
    for &job in todo {
        if !job.method().needs_policy() {
            items.push(vec![job]);
            continue;
        }
        let key = (job.solver.as_str(), job.group.as_str());
        match open.get(&key) {
            Some(&i) if batch == 0 || items[i].len() < batch => items[i].push(job),
            _ => {
                open.insert(key, items.len());
                items.push(vec![job]);
            }
        }
    }
    items
}

/// Solves one work item, with a solver built once per thread and method.
fn solve_item(
    item: &[&SolveJob],
    checkpoints: &HashMap<String, PathBuf>,
    solvers: &mut HashMap<String, Box<dyn Solver>>,
) -> anyhow::Result<Vec<SolveRow>> {
    let first = item[0];
    if !solvers.contains_key(&first.solver) {
        let rl = PolicyCheckpoint::cpu(
            first
                .policy()
                .map(|p| checkpoints[p].clone())
                .unwrap_or_default(),
        );
        let solver = first.method().build(&first.solver_options(), &rl)?;
        solvers.insert(first.solver.clone(), solver);
    }
    let solver = solvers[&first.solver].as_ref();
    let scenarios: Vec<Scenario> = item
        .iter()
        .map(|j| generate(&j.generator(), j.point.seed))
        .collect();
    let refs: Vec<&Scenario> = scenarios.iter().collect();
    let seeds: Vec<u64> = item.iter().map(|j| j.point.seed).collect();
    let solved = solve_timed_batch(solver, &refs, &seeds)?;
    Ok(item
        .iter()
        .zip(&scenarios)
        .zip(solved)
        .map(|((job, scenario), solved)| row(job, scenario, solved))
        .collect())
}

/// A solve's row of the results.
fn row(job: &SolveJob, scenario: &Scenario, solved: Solved) -> SolveRow {
    let p = &job.point;
    let cost = swarm_cost(scenario);
    SolveRow {
        job: job.id.clone(),
        uavs: job.uavs() as u32,
        targets: job.targets() as u32,
        layout: p.layout.as_str().into(),
        p_mode: p_mode_name(p.p_mode).into(),
        distance_model: p.distance_model.as_str().into(),
        time_limit_h: p.time_limit_h,
        seed: p.seed,
        instance: job.instance.clone(),
        method: job.method().name(),
        policy: job.policy().map(str::to_string),
        ga_generations: job.ga().map(|g| g.0 as u32),
        ga_population: job.ga().map(|g| g.1 as u32),
        effectiveness: solved.effectiveness,
        benefit: solved.effectiveness - cost,
        cost,
        seconds: solved.seconds,
        batch: solved.batch as u32,
        tasks: solved.solution.n_tasks() as u32,
        feasible: solved.feasible(),
        upper_bound: solved.bounds.as_ref().map(|b| b.upper),
        status: solved
            .bounds
            .as_ref()
            .map(|b| b.status.as_str().to_string()),
    }
}
