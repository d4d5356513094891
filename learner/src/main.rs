//! `learner`: the fleet's training process.
//!
//! Owns the policy, the critic and both optimizers; makes the Algorithm 1 updates of
//! `uav_policy::learn` from the episodes the workers stream to it over iceoryx2, and
//! publishes every new weight version. Started by `orchestrator train CONFIG --workers N`
//! with the run's plan (`OUT/fleet.json`). Writes `OUT/curve.csv` as the single-process
//! trainer does, the checkpoint `OUT/policy.safetensors` after every chunk of episodes and
//! when stopped (SIGINT, SIGTERM), and `OUT/learner-summary.json` at the end.

mod gather;
mod refusals;

use std::path::PathBuf;
use std::process::ExitCode;
use std::sync::atomic::AtomicBool;

use anyhow::Context;
use clap::Parser;
use tch::Device;
use uav_plan::{FleetPlan, RunFolder, open_curve, tasks_per_update};
use uav_policy::TrainState;
use uav_policy::train::train_checkpointed;

use gather::FleetRollouts;

#[derive(Parser)]
#[command(name = "learner", version, about = "The fleet's training process")]
struct Args {
    /// The run's plan, written by the orchestrator.
    #[arg(long)]
    plan: PathBuf,
}

fn main() -> ExitCode {
    uav_policy::allocator::keep_freed_memory();
    uav_policy::denormal::flush_denormals();
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("learner: {e:#}");
            ExitCode::FAILURE
        }
    }
}

fn run() -> anyhow::Result<ExitCode> {
    use tracing_subscriber::prelude::*;
    let log = tracing_subscriber::fmt::layer()
        .with_ansi(false)
        .with_writer(std::io::stderr)
        .with_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "info,zenoh=error".into()),
        );
    tracing_subscriber::registry()
        .with(log)
        .with(refusals::layer())
        .init();
    let args = Args::parse();
    let plan = FleetPlan::read(&args.plan).map_err(anyhow::Error::msg)?;
    tch::set_num_threads(plan.learner_threads.max(1) as i32);
    let config = &plan.train;
    let checkpoint = RunFolder::new(&plan.out).checkpoint();
    let (mut policy, mut state) = TrainState::start(
        config,
        plan.network,
        Device::Cpu,
        plan.resume_from.as_deref(),
    )?;
    let per_update = plan.episodes_per_update();
    let updates_done = (state.episode / per_update) as u64;
    let total_updates = ((state.episode + config.episodes).div_ceil(per_update)) as u64;
    let total_tasks = total_updates * tasks_per_update(config) as u64;
    let curve_path = RunFolder::new(&plan.out).curve();
    let mut curve = open_curve(&curve_path, state.episode)?;
    let mut fleet = FleetRollouts::new(plan.clone(), policy.flat_weights().len(), total_tasks)
        .context("opening the fleet's services")?;
    fleet.publish(&policy, updates_done, false)?;
    let span = tracing::info_span!("learner", run = %plan.run_id, from_episode = state.episode);
    let _entered = span.enter();
    tracing::info!(total_tasks, "published the first weights");
    let stop = AtomicBool::new(false);
    let result = train_checkpointed(
        &mut policy,
        config,
        &mut state,
        &mut curve,
        &stop,
        &mut fleet,
        &checkpoint,
    );
    let stopped = stop.load(std::sync::atomic::Ordering::Relaxed);
    use std::io::Write;
    curve.flush()?;
    result?;
    // Tell the workers to finish, and say what was seen.
    fleet.publish(&policy, (state.episode / per_update) as u64, true)?;
    let summary = fleet.summary();
    std::fs::write(
        RunFolder::new(&plan.out).learner_summary(),
        serde_json::to_string_pretty(&summary)?,
    )?;
    fleet.beat(true);
    tracing::info!(
        episodes = state.episode,
        received = summary.received,
        dropped_stale = summary.dropped_stale,
        dropped_repeat = summary.dropped_repeat,
        torn = summary.torn,
        "training over"
    );
    if stopped {
        eprintln!(
            "learner: stopped at episode {}; checkpoint {}",
            state.episode,
            checkpoint.display()
        );
        return Ok(ExitCode::from(130));
    }
    Ok(ExitCode::SUCCESS)
}
