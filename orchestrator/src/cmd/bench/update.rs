//! `bench update`: training throughput in one process, the two halves of an update apart.
//!
//! For each scale and precision, a fresh policy trains `--warmup` + `--updates` updates of
//! the training file's configuration (its batch, rollouts per instance, baseline and chunk)
//! as `orchestrator train` does with no workers; the last `--updates` are timed. The
//! learning pass's rate is its FLOPs (forward and backward, counted from the network's
//! shapes, [`uav_policy::throughput::forward_flops`]) over its time, held against an
//! n x n matrix product in the same precision measured in the same run.

use std::path::PathBuf;

use anyhow::Context;
use tch::Kind;
use uav_model::generator::parse_scale;
use uav_plan::TrainPrecision;
use uav_policy::throughput::{forward_flops, matmul_gflops, time_updates};

use crate::training::TrainFile;

#[derive(clap::Args)]
pub struct UpdateArgs {
    /// The training file whose configuration is timed (its scales are replaced).
    #[arg(long, default_value = "experiments/train-10x3.toml")]
    config: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "10x3,10x10,50x10")]
    scales: Vec<String>,
    #[arg(long, value_delimiter = ',', default_value = "f32,bf16")]
    precisions: Vec<TrainPrecision>,
    /// Shares of each update's steps the learning pass takes (`step_fraction`).
    #[arg(long, value_delimiter = ',', default_value = "1")]
    step_fractions: Vec<f64>,
    /// Updates timed per scale and precision.
    #[arg(long, default_value_t = 3)]
    updates: usize,
    /// Updates run first and not timed.
    #[arg(long, default_value_t = 1)]
    warmup: usize,
    /// The side of the reference matrix product.
    #[arg(long, default_value_t = 1024)]
    matmul: i64,
    /// libtorch threads (default: the available cores).
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long)]
    csv: Option<PathBuf>,
}

pub fn update_bench(args: UpdateArgs) -> anyhow::Result<()> {
    let threads = args.threads.unwrap_or_else(crate::training::cores);
    tch::set_num_threads(threads as i32);
    let file = TrainFile::read(&args.config)?;
    let (base, network) = file
        .config()
        .map_err(|e| anyhow::anyhow!("{}: {e}", args.config.display()))?;
    let header = "scale,precision,step_fraction,episodes_per_update,play_chunk,states_per_update,play_s,learn_s,play_episodes_per_s,learn_episodes_per_s,episodes_per_s,learn_gflops,matmul_gflops,learn_share_of_matmul";
    let mut rows = vec![header.to_string()];
    println!(
        "| scale | precision | step fraction | states learned / update | play, s | learn, s | play ep/s | learn ep/s | **episodes/s** | learn GFLOP/s | matmul GFLOP/s | learn / matmul |\n|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for &precision in &args.precisions {
        let kind = match precision {
            TrainPrecision::F32 => Kind::Float,
            TrainPrecision::Bf16 => Kind::BFloat16,
        };
        let matmul = matmul_gflops(kind, args.matmul, 5);
        for (scale, &step_fraction) in args
            .scales
            .iter()
            .flat_map(|s| args.step_fractions.iter().map(move |q| (s, q)))
        {
            let (u, v) = parse_scale(scale).with_context(|| format!("--scales: `{scale}`"))?;
            if !(step_fraction > 0.0 && step_fraction <= 1.0) {
                anyhow::bail!("--step-fractions: {step_fraction} is not in (0, 1]");
            }
            let config = uav_plan::TrainConfig {
                scales: vec![(u, v)],
                precision,
                step_fraction,
                validate_every: 0,
                ..base.clone()
            };
            let timed = time_updates(&config, network, args.warmup, args.updates)?;
            let n = timed.len().max(1) as f64;
            let mean = |f: fn(&uav_policy::throughput::UpdateTiming) -> f64| {
                timed.iter().map(f).sum::<f64>() / n
            };
            let (play, learn) = (mean(|t| t.play_s), mean(|t| t.learn_s));
            let episodes = mean(|t| t.episodes as f64);
            let states = mean(|t| t.states as f64);
            let flops = 3.0 * forward_flops(&network, states as i64, u as i64, v as i64);
            let gflops = flops / learn / 1e9;
            let row = [
                scale.clone(),
                precision.as_str().to_string(),
                step_fraction.to_string(),
                format!("{episodes:.0}"),
                config.play_chunk.to_string(),
                format!("{states:.0}"),
                format!("{play:.3}"),
                format!("{learn:.3}"),
                format!("{:.1}", episodes / play),
                format!("{:.1}", episodes / learn),
                format!("{:.1}", episodes / (play + learn)),
                format!("{gflops:.0}"),
                format!("{matmul:.0}"),
                format!("{:.0}%", 100.0 * gflops / matmul),
            ];
            let cell = |i: &[usize]| i.iter().map(|&i| row[i].as_str()).collect::<Vec<_>>();
            println!(
                "| {} | **{}** | {} |",
                cell(&[0, 1, 2, 5, 6, 7, 8, 9]).join(" | "),
                row[10],
                cell(&[11, 12, 13]).join(" | ")
            );
            rows.push(row.join(","));
        }
    }
    println!(
        "\n{threads} libtorch threads; {} timed updates after {} of warm-up; configuration of {} (scales replaced)",
        args.updates,
        args.warmup,
        args.config.display()
    );
    super::csv::write_csv(args.csv.as_deref(), &rows)?;
    Ok(())
}
