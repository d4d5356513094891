//! `orchestrator bench`: the fleet's benchmarks.
//!
//! - `bench transport`: episodes from a producer thread to a consumer thread, over iceoryx2
//!   (the record lies in the loaned sample and is read where it lies) and, side by side in
//!   the same run, serialized through a Unix socket (header and payload bytes encoded,
//!   written, read into a buffer and decoded into the consumer's own words). Two modes:
//!   `transport`, the record taken as already written by the rollout (in place in shared
//!   memory, or in the producer's memory for the socket) and the consumer touching one
//!   word per page; `with-checksum`, the producer writing the whole record and its
//!   checksum and the consumer verifying it, as the fleet does.
//!   Zenoh TCP rows (the remote workers' path, `over_zenoh.rs`: compact episodes, held as
//!   the learner holds them) come with the checksum mode: on loopback, and with
//!   `--namespaces` between two network namespaces. A second table times the learner's
//!   read of an episode's states, from the whole record and from its compact form. The
//!   iceoryx2 and socket paths are in `on_host.rs`. With `--rounds N`, a third table measures a local and a remote episode's cost to the
//!   learner back to back N times and gives each round's ratio, the median and the range
//!   (`rounds.rs`).
//! - `bench train`: training throughput of `orchestrator train` with 0 (single process), 1,
//!   2, ... workers, and the scaling efficiency.
//!
//! - `bench update`: one training update in this process, play and learn timed apart, in
//!   f32 and bf16, the learning pass's GFLOP/s beside the matrix-product rate.
//!
//! - `bench decode`: the RL decoders, one instance at a time against a scale's instances as
//!   one batch ([`decode`]).
//!
//! All print a Markdown table and write it as CSV with `--csv`.

mod csv;
mod decode;
mod measure;
mod on_host;
mod over_zenoh;
mod rounds;
mod update;

use std::path::PathBuf;
use std::process::{Command, ExitCode};

use anyhow::{Context, bail};
use uav_model::generator::parse_scale;
use uav_model::sim::RecordBuf;

use measure::{episodes_for, scale_episodes, tempfile_dir, zenoh_episodes};
use on_host::{over_iceoryx2, over_socket};

#[derive(clap::Args)]
pub struct Args {
    #[command(subcommand)]
    which: Which,
}

#[derive(clap::Subcommand)]
enum Which {
    /// iceoryx2 against a serialize-and-pipe path and Zenoh TCP, episodes/s and GB/s.
    Transport(TransportArgs),
    /// One end of `transport --namespaces` (run by it inside a namespace).
    #[command(hide = true)]
    ZenohPeer(over_zenoh::PeerArgs),
    /// Training episodes/s with 0, 1, 2, ... workers.
    Train(TrainArgs),
    /// RL decoding latency, single and batched, and whether both give the same plans.
    Decode(decode::DecodeArgs),
    /// One training update in this process: play and learn timed apart, f32 and bf16,
    /// GFLOP/s against the matrix-product rate.
    Update(update::UpdateArgs),
}

#[derive(clap::Args)]
struct TransportArgs {
    /// Scales of the episodes (played by a random policy).
    #[arg(long, value_delimiter = ',', default_value = "10x3,50x10")]
    scales: Vec<String>,
    /// Rollouts an episode's record holds (a training task holds its
    /// `samples_per_instance`, 8 in the committed training files).
    #[arg(long, default_value_t = 1)]
    rollouts: usize,
    /// Episodes sent per scale and path (fewer for large records; the Zenoh rows send at
    /// least 512 MiB of compact records, for a steady state).
    #[arg(long, default_value_t = 2000)]
    episodes: usize,
    /// Also write the table here as CSV.
    #[arg(long)]
    csv: Option<PathBuf>,
    /// Also between two network namespaces joined by a veth pair (root; made and removed
    /// by the bench), a Zenoh receiver process in one and a sender in the other.
    #[arg(long)]
    namespaces: bool,
    /// Then N paired rounds per scale: a local and a remote episode's cost to the learner
    /// (received and read) measured back to back, their ratio and the wire rate each round,
    /// with the median and range (between the namespaces with `--namespaces`).
    #[arg(long, default_value_t = 0)]
    rounds: usize,
    /// Also write the paired rounds here as CSV.
    #[arg(long)]
    rounds_csv: Option<PathBuf>,
}

#[derive(clap::Args)]
struct TrainArgs {
    /// The training file the runs start from (its network, baseline and batch).
    #[arg(long, default_value = "experiments/train-10x3.toml")]
    config: PathBuf,
    #[arg(long, value_delimiter = ',', default_value = "10x3,20x6")]
    scales: Vec<String>,
    /// Worker counts; 0 is the single-process trainer.
    #[arg(long, value_delimiter = ',', default_value = "0,1,2")]
    workers: Vec<usize>,
    /// Policy lags of the fleet runs.
    #[arg(long, value_delimiter = ',', default_value = "0,1")]
    lags: Vec<usize>,
    /// Episodes per run.
    #[arg(long, default_value_t = 512)]
    episodes: usize,
    #[arg(long)]
    csv: Option<PathBuf>,
}

pub fn run(args: Args) -> anyhow::Result<ExitCode> {
    match args.which {
        Which::Transport(a) => transport(a),
        Which::ZenohPeer(a) => over_zenoh::peer(a),
        Which::Train(a) => train(a),
        Which::Decode(a) => decode::decode_bench(a),
        Which::Update(a) => update::update_bench(a),
    }
    .map(|_| ExitCode::SUCCESS)
}

fn transport(a: TransportArgs) -> anyhow::Result<()> {
    anyhow::ensure!(a.rollouts >= 1, "--rollouts {}: at least 1", a.rollouts);
    anyhow::ensure!(
        a.rounds > 0 || a.rounds_csv.is_none(),
        "--rounds-csv: there are no paired rounds to write without --rounds N"
    );
    let recs = scale_episodes(&a.scales, a.rollouts)?;
    let mut rows = vec![
        "scale,rollouts,bytes_per_episode,wire_bytes_per_episode,mode,path,episodes,seconds,episodes_per_s,gb_per_s,wire_gb_per_s,receiver_us_per_episode"
            .to_string(),
    ];
    println!(
        "| scale | MB / episode | wire MB / episode | mode | path | episodes/s | GB/s of records | GB/s on the wire | receiver µs / episode | speed-up |"
    );
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for (s, rec) in &recs {
        let record_bytes = (rec.shape.words() * 8) as f64;
        let n = episodes_for(rec, a.episodes);
        let n_zenoh = zenoh_episodes(rec, n);
        let mb = record_bytes / 1e6;
        for (mode, integrity) in [("transport", false), ("with-checksum", true)] {
            let mut paths = vec![
                ("iceoryx2", over_iceoryx2(rec, n, s, integrity)?),
                ("unix-socket", over_socket(rec, n, integrity)?),
            ];
            // Zenoh's episodes always carry their checksum, as the remote workers send them.
            if integrity {
                paths.push(("zenoh-tcp-loopback", over_zenoh::loopback(rec, n_zenoh)?));
                if a.namespaces {
                    paths.push((
                        "zenoh-tcp-namespaces",
                        over_zenoh::across_namespaces(s, a.rollouts, n_zenoh)?,
                    ));
                }
            }
            let socket_seconds = paths[1].1.seconds / paths[1].1.bytes as f64;
            for (path, m) in &paths {
                let episodes = m.episodes(rec);
                let eps = episodes / m.seconds;
                let gbs = m.bytes as f64 / m.seconds / 1e9;
                let wire_gbs = m.wire_bytes as f64 / m.seconds / 1e9;
                let wire = m.wire_bytes as f64 / episodes;
                let cpu_us = m.receiver_us(rec);
                let speedup = socket_seconds / (m.seconds / m.bytes as f64);
                println!(
                    "| {s} | {mb:.3} | {:.3} | {mode} | {path} | {eps:.0} | {gbs:.2} | {wire_gbs:.2} | {cpu_us:.1} | {speedup:.1}x |",
                    wire / 1e6
                );
                rows.push(format!(
                    "{s},{},{},{wire:.0},{mode},{path},{},{:.6},{eps:.1},{gbs:.3},{wire_gbs:.3},{cpu_us:.2}",
                    rec.shape.rollouts,
                    rec.shape.words() * 8,
                    episodes.round(),
                    m.seconds
                ));
            }
        }
    }
    csv::write_csv(a.csv.as_deref(), &rows)?;
    read_states(&recs)?;
    if a.rounds > 0 {
        let rows = rounds::paired_rounds(&recs, a.episodes, a.rounds, a.namespaces)?;
        csv::write_csv(a.rounds_csv.as_deref(), &rows)?;
    }
    Ok(())
}

/// What a held episode costs the learner when it learns from it: every step's state copied
/// into a batch (`uav_policy::learn::stack_states`), from the record whole, as a local one
/// lies in shared memory, and from its compact form, as a remote one is held. Each read
/// takes the view the learner takes at each update; a compact record's words were checked
/// once, as they arrived (the Zenoh rows count that).
fn read_states(recs: &[(String, RecordBuf)]) -> anyhow::Result<()> {
    println!();
    println!("| scale | record | µs / episode, states into a batch |");
    println!("|---|---|---|");
    for (s, rec) in recs {
        for (form, compact) in [("whole", false), ("compact", true)] {
            println!("| {s} | {form} | {:.1} |", rounds::read_us(rec, compact)?);
        }
    }
    Ok(())
}

fn train(a: TrainArgs) -> anyhow::Result<()> {
    let base = std::fs::read_to_string(&a.config)
        .with_context(|| format!("reading {}", a.config.display()))?;
    let exe = std::env::current_exe()?;
    let dir = tempfile_dir()?;
    let mut rows =
        vec!["scale,workers,max_policy_lag,episodes,seconds,episodes_per_s,efficiency".to_string()];
    println!("| scale | workers | lag | episodes/s | scaling efficiency |");
    println!("|---|---|---|---|---|");
    for s in &a.scales {
        parse_scale(s).with_context(|| format!("--scales: `{s}` is not a scale like 10x3"))?;
        let config = dir.join(format!("{s}.toml"));
        let text: String = base
            .lines()
            .map(|l| {
                if l.starts_with("scales") {
                    format!("scales = [\"{s}\"]")
                } else if l.starts_with("checkpoint") || l.starts_with("validate_every") {
                    // No copy to the committed checkpoint; no validation inside the timing.
                    if l.starts_with("validate_every") {
                        "validate_every = 0".into()
                    } else {
                        String::new()
                    }
                } else {
                    l.to_string()
                }
            })
            .collect::<Vec<_>>()
            .join("\n");
        std::fs::write(&config, text)?;
        // Episodes/s of one worker, per lag.
        let mut one_worker: std::collections::HashMap<usize, f64> = Default::default();
        for &workers in &a.workers {
            let lags: Vec<usize> = if workers == 0 {
                vec![0]
            } else {
                a.lags.clone()
            };
            for lag in lags {
                let out = dir.join(format!("{s}-{workers}-{lag}"));
                let o = Command::new(&exe)
                    .args(["train", config.to_str().unwrap(), "--device", "cpu"])
                    .args(["--out", out.to_str().unwrap()])
                    .args(["--episodes", &a.episodes.to_string()])
                    .args(["--workers", &workers.to_string()])
                    .args(["--max-policy-lag", &lag.to_string()])
                    .output()?;
                if !o.status.success() {
                    bail!("train failed: {}", String::from_utf8_lossy(&o.stderr));
                }
                let stdout = String::from_utf8_lossy(&o.stdout);
                let secs: f64 = stdout
                    .lines()
                    .find_map(|l| {
                        l.split(" episodes in ")
                            .nth(1)?
                            .split(' ')
                            .next()?
                            .parse()
                            .ok()
                    })
                    .context("the train command's timing line")?;
                let eps = a.episodes as f64 / secs;
                if workers == 1 {
                    one_worker.insert(lag, eps);
                }
                let efficiency = match one_worker.get(&lag) {
                    Some(one) if workers > 0 => format!("{:.2}", eps / (workers as f64 * one)),
                    _ => "-".into(),
                };
                println!("| {s} | {workers} | {lag} | {eps:.1} | {efficiency} |");
                rows.push(format!(
                    "{s},{workers},{lag},{},{secs:.3},{eps:.2},{efficiency}",
                    a.episodes
                ));
            }
        }
    }
    csv::write_csv(a.csv.as_deref(), &rows)?;
    let _ = std::fs::remove_dir_all(&dir);
    Ok(())
}
