//! `orchestrator run`: an experiment file, end to end.
//!
//! Generates the instances of every scale, solves each with every method across the cores
//! (rayon), and writes `results.csv` (one row per instance and method), `{name}.md` (mean
//! +- std and mean time per method and scale, the paper's numbers beside ours) and
//! `manifest.json` (the resolved configuration, git revision, machine) under
//! `{out}/{name}/{timestamp}/`.
//!
//! Every solve is appended to `jobs.jsonl` in that folder as it finishes. Ctrl-C lets the
//! solves in progress finish, saves them and stops; `--resume` continues the newest run
//! folder of the experiment, solving only what `jobs.jsonl` does not hold yet.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use rayon::prelude::*;
use uav_model::generator::generate;
use uav_model::{Scenario, swarm_cost};
use uav_solvers::{Bounds, ProofStatus, solve_timed};

use crate::experiment::{Experiment, Scale};
use crate::paper;
use crate::report::{format_seconds, mean_std};

#[derive(clap::Args)]
pub struct Args {
    /// The experiment file, e.g. experiments/table5.toml.
    config: PathBuf,
    /// Results root: the run goes to OUT/{name}/{timestamp}/.
    #[arg(long, default_value = "results")]
    out: PathBuf,
    /// Continue the newest run folder of this experiment under OUT: finished solves are
    /// kept, the others are run.
    #[arg(long)]
    resume: bool,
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

/// The solves `jobs.jsonl` holds, by (instance, method). A torn last line (the run was
/// killed mid-write) is dropped: that solve runs again.
fn read_jobs(path: &Path) -> anyhow::Result<HashMap<(String, String), Row>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Ok(text
        .lines()
        .filter_map(|l| serde_json::from_str::<Row>(l).ok())
        .map(|r| ((r.instance.clone(), r.method.clone()), r))
        .collect())
}

/// One solve of one instance by one method (a line of `jobs.jsonl`).
#[derive(serde::Serialize, serde::Deserialize)]
struct Row {
    scale: Scale,
    instance: String,
    seed: u64,
    method: String,
    effectiveness: f64,
    benefit: f64,
    seconds: f64,
    tasks: usize,
    /// From methods that prove bounds.
    bounds: Option<Bounds>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let (exp, scales) = Experiment::read(&args.config)?;
    let options = exp.solver_options();
    let rl = crate::methods::RlOptions::default();
    // Jobs run in parallel on rayon's threads: one libtorch thread each.
    tch::set_num_threads(1);
    let methods = exp.method_names();
    let instances: Vec<(Scale, u64, Scenario)> = scales
        .iter()
        .flat_map(|&scale| {
            let cfg = exp.generator(scale);
            (0..exp.instances).map(move |k| (scale, exp.seed + k, generate(&cfg, exp.seed + k)))
        })
        .collect();
    let jobs: Vec<(&(Scale, u64, Scenario), &String)> = instances
        .iter()
        .flat_map(|inst| methods.iter().map(move |m| (inst, m)))
        .collect();

    let dir = if args.resume {
        newest_run(&args.out, &exp.name)?
    } else {
        args.out
            .join(&exp.name)
            .join(chrono::Utc::now().format("%Y%m%d-%H%M%S").to_string())
    };
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let jobs_path = dir.join("jobs.jsonl");
    let mut done = if args.resume {
        read_jobs(&jobs_path)?
    } else {
        HashMap::new()
    };
    let log = Mutex::new(
        std::fs::OpenOptions::new()
            .create(true)
            .append(true)
            .open(&jobs_path)
            .with_context(|| format!("opening {}", jobs_path.display()))?,
    );
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let todo: Vec<_> = jobs
        .iter()
        .filter(|((_, _, s), m)| !done.contains_key(&(s.name.clone(), (*m).clone())))
        .collect();

    let started = std::time::Instant::now();
    eprintln!(
        "{}: {} instances x {} methods = {} solves ({} to do) on {} threads",
        exp.name,
        instances.len(),
        methods.len(),
        jobs.len(),
        todo.len(),
        rayon::current_num_threads()
    );
    let fresh = todo
        .par_iter()
        .map(|((scale, seed, scenario), method)| {
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            let solver = crate::methods::build(method, &options, &rl)?;
            let solved = solve_timed(solver.as_ref(), scenario, *seed)?;
            let row = Row {
                scale: *scale,
                instance: scenario.name.clone(),
                seed: *seed,
                method: (*method).clone(),
                effectiveness: solved.effectiveness,
                benefit: solved.effectiveness - swarm_cost(scenario),
                seconds: solved.seconds,
                tasks: solved.solution.n_tasks(),
                bounds: solved.bounds,
            };
            let line = serde_json::to_string(&row)?;
            let mut file = log.lock().expect("the job log's lock");
            writeln!(file, "{line}").with_context(|| format!("writing {}", jobs_path.display()))?;
            Ok(Some(row))
        })
        .collect::<anyhow::Result<Vec<Option<Row>>>>()?;
    for row in fresh.into_iter().flatten() {
        done.insert((row.instance.clone(), row.method.clone()), row);
    }
    if stop.load(Ordering::Relaxed) {
        eprintln!(
            "interrupted: {} of {} solves are in {}; continue with `orchestrator run {} --resume`",
            done.len(),
            jobs.len(),
            jobs_path.display(),
            args.config.display()
        );
        return Ok(ExitCode::from(130));
    }
    let wall = started.elapsed().as_secs_f64();
    // Every row in job order, whichever run solved it.
    let rows: Vec<Row> = jobs
        .iter()
        .map(|((_, _, s), m)| {
            done.remove(&(s.name.clone(), (*m).clone()))
                .expect("every job is solved")
        })
        .collect();

    write(&dir.join("results.csv"), &csv(&exp, &rows))?;
    let table = markdown(&exp, &scales, &methods, &rows, &args.config, wall);
    write(&dir.join(format!("{}.md", exp.name)), &table)?;
    write(
        &dir.join("manifest.json"),
        &manifest(&exp, &args.config, wall)?,
    )?;
    print!("{table}");
    eprintln!("wrote {}", dir.display());
    Ok(ExitCode::SUCCESS)
}

fn write(path: &Path, text: &str) -> anyhow::Result<()> {
    std::fs::write(path, text).with_context(|| format!("writing {}", path.display()))
}

fn csv(exp: &Experiment, rows: &[Row]) -> String {
    let mut out = String::from(
        "experiment,scale,uavs,targets,instance,seed,method,effectiveness,benefit,seconds,tasks,feasible,upper_bound,status\n",
    );
    for r in rows {
        let (ub, status) = r.bounds.as_ref().map_or((String::new(), ""), |b| {
            (b.upper.to_string(), b.status.as_str())
        });
        writeln!(
            out,
            "{},{},{},{},{},{},{},{},{},{},{},true,{ub},{status}",
            exp.name,
            r.scale,
            r.scale.uavs,
            r.scale.targets,
            r.instance,
            r.seed,
            r.method,
            r.effectiveness,
            r.benefit,
            r.seconds,
            r.tasks
        )
        .unwrap();
    }
    out
}

fn markdown(
    exp: &Experiment,
    scales: &[Scale],
    methods: &[String],
    rows: &[Row],
    config: &Path,
    wall: f64,
) -> String {
    let mut md = format!(
        "# {}\n\nFrom `orchestrator run {}`: {} instances per scale (seeds {}..{}), p mode `{:?}`, \
         distance model `{}`, T = {} h; {:.1} s wall on {} threads. Each cell: mean ± sample std of \
         E(S) over the instances, then the mean solve time; the best mean per scale in bold.\n\n",
        exp.name,
        config.display(),
        exp.instances,
        exp.seed,
        exp.seed + exp.instances - 1,
        exp.generator.p_mode,
        exp.generator.distance_model.as_str(),
        exp.generator.time_limit_h,
        wall,
        rayon::current_num_threads()
    );
    md.push_str("| scale |");
    for m in methods {
        write!(md, " {m} |").unwrap();
    }
    md.push_str("\n|---|");
    md.push_str(&"---|".repeat(methods.len()));
    md.push('\n');
    for &scale in scales {
        let stats: Vec<(f64, f64, f64)> = methods
            .iter()
            .map(|m| {
                let (e, t): (Vec<f64>, Vec<f64>) = rows
                    .iter()
                    .filter(|r| r.scale == scale && &r.method == m)
                    .map(|r| (r.effectiveness, r.seconds))
                    .unzip();
                let (mean, std) = mean_std(&e);
                (mean, std, t.iter().sum::<f64>() / t.len() as f64)
            })
            .collect();
        let best = stats.iter().map(|s| s.0).fold(f64::NEG_INFINITY, f64::max);
        write!(md, "| {scale} |").unwrap();
        for (mean, std, t) in &stats {
            let cell = format!("{mean:.2} ± {std:.2}");
            let cell = if *mean == best {
                format!("**{cell}**")
            } else {
                cell
            };
            write!(md, " {cell}, {} |", format_seconds(*t)).unwrap();
        }
        md.push('\n');
    }

    let with_paper: Vec<&String> = methods
        .iter()
        .filter(|m| paper::lookup("10x3", m).is_some())
        .collect();
    if !with_paper.is_empty() {
        md.push_str(
            "\nThe paper's Table 5 (its own instances, which are not published) beside ours, \
             mean ± std and the ratio ours / paper:\n\n| scale |",
        );
        for m in &with_paper {
            write!(md, " {m} (paper) | {m} (ours / paper) |").unwrap();
        }
        md.push_str("\n|---|");
        md.push_str(&"---|---|".repeat(with_paper.len()));
        md.push('\n');
        for &scale in scales {
            write!(md, "| {scale} |").unwrap();
            for m in &with_paper {
                let ours: Vec<f64> = rows
                    .iter()
                    .filter(|r| r.scale == scale && &&r.method == m)
                    .map(|r| r.effectiveness)
                    .collect();
                match paper::lookup(&scale.to_string(), m) {
                    Some((mean, std, t)) => write!(
                        md,
                        " {mean:.2} ± {std:.2}, {} | {:.3} |",
                        format_seconds(t),
                        mean_std(&ours).0 / mean
                    )
                    .unwrap(),
                    None => md.push_str(" - | - |"),
                }
            }
            md.push('\n');
        }
    }
    if methods.iter().any(|m| m == "exact") {
        md.push_str(&gap_section(scales, methods, rows));
    }
    md
}

/// Mean gap of every method to the proven optimum, and the exact solver's own record.
fn gap_section(scales: &[Scale], methods: &[String], rows: &[Row]) -> String {
    let optimum = |instance: &str| {
        rows.iter()
            .find(|r| r.instance == instance && r.method == "exact")
            .and_then(|r| r.bounds.as_ref())
            .map(|b| b.lower)
    };
    let mut md = String::from(
        "\nMean gap to the exact optimum, (optimum - E) / optimum in percent (max in brackets); \
         then the exact solver: instances proven optimal, median and max solve time, max gap \
         (UB - LB) / LB:\n\n| scale |",
    );
    let others: Vec<&String> = methods.iter().filter(|m| *m != "exact").collect();
    for m in &others {
        write!(md, " {m} |").unwrap();
    }
    md.push_str(" exact: optimal | median time | max time | max gap |\n|---|");
    md.push_str(&"---|".repeat(others.len() + 4));
    md.push('\n');
    for &scale in scales {
        write!(md, "| {scale} |").unwrap();
        for m in &others {
            let gaps: Vec<f64> = rows
                .iter()
                .filter(|r| r.scale == scale && &&r.method == m)
                .filter_map(|r| optimum(&r.instance).map(|o| 100.0 * (o - r.effectiveness) / o))
                .collect();
            let max = gaps.iter().cloned().fold(0.0, f64::max);
            write!(md, " {:.3} ({max:.3}) |", mean_std(&gaps).0).unwrap();
        }
        let exact: Vec<&Row> = rows
            .iter()
            .filter(|r| r.scale == scale && r.method == "exact")
            .collect();
        let mut times: Vec<f64> = exact.iter().map(|r| r.seconds).collect();
        times.sort_by(f64::total_cmp);
        let proven = exact
            .iter()
            .filter(|r| {
                r.bounds
                    .as_ref()
                    .is_some_and(|b| b.status == ProofStatus::Optimal)
            })
            .count();
        let max_gap = exact
            .iter()
            .filter_map(|r| r.bounds.as_ref().map(|b| b.gap))
            .fold(0.0, f64::max);
        writeln!(
            md,
            " {proven}/{} | {} | {} | {max_gap:.1e} |",
            exact.len(),
            format_seconds(times[times.len() / 2]),
            format_seconds(*times.last().unwrap_or(&0.0))
        )
        .unwrap();
    }
    md
}

fn manifest(exp: &Experiment, config: &Path, wall: f64) -> anyhow::Result<String> {
    let git = std::process::Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string());
    let cpu = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split(':').nth(1))
            .map(|s| s.trim().to_string())
    });
    let value = serde_json::json!({
        "experiment": exp.name,
        "config_file": config.display().to_string(),
        "config": exp,
        "git_revision": git,
        "wall_seconds": wall,
        "machine": {
            "cores": std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1),
            "threads": rayon::current_num_threads(),
            "cpu": cpu,
        },
    });
    Ok(serde_json::to_string_pretty(&value)?)
}
