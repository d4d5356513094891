//! `orchestrator train`: Algorithm 1 from a TOML file, on a fleet of worker processes and a
//! learner (`--workers N`; by default the cores minus one on 4 cores or more) or in this
//! one process (`--workers 0`, the default on fewer cores).

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use uav_plan::{Keep, RunFolder, TrainConfig, read_curve};

use crate::device::Choice;
use crate::experiment::p_mode_name;
use crate::export::{Export, export, may_replace};
use crate::training::{Ended, RemoteWorkers, Runner, TrainFile, cores, train_up_to};
use uav_policy::state::episodes_done;

#[derive(clap::Args)]
pub struct Args {
    /// The training file, e.g. experiments/train-10x3.toml.
    config: PathBuf,
    /// Override the number of training episodes (the run's total, resumed episodes
    /// included).
    #[arg(long)]
    episodes: Option<usize>,
    /// Override the seed.
    #[arg(long)]
    seed: Option<u64>,
    /// Override the output folder (curve.csv and policy.safetensors go there).
    #[arg(long)]
    out: Option<PathBuf>,
    /// Also write the final policy here (without its training state). Without it, the
    /// policy goes to the file's `checkpoint` only when the run trains the file's own
    /// configuration into its own `out` (no --episodes, --seed, --resume-from or other
    /// --out).
    #[arg(long, value_name = "PATH")]
    export: Option<PathBuf>,
    /// Let the export replace an existing policy file that the run did not start from.
    #[arg(long)]
    force: bool,
    /// Resume the run in OUT from its checkpoint `OUT/policy.safetensors`: the episode
    /// count, the optimizers' moments and the curve continue from it, and it trains the
    /// episodes the run lacks of its total (the file's `episodes`, or --episodes).
    #[arg(long)]
    resume: bool,
    /// Resume from this checkpoint instead (one saved by `train`, with its state); its
    /// episodes count towards the total as with --resume.
    #[arg(long, value_name = "CHECKPOINT")]
    resume_from: Option<PathBuf>,
    /// cpu or cuda (default: cuda when available). The fleet trains on CPU.
    #[arg(long, default_value = "auto")]
    device: Choice,
    /// Rollout worker processes; 0 trains in this process (default: the file's
    /// `fleet.workers`, else the available cores minus one for the learner on 4 cores or
    /// more, else 0: on 2 cores one process trains about twice as fast as the fleet).
    #[arg(long)]
    workers: Option<usize>,
    /// Updates an episode's weights may lag the learner's (default: the file's
    /// `fleet.max_policy_lag`, else 0). 0 is synchronous: every update learns from episodes
    /// of its own weights, and the curve is the single-process one whatever the number of
    /// workers. 1 or more lets workers play ahead while the learner updates (faster, but the
    /// curve then depends on timing).
    #[arg(long)]
    max_policy_lag: Option<usize>,
    /// libtorch threads of the trainer (with --workers 0) or of the learner (default: the
    /// available cores, minus the workers').
    #[arg(long)]
    threads: Option<usize>,
    /// A worker silent for this long, s, is killed and restarted; a remote worker is
    /// dropped and its slot's tasks go to a local worker.
    #[arg(long, default_value_t = 30.0)]
    hang_timeout: f64,
    /// Let rollout workers on other hosts join over Zenoh: the learner binds this endpoint
    /// only (e.g. tcp/10.0.0.1:7447) and admits workers that hold the run's secret.
    #[arg(long, value_name = "ENDPOINT")]
    listen: Option<String>,
    /// With --listen: slots for remote workers, beside the --workers local ones (at least
    /// one per --remote-launch).
    #[arg(long, default_value_t = 1, requires = "listen")]
    remote_workers: usize,
    /// With --listen: the run's secret (one line, 16 characters or more); default: a new
    /// one in OUT/remote.secret (mode 600).
    #[arg(long, value_name = "FILE", requires = "listen")]
    secret_file: Option<PathBuf>,
    /// With --listen: start a remote worker with this command prefix (repeatable, one
    /// worker each), e.g. `--remote-launch "ssh node7"`: it runs `PREFIX WORKER --connect
    /// LISTEN --secret-file SECRET`, with this build's worker and the secret's path, so the
    /// other host must see both (a shared filesystem).
    #[arg(long = "remote-launch", value_name = "PREFIX", requires = "listen")]
    remote_launch: Vec<String>,
    /// Check the file and the options and print what the run would do; train nothing and
    /// write nothing.
    #[arg(long)]
    dry_run: bool,
}

/// The best validation of a curve, in words.
fn best_note(validated: &[uav_plan::CurvePoint]) -> String {
    // The first of equal ratios, as the trainer keeps it.
    validated
        .iter()
        .filter_map(|p| Some((p.validation_ratio?, p.episode)))
        .fold(None, |best: Option<(f64, usize)>, (r, e)| match best {
            Some((b, _)) if b >= r => best,
            _ => Some((r, e)),
        })
        .map_or("no validation with a ratio".into(), |(r, e)| {
            format!("validation ratio {r:.4} at episode {e}")
        })
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    let file = TrainFile::read(&args.config)?;
    let (mut config, network) = file.config().expect("checked by read");
    if let Some(episodes) = args.episodes {
        config.episodes = episodes;
        config.lr_schedule = config.lr_schedule.over(episodes);
    }
    if let Some(seed) = args.seed {
        config.seed = seed;
    }
    let mut runner = Runner::for_file(&file);
    if let Some(workers) = args.workers {
        runner.workers = workers;
        runner.threads = cores().saturating_sub(workers).max(1);
    }
    if let Some(lag) = args.max_policy_lag {
        runner.max_policy_lag = lag;
    }
    if runner.workers == 0 {
        runner.threads = cores();
    }
    if let Some(threads) = args.threads {
        runner.threads = threads;
    }
    runner.hang_timeout = std::time::Duration::from_secs_f64(args.hang_timeout);
    runner.device = args.device;
    if let Some(listen) = &args.listen {
        if args.remote_workers == 0 {
            anyhow::bail!("--remote-workers 0: --listen needs at least one remote slot");
        }
        runner.remote = Some(RemoteWorkers {
            listen: listen.clone(),
            slots: args.remote_workers.max(args.remote_launch.len()),
            secret_file: args.secret_file.clone(),
            launch: args.remote_launch.clone(),
        });
    }
    let out = args.out.clone().or(file.out.clone()).with_context(|| {
        format!(
            "{}: no `out` folder: set it in the file or pass --out",
            args.config.display()
        )
    })?;
    let folder = RunFolder::new(&out);
    let checkpoint = folder.checkpoint();
    let resume_from = args
        .resume_from
        .clone()
        .or(args.resume.then(|| checkpoint.clone()));
    let overrides: Vec<String> = [
        (args.episodes.is_some(), "--episodes"),
        (args.seed.is_some(), "--seed"),
        (args.out.is_some() && args.out != file.out, "--out"),
        (args.resume_from.is_some(), "--resume-from"),
    ]
    .iter()
    .filter(|(set, _)| *set)
    .map(|(_, flag)| flag.to_string())
    .collect();
    let export_to = Export::decide(
        file.checkpoint.as_deref(),
        args.export.as_deref(),
        overrides,
    );
    if args.dry_run {
        let done = match &resume_from {
            Some(path) => episodes_done(path)
                .with_context(|| format!("reading the episode count of {}", path.display()))?,
            None => 0,
        };
        let start = match (&resume_from, &config.init_from) {
            (Some(path), _) => format!("resumes {} ({done} episodes done)", path.display()),
            (None, Some(init)) => format!("starts from the weights of {}", init.display()),
            (None, None) => "starts from random weights".into(),
        };
        let plan = Plan {
            file: &file,
            config: &config,
            runner: &runner,
            start,
            out: &out,
            export: &export_to,
        };
        print!("{}: {plan}", args.config.display());
        return Ok(ExitCode::SUCCESS);
    }
    // Decided before the run writes anything: a quick try never replaces a policy it did
    // not start from.
    let replace = match &export_to {
        Export::To(target) => Some(may_replace(target, resume_from.as_deref(), args.force)?),
        _ => None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    {
        let stop = stop.clone();
        ctrlc::set_handler(move || stop.store(true, Ordering::Relaxed))
            .context("installing the Ctrl-C handler")?;
    }
    let started = std::time::Instant::now();
    // `episodes` is the run's total: a resumed run trains only what it lacks.
    let (ended, done) = train_up_to(
        &config,
        network,
        &runner,
        &out,
        resume_from.as_deref(),
        &stop,
    )?;
    if done >= config.episodes {
        println!(
            "{done} episodes already trained, of {}: nothing to train",
            config.episodes
        );
    }
    let episodes = match ended {
        Ended::Stopped { episodes } => {
            println!(
                "stopped after {episodes} episodes; the checkpoint and curve so far are in {} (continue with --resume)",
                out.display()
            );
            return Ok(ExitCode::from(130));
        }
        Ended::Finished { episodes } => episodes,
    };
    let secs = started.elapsed().as_secs_f64();
    let validated: Vec<_> = read_curve(&folder.curve())?
        .into_iter()
        .filter(|p| p.validation_greedy.is_some())
        .collect();
    let last = validated.last();
    println!(
        "{} episodes ({} in this run, {:.1} s, {:.1} episodes/s); last validation greedy E {} (ratio to greedy marginal return {}); wrote {} and {}",
        episodes,
        episodes - done,
        secs,
        (episodes - done) as f64 / secs,
        last.and_then(|p| p.validation_greedy)
            .map_or("-".into(), |v| format!("{v:.3}")),
        last.and_then(|p| p.validation_ratio)
            .map_or("-".into(), |v| format!("{v:.4}")),
        folder.curve().display(),
        checkpoint.display()
    );
    let kept = folder.kept(config.keep);
    if kept != checkpoint {
        println!(
            "keep = \"best\": the policy to export is {} ({})",
            kept.display(),
            best_note(&validated)
        );
    }
    if let (Export::To(target), Some(replace)) = (&export_to, replace) {
        export(&kept, target, replace, args.force)?;
        println!(
            "exported the policy (without its training state) to {}",
            target.display()
        );
    }
    if let Some(note) = export_to.withheld_note() {
        println!("{note}");
    }
    Ok(ExitCode::SUCCESS)
}

/// What a training run would do (`--dry-run`), in words.
struct Plan<'a> {
    file: &'a TrainFile,
    config: &'a TrainConfig,
    runner: &'a Runner,
    /// Where its weights come from.
    start: String,
    out: &'a std::path::Path,
    export: &'a Export,
}

impl std::fmt::Display for Plan<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let (file, c, r) = (self.file, self.config, self.runner);
        let names = |v: Vec<&str>| v.join(", ");
        writeln!(
            f,
            "{} episodes in updates of {} ({} rollouts per instance), seed {}; {}",
            c.episodes, c.episodes_per_update, c.samples_per_instance, c.seed, self.start
        )?;
        writeln!(
            f,
            "  scales (in turn): {}; p modes: {}; distance models: {}",
            file.scales.join(", "),
            names(c.p_modes.iter().map(|&m| p_mode_name(m)).collect()),
            names(c.distance_models.iter().map(|d| d.as_str()).collect())
        )?;
        writeln!(
            f,
            "  Adam {} (policy), {} (critic), {} schedule; baseline {} ({} advantages), entropy {}, \
             {} precision, step fraction {}, batch norm on {} statistics",
            c.lr_policy,
            c.lr_critic,
            c.lr_schedule.name(),
            c.baseline.as_str(),
            c.advantage.as_str(),
            c.entropy,
            c.precision.as_str(),
            c.step_fraction,
            c.batch_norm.as_str()
        )?;
        if let Some(teacher) = &c.imitate {
            writeln!(
                f,
                "  imitates {teacher} (steps by {}): the rollouts carry out its solutions, the \
                 actor learns the cross-entropy of {}",
                c.imitate_order.as_str(),
                match c.imitate_loss {
                    uav_plan::ImitationLoss::Step => "the steps taken",
                    uav_plan::ImitationLoss::Plans => "any of the plans' next steps",
                }
            )?;
        }
        let scales: Vec<String> = c
            .validation_scales()
            .iter()
            .map(|(u, t)| format!("{u}x{t}"))
            .collect();
        writeln!(
            f,
            "  validates every {} episodes on {} instances at each of {}; exports its {} policy",
            c.validate_every,
            c.validation_instances,
            scales.join(", "),
            if c.keep == Keep::Best {
                "best validated"
            } else {
                "last"
            }
        )?;
        if r.workers == 0 {
            writeln!(f, "  trains in this process on {} threads", r.threads)?;
        } else {
            writeln!(
                f,
                "  trains on a fleet of {} workers (lag {}) and a learner on {} threads",
                r.workers, r.max_policy_lag, r.threads
            )?;
        }
        let export = match self.export {
            Export::To(t) if t.exists() => format!(
                "exports to {}, which exists (the run refuses to replace it unless it resumes \
                 from it, or with --force)",
                t.display()
            ),
            Export::To(t) => format!("exports to {}", t.display()),
            Export::Withheld { target, because } => format!(
                "does not export to {} ({} changed the configuration)",
                target.display(),
                because.join(", ")
            ),
            Export::Nowhere => "exports nowhere else".into(),
        };
        writeln!(
            f,
            "  writes {} (curve.csv, policy.safetensors); {export}",
            self.out.display()
        )
    }
}
