//! What the fleet benchmarks share: a real episode's record, what a path measured, CPU
//! clocks and a scratch folder.

use std::path::PathBuf;

use anyhow::Context;
use uav_model::generator::{GeneratorConfig, generate, parse_scale};
use uav_model::sim::RecordBuf;

/// A real episode's record: `rollouts` rollouts of a random feasible policy on a paper
/// instance.
pub fn episode(u: usize, v: usize, rollouts: usize, seed: u64) -> RecordBuf {
    RecordBuf::played_at_random(
        &generate(&GeneratorConfig::paper(u, v), seed),
        rollouts,
        seed,
    )
}

/// Each scale of `--scales` with its [`episode`] of `rollouts` rollouts (seed 1).
pub fn scale_episodes(
    scales: &[String],
    rollouts: usize,
) -> anyhow::Result<Vec<(String, RecordBuf)>> {
    scales
        .iter()
        .map(|s| {
            let (u, v) = parse_scale(s)
                .with_context(|| format!("--scales: `{s}` is not a scale like 10x3"))?;
            Ok((s.clone(), episode(u, v, rollouts, 1)))
        })
        .collect()
}

/// What one path measured: wall time (for Zenoh, from the first message to the last),
/// bytes of records moved in that time, and the CPU time the receiving side spent (its
/// thread; for the namespaces, its whole process).
pub struct Measured {
    pub seconds: f64,
    pub bytes: u64,
    /// Bytes of the messages that carried them: the records themselves, but for Zenoh,
    /// whose messages hold only what the learner reads (`uav_remote::compact`).
    pub wire_bytes: u64,
    pub receiver_cpu: f64,
}

impl Measured {
    /// How many of `rec`'s episodes the path carried.
    pub fn episodes(&self, rec: &RecordBuf) -> f64 {
        self.bytes as f64 / (rec.shape.words() * 8) as f64
    }

    /// The receiving side's CPU time per episode of `rec`, µs.
    pub fn receiver_us(&self, rec: &RecordBuf) -> f64 {
        self.receiver_cpu / self.episodes(rec) * 1e6
    }
}

/// CPU seconds of the calling thread.
pub fn thread_cpu() -> f64 {
    cpu_clock(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// CPU seconds of this process, all threads.
pub fn process_cpu() -> f64 {
    cpu_clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

fn cpu_clock(clock: libc::clockid_t) -> f64 {
    let mut t = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime writes the timespec it is given.
    unsafe { libc::clock_gettime(clock, &mut t) };
    t.tv_sec as f64 + t.tv_nsec as f64 * 1e-9
}

/// Episodes the iceoryx2 and socket rows send of `rec`: `episodes`, fewer for large
/// records, so each path runs a second or more.
pub fn episodes_for(rec: &RecordBuf, episodes: usize) -> usize {
    (episodes * 30_000 / (rec.shape.words() * 8).max(1)).clamp(500, episodes)
}

/// Bytes a Zenoh row carries at the least.
const ZENOH_WIRE_BYTES: usize = 512 << 20;

/// Episodes a Zenoh row sends: `n`, or as many as carry [`ZENOH_WIRE_BYTES`] in their
/// compact form if that is more. A Zenoh row is a throughput in the steady state, which its
/// first messages are not (the TCP window opens, and Zenoh and the receiver's pool take
/// their buffers). With the other paths' count, 500 episodes at 50x10 (2.2 MB whole, about
/// 94 kB compact), a row lasted about 50 ms.
pub fn zenoh_episodes(rec: &RecordBuf, n: usize) -> usize {
    let wire = rec.record().compact().len() * 8;
    n.max(ZENOH_WIRE_BYTES / wire.max(1))
}

pub fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("uav-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}
