//! What the fleet benchmarks share: a real episode's record, what a path measured, CPU
//! clocks and a scratch folder.

use std::path::PathBuf;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{EnvBatch, Pair, RecordBuf, RecordShape};

/// A real episode's record: one rollout of a random feasible policy on a paper instance.
pub fn episode(u: usize, v: usize, rollouts: usize, seed: u64) -> RecordBuf {
    let s = generate(&GeneratorConfig::paper(u, v), seed);
    let mut buf = RecordBuf::new(RecordShape::of(&s, rollouts));
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut batch = EnvBatch::repeat(&s, rollouts);
    let mut rec = buf.writer();
    let mut t = 0;
    let mut reward = vec![0.0; rollouts];
    while !batch.all_done() {
        rec.write_state(t, &batch);
        // A feasible pair for each rollout still going; a finished one's is ignored.
        let picks: Vec<Option<(usize, usize)>> = batch
            .envs()
            .iter()
            .map(|env| {
                let feasible: Vec<usize> = (0..u * v).filter(|&k| env.mask()[k]).collect();
                (!feasible.is_empty()).then(|| {
                    (
                        feasible[rng.random_range(0..feasible.len())],
                        feasible.len(),
                    )
                })
            })
            .collect();
        let pairs: Vec<Pair> = picks
            .iter()
            .map(|p| {
                let k = p.map_or(0, |(k, _)| k);
                Pair {
                    uav: k / v,
                    target: k % v,
                }
            })
            .collect();
        batch.step(&pairs, &mut reward).expect("a feasible pair");
        let (a, r, l) = rec.step_mut(t);
        for (j, p) in picks.iter().enumerate() {
            (a[j], r[j], l[j]) = match p {
                Some((k, n)) => (*k as i32, reward[j] as f32, -(*n as f32).ln()),
                None => (-1, 0.0, 0.0),
            };
        }
        t += 1;
    }
    for (e, env) in rec.effectiveness_mut().iter_mut().zip(batch.envs()) {
        *e = env.effectiveness();
    }
    buf.steps = t;
    buf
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

pub fn tempfile_dir() -> anyhow::Result<PathBuf> {
    let dir = std::env::temp_dir().join(format!("uav-bench-{}", std::process::id()));
    std::fs::create_dir_all(&dir)?;
    Ok(dir)
}
