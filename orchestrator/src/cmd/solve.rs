//! `orchestrator solve`: solution files for instance files, and `--compare` summaries.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{Context, bail};
use uav_model::io::{SolutionFile, read_any_instance, write_solution};
use uav_model::{Scenario, swarm_cost};
use uav_policy::PolicyCheckpoint;
use uav_solvers::{
    Bounds, ExactConfig, GaConfig, Method, ProofStatus, Solved, SolverOptions, solve_timed_batch,
};

use uav_report::frames::SearchTally;
use uav_report::summary::{format_seconds, mean_std};

#[derive(clap::Args)]
pub struct Args {
    /// Method(s): rsa, greedy, ga, vlsn, exact, rl-greedy, rl-sample (K = --samples) or
    /// rl-sample-K, or any of them with `+polish`. Repeat the flag or separate with commas.
    #[arg(long = "method", required = true, value_delimiter = ',')]
    methods: Vec<String>,
    /// Follow every method but `exact` by the local search (`greedy` becomes
    /// `greedy+polish`).
    #[arg(long)]
    polish: bool,
    /// Print, per instance and per scale, each method's mean E, mean gap to the exact
    /// optimum (when `exact` is among the methods) and mean time.
    #[arg(long)]
    compare: bool,
    /// Output folder for `{stem}.{method}.json` (created if missing).
    #[arg(long)]
    out: PathBuf,
    /// Seed of the randomized methods.
    #[arg(long, default_value_t = 0)]
    seed: u64,
    /// GA: number of generations.
    #[arg(long, default_value_t = GaConfig::default().generations)]
    ga_generations: usize,
    /// GA: population size.
    #[arg(long, default_value_t = GaConfig::default().population)]
    ga_population: usize,
    /// Exact: time limit per instance, s (past it: the best solution and an upper bound).
    #[arg(long, default_value_t = ExactConfig::default().time_limit_s)]
    exact_time_limit: f64,
    /// Exact: stop when the bounds on the surviving value sum_j v_j - E are this close,
    /// relative to it (the WTA convention), instead of at (UB - LB) / LB of E = 1e-6.
    #[arg(long)]
    exact_surviving_gap: Option<f64>,
    /// Exact: how far its starting tangents may lie above the curve they bound, per unit of a
    /// target's value (a finer grid means fewer, slower MILP solves).
    #[arg(long, default_value_t = ExactConfig::default().tangent_error)]
    exact_tangent_error: f64,
    /// The policy checkpoint of the RL methods.
    #[arg(long, default_value = DEFAULT_CHECKPOINT)]
    checkpoint: PathBuf,
    /// K of `rl-sample`: rollouts per instance, played as one batch.
    #[arg(long, default_value_t = 10)]
    samples: usize,
    /// Device of the RL methods: cpu, cuda, or auto (cuda when available).
    #[arg(long, default_value = "auto")]
    device: crate::device::Choice,
    /// Inference precision of the RL methods: f32, bf16, or auto (bf16 where a forward pass
    /// covers at least 500 pairs and the CPU computes bf16 natively, where it is faster;
    /// f32 elsewhere).
    #[arg(long, default_value = "auto")]
    precision: uav_policy::Precision,
    /// RL methods: decode up to N instances of one size as one batch (0: all the instances
    /// of a size; 1: one by one, for single-instance latency). A solution file records its
    /// `batch`, and its `seconds` is the batch's wall time divided by its instances.
    #[arg(long, default_value_t = 0)]
    batch: usize,
    /// Local search (`+polish`) and `vlsn`: time budget per solve, s.
    #[arg(long, default_value_t = 10.0)]
    polish_seconds: f64,
    /// `vlsn`: independent searches at once, a thread each, the best kept (0: one per core).
    /// Instances are solved one at a time, so each can have the whole machine; the same
    /// seed, chain count and kick count give the same solution.
    #[arg(long, default_value_t = 0)]
    search_chains: usize,
    /// Instance files (`.json`), or public WTA files (`.txt`).
    #[arg(required = true)]
    instances: Vec<PathBuf>,
}

/// Where `solve` looks for the policy when no checkpoint is named: the mixed-scale policy
/// (experiments/train-mixed-balanced-lr5e-5.toml), meant for every scale.
pub const DEFAULT_CHECKPOINT: &str = "checkpoints/policy-mixed-balanced-lr5e-5.safetensors";

/// One instance solved by one method.
struct Record {
    stem: String,
    scale: String,
    method: Method,
    solved: Solved,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    if !(args.exact_time_limit.is_finite() && args.exact_time_limit > 0.0) {
        bail!(
            "--exact-time-limit must be a positive number of seconds, not {}",
            args.exact_time_limit
        );
    }
    if !(args.polish_seconds.is_finite() && args.polish_seconds >= 0.0) {
        bail!(
            "--polish-seconds must be a non-negative number of seconds, not {}",
            args.polish_seconds
        );
    }
    if let Some(gap) = args.exact_surviving_gap
        && !(gap.is_finite() && gap >= 0.0)
    {
        bail!("--exact-surviving-gap must be a non-negative number, not {gap}");
    }
    if !uav_solvers::tangent_error_in_range(args.exact_tangent_error) {
        bail!(
            "--exact-tangent-error must lie between 0 and 1 (exclusive), not {}",
            args.exact_tangent_error
        );
    }
    let options = SolverOptions {
        ga: GaConfig {
            generations: args.ga_generations,
            population: args.ga_population,
            ..GaConfig::default()
        },
        exact: ExactConfig {
            time_limit_s: args.exact_time_limit,
            rel_gap: args
                .exact_surviving_gap
                .unwrap_or(ExactConfig::default().rel_gap),
            gap_on_surviving: args.exact_surviving_gap.is_some(),
            tangent_error: args.exact_tangent_error,
            ..ExactConfig::default()
        },
        polish_budget: Duration::from_secs_f64(args.polish_seconds),
        search_chains: match args.search_chains {
            0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
            n => n,
        },
    };
    let methods = args
        .methods
        .iter()
        .map(|m| {
            let method = Method::parse_with(m, args.samples)?;
            Ok(if args.polish {
                method.polished()
            } else {
                method
            })
        })
        .collect::<anyhow::Result<Vec<Method>>>()?;
    let rl = PolicyCheckpoint {
        path: args.checkpoint.clone(),
        device: if methods.iter().any(Method::needs_policy) {
            args.device.resolve()?
        } else {
            tch::Device::Cpu
        },
        precision: args.precision,
    };
    if args.precision == uav_policy::Precision::Bf16 {
        crate::device::warn_if_bf16_is_emulated(rl.device, "decoding");
    }
    let solvers = methods
        .iter()
        .map(|m| {
            m.build(&options, &rl).map_err(|e| {
                anyhow::anyhow!(
                    "{e} (train a policy with `orchestrator train experiments/train-10x3.toml`, \
                     or name one with --checkpoint)"
                )
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;

    let mut failures = 0;
    let mut instances = Vec::new();
    for path in &args.instances {
        match read_any_instance(path) {
            Ok(s) => instances.push((path, s)),
            Err(e) => {
                eprintln!("error: {e}");
                failures += 1;
            }
        }
    }
    // Every (instance, method) solved: methods that batch (the RL decoders) solve the
    // instances of one size together, the others one by one.
    let mut solved: Vec<Vec<Option<Result<Solved, String>>>> =
        vec![vec![None; methods.len()]; instances.len()];
    for (m, solver) in solvers.iter().enumerate() {
        let chunks = if solver.batches() {
            batches(&instances, args.batch)
        } else {
            (0..instances.len()).map(|i| vec![i]).collect()
        };
        for chunk in chunks {
            let scenarios: Vec<&Scenario> = chunk.iter().map(|&i| &instances[i].1).collect();
            let seeds = vec![args.seed; chunk.len()];
            match solve_timed_batch(solver.as_ref(), &scenarios, &seeds) {
                Ok(results) => {
                    for (&i, r) in chunk.iter().zip(results) {
                        solved[i][m] = Some(Ok(r));
                    }
                }
                Err(e) => {
                    for &i in &chunk {
                        solved[i][m] = Some(Err(e.to_string()));
                    }
                }
            }
        }
    }
    let mut records = Vec::new();
    for ((path, scenario), row) in instances.iter().zip(solved) {
        let stem = stem(path);
        let total_value: f64 = scenario.targets.iter().map(|t| t.value).sum();
        for ((method, solver), result) in methods.iter().zip(&solvers).zip(row) {
            let name = method.name();
            let solved = match result.expect("every pair solved") {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("error: {}: {e}", path.display());
                    failures += 1;
                    continue;
                }
            };
            if let Some(v) = &solved.violation {
                eprintln!(
                    "error: {}: {name} returned an infeasible solution: {v}",
                    path.display()
                );
                failures += 1;
                continue;
            }
            let out = args.out.join(format!("{stem}.{name}.json"));
            let mut file = solution_file(&scenario.name, &name, &solved, solver.batches());
            if let Some(chains) = solver.chains() {
                // Its `seconds` are wall time with this many searches at once, a core each.
                file.extra.insert("chains".into(), chains.into());
            }
            write_solution(&out, &file)?;
            let proof = solved.bounds.as_ref().map(describe).unwrap_or_default();
            let searched = solved.search.map_or(String::new(), |w| {
                format!("  [{}]", SearchTally::one(w.kicks, w.timed_out))
            });
            let batch = if solved.batch > 1 {
                format!(" (batch of {})", solved.batch)
            } else {
                String::new()
            };
            println!(
                "{stem:<24} {name:<14} E = {:>10.4}  surviving = {:>10.4}  B = {:>10.4}  {:>12}{batch}{proof}{searched}  -> {}",
                solved.effectiveness,
                total_value - solved.effectiveness,
                solved.effectiveness - swarm_cost(scenario),
                format_seconds(solved.seconds),
                out.display()
            );
            records.push(Record {
                stem: stem.clone(),
                scale: format!("{}x{}", scenario.n_uavs(), scenario.n_targets()),
                method: *method,
                solved,
            });
        }
    }
    if args.compare {
        print!("{}", compare(&records, &methods));
    }
    Ok(if failures == 0 {
        ExitCode::SUCCESS
    } else {
        ExitCode::FAILURE
    })
}

/// Indices of `instances` in batches of at most `size` (0: no limit) of one size each,
/// in order of first appearance.
fn batches(instances: &[(&PathBuf, Scenario)], size: usize) -> Vec<Vec<usize>> {
    let mut by_size: Vec<((usize, usize), Vec<usize>)> = Vec::new();
    for (i, (_, s)) in instances.iter().enumerate() {
        let key = (s.n_uavs(), s.n_targets());
        match by_size.iter_mut().find(|(k, _)| *k == key) {
            Some((_, members)) => members.push(i),
            None => by_size.push((key, vec![i])),
        }
    }
    let size = if size == 0 { usize::MAX } else { size };
    by_size
        .into_iter()
        .flat_map(|(_, members)| {
            members
                .chunks(size.min(members.len()).max(1))
                .map(<[usize]>::to_vec)
                .collect::<Vec<_>>()
        })
        .collect()
}

/// The solution file; `batch` (the instances solved together, whose wall time `seconds`
/// is shared out) is recorded for the methods that batch.
fn solution_file(instance: &str, method: &str, solved: &Solved, batches: bool) -> SolutionFile {
    let mut file = SolutionFile::new(
        instance,
        method,
        &solved.solution,
        solved.effectiveness,
        solved.seconds,
    );
    if batches {
        file.extra.insert("batch".into(), solved.batch.into());
    }
    if let Some(b) = &solved.bounds {
        let extra = &mut file.extra;
        extra.insert("lower_bound".into(), b.lower.into());
        extra.insert("upper_bound".into(), b.upper.into());
        extra.insert("gap".into(), b.gap.into());
        extra.insert("status".into(), b.status.as_str().into());
        extra.insert("iterations".into(), b.iterations.into());
        extra.insert("patterns".into(), b.patterns.into());
    }
    if let Some(w) = &solved.search {
        let extra = &mut file.extra;
        extra.insert("search_kicks".into(), w.kicks.into());
        extra.insert("search_timed_out".into(), w.timed_out.into());
    }
    file
}

fn describe(b: &Bounds) -> String {
    format!(
        "  [{}, UB {:.4}, gap {:.1e}, {} MILP solves]",
        b.status.as_str(),
        b.upper,
        b.gap,
        b.iterations
    )
}

/// The optimum to measure gaps against: the exact method's proven optimum, or its upper
/// bound when it stopped at the time limit (the gap is then an upper estimate).
fn optimum(records: &[Record], stem: &str) -> Option<f64> {
    records
        .iter()
        .find(|r| r.stem == stem && r.method.proves_optimum())
        .and_then(|r| r.solved.bounds.as_ref())
        .map(|b| match b.status {
            ProofStatus::Optimal => b.lower,
            ProofStatus::TimeLimit => b.upper,
        })
}

fn gap_percent(records: &[Record], r: &Record) -> Option<f64> {
    let opt = optimum(records, &r.stem)?;
    (opt > 0.0).then(|| 100.0 * (opt - r.solved.effectiveness) / opt)
}

fn compare(records: &[Record], methods: &[Method]) -> String {
    let has_exact = methods.iter().any(Method::proves_optimum);
    let mut out = String::from("\nper instance:\n");
    out.push_str(&format!(
        "{:<24} {:<14} {:>12} {:>10} {:>12}\n",
        "instance", "method", "E", "gap %", "time"
    ));
    let gap_cell = |g: Option<f64>| g.map_or("-".to_string(), |g| format!("{g:.4}"));
    for r in records {
        out.push_str(&format!(
            "{:<24} {:<14} {:>12.4} {:>10} {:>12}\n",
            r.stem,
            r.method.name(),
            r.solved.effectiveness,
            gap_cell(gap_percent(records, r)),
            format_seconds(r.solved.seconds)
        ));
    }
    let mut scales: BTreeMap<(usize, usize), &str> = BTreeMap::new();
    for r in records {
        let (m, n) = r.scale.split_once('x').unwrap();
        scales.insert((n.parse().unwrap(), m.parse().unwrap()), &r.scale);
    }
    out.push_str("\nper scale (means over instances):\n");
    out.push_str(&format!(
        "{:<8} {:<14} {:>4} {:>12} {:>10} {:>12}\n",
        "scale", "method", "n", "E", "gap %", "time"
    ));
    for scale in scales.values() {
        for m in methods {
            let rows: Vec<&Record> = records
                .iter()
                .filter(|r| r.scale == *scale && r.method == *m)
                .collect();
            if rows.is_empty() {
                continue;
            }
            let e: Vec<f64> = rows.iter().map(|r| r.solved.effectiveness).collect();
            let t: Vec<f64> = rows.iter().map(|r| r.solved.seconds).collect();
            let gaps: Option<Vec<f64>> = rows.iter().map(|r| gap_percent(records, r)).collect();
            out.push_str(&format!(
                "{:<8} {:<14} {:>4} {:>12.4} {:>10} {:>12}\n",
                scale,
                m.name(),
                rows.len(),
                mean_std(&e).0,
                gap_cell(gaps.map(|g| mean_std(&g).0)),
                format_seconds(mean_std(&t).0)
            ));
        }
    }
    if !has_exact {
        out.push_str("(add --method exact for gaps to the optimum)\n");
    }
    out
}

/// The instance file's name without `.json`.
fn stem(path: &Path) -> String {
    path.file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "instance".into())
}
