//! `bench decode`: the RL decoders' latency, one instance at a time against the instances of
//! a scale decoded as one batch, with the same policy, instances and seeds, and whether the
//! two give the same plans.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::Context;
use tch::Device;
use uav_model::generator::{GeneratorConfig, generate, parse_scale};
use uav_model::{Scenario, effectiveness};
use uav_policy::decode::MAX_BATCH_ROWS;
use uav_policy::{Decoding, Policy, Precision, decode, decode_batch};
use uav_solvers::{Base, Method};

#[derive(clap::Args)]
pub struct DecodeArgs {
    /// The policy.
    #[arg(long, default_value = crate::cmd::solve::DEFAULT_CHECKPOINT)]
    checkpoint: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "10x3,50x10")]
    scales: Vec<String>,
    #[arg(long, value_delimiter = ',', default_value = "rl-greedy,rl-sample-10")]
    methods: Vec<String>,
    /// Instances per scale (generator seeds 1000, 1001, ...).
    #[arg(long, default_value_t = 20)]
    instances: usize,
    /// Batch sizes to measure (instances decoded together; the rest in further batches).
    #[arg(long, value_delimiter = ',', default_value = "20")]
    batch: Vec<usize>,
    #[arg(long, default_value = "auto")]
    precision: Precision,
    /// libtorch threads (default: the available cores).
    #[arg(long)]
    threads: Option<usize>,
    #[arg(long)]
    csv: Option<PathBuf>,
}

pub fn decode_bench(args: DecodeArgs) -> anyhow::Result<()> {
    let threads = args.threads.unwrap_or_else(crate::training::cores);
    tch::set_num_threads(threads as i32);
    let mut policy = Policy::load(&args.checkpoint, Device::Cpu)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    policy.set_precision(args.precision)?;
    let header = "scale,method,instances,batch,rows_per_pass,single_ms_per_instance,batched_ms_per_instance,speedup,batched_instances_per_s,same_plans,mean_e";
    let mut rows = vec![header.to_string()];
    println!(
        "| scale | method | instances | batch | rows / first pass | single, ms / instance | batched, ms / instance | speedup | batched instances/s | same plans | mean E |\n|---|---|---|---|---|---|---|---|---|---|---|"
    );
    for scale in &args.scales {
        let (u, v) = parse_scale(scale).with_context(|| format!("--scales: `{scale}`"))?;
        let scenarios: Vec<Scenario> = (0..args.instances as u64)
            .map(|k| generate(&GeneratorConfig::paper(u, v), 1000 + k))
            .collect();
        let refs: Vec<&Scenario> = scenarios.iter().collect();
        let seeds: Vec<u64> = (0..args.instances as u64).map(|k| 1000 + k).collect();
        for name in &args.methods {
            let method: Method = name.parse()?;
            let Base::Rl(decoding) = method.base else {
                anyhow::bail!("--methods: `{name}` is not an RL decoder");
            };
            // One warm-up decode, so that neither side pays libtorch's first-call costs.
            decode(&policy, &scenarios[0], Decoding::Greedy, 0);
            let start = Instant::now();
            let single: Vec<_> = scenarios
                .iter()
                .zip(&seeds)
                .map(|(s, &seed)| decode(&policy, s, decoding, seed))
                .collect();
            let single_s = start.elapsed().as_secs_f64();
            let n = args.instances as f64;
            for &size in &args.batch {
                let size = size.clamp(1, args.instances.max(1));
                let start = Instant::now();
                let batched: Vec<_> = refs
                    .chunks(size)
                    .zip(seeds.chunks(size))
                    .flat_map(|(s, k)| decode_batch(&policy, s, decoding, k))
                    .collect();
                let batched_s = start.elapsed().as_secs_f64();
                let k = decoding.rollouts();
                let mean_e = scenarios
                    .iter()
                    .zip(&batched)
                    .map(|(s, p)| effectiveness(s, p))
                    .sum::<f64>()
                    / n;
                let same = single == batched;
                let row = [
                    scale.clone(),
                    method.name(),
                    args.instances.to_string(),
                    size.to_string(),
                    // decode_batch splits a batch into passes of at most MAX_BATCH_ROWS rows.
                    (size.min((MAX_BATCH_ROWS / (k * u * v)).max(1)) * k * u * v).to_string(),
                    format!("{:.2}", 1e3 * single_s / n),
                    format!("{:.2}", 1e3 * batched_s / n),
                    format!("{:.2}", single_s / batched_s),
                    format!("{:.1}", n / batched_s),
                    same.to_string(),
                    format!("{mean_e:.3}"),
                ];
                println!("| {} |", row.join(" | "));
                rows.push(row.join(","));
            }
        }
    }
    println!(
        "\n{} libtorch threads, precision {:?}, policy {}",
        threads,
        args.precision,
        args.checkpoint.display()
    );
    super::csv::write_csv(args.csv.as_deref(), &rows)?;
    Ok(())
}
