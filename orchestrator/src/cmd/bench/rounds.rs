//! `bench transport --rounds N`: what a remote episode costs the learner against a local
//! one, measured in N paired rounds.
//!
//! One run's ratio of two costs of a few microseconds moves with this VM's memory from run
//! to run (the iceoryx2 cost it is divided by moved 1.3-4.2 µs across five runs at 10x3).
//! So each round measures both paths back to back, under the same conditions, and the
//! table gives every round's ratio with their median and range.
//!
//! - a local episode: received over iceoryx2 with its checksum verified (the receiver's
//!   busy time), then its states read from the whole record, as the learner reads one
//!   lying in shared memory;
//! - a remote episode: received over Zenoh TCP, decoded, checked and held (the receiving
//!   thread on loopback, the whole receiving process between the namespaces, Zenoh's
//!   threads in it), then its states read from its compact form, as the learner holds it.

use std::time::Instant;

use uav_model::sim::{Record, RecordBuf};

use super::measure::{episodes_for, zenoh_episodes};
use super::on_host::over_iceoryx2;
use super::over_zenoh;

/// One round's costs at one scale, µs an episode.
struct Round {
    local_us: f64,
    remote_us: f64,
    wire_gb_per_s: f64,
}

impl Round {
    fn ratio(&self) -> f64 {
        self.remote_us / self.local_us
    }
}

/// The learner's read of one held episode's states (every step's features and mask copied
/// into a batch), µs, from the whole record or from its compact form.
pub fn read_us(rec: &RecordBuf, compact: bool) -> anyhow::Result<f64> {
    // The compact form, checked once as it is on arrival; the whole record needs none.
    let words = match compact {
        true => {
            let words = rec.record().compact();
            Record::from_compact(rec.shape, rec.steps, &words)?;
            Some(words)
        }
        false => None,
    };
    let n = (2_000_000_000 / (rec.shape.words() * 8)).clamp(200, 200_000);
    let (mut xs, mut ms) = (Vec::new(), Vec::new());
    let start = Instant::now();
    for _ in 0..n {
        xs.clear();
        ms.clear();
        // The view the learner takes of a held episode at each update.
        let record = match &words {
            None => rec.record(),
            Some(words) => Record::from_checked_compact(rec.shape, rec.steps, words),
        };
        record.states(|_, f, m| {
            xs.extend_from_slice(f);
            ms.extend_from_slice(m);
        });
        std::hint::black_box((&xs, &ms));
    }
    Ok(start.elapsed().as_secs_f64() / n as f64 * 1e6)
}

fn round(
    scale: &str,
    rec: &RecordBuf,
    (n, n_zenoh): (usize, usize),
    namespaces: bool,
) -> anyhow::Result<Round> {
    let local = over_iceoryx2(rec, n, scale, true)?;
    let remote = match namespaces {
        true => over_zenoh::across_namespaces(scale, rec.shape.rollouts, n_zenoh)?,
        false => over_zenoh::loopback(rec, n_zenoh)?,
    };
    Ok(Round {
        local_us: local.receiver_us(rec) + read_us(rec, false)?,
        remote_us: remote.receiver_us(rec) + read_us(rec, true)?,
        wire_gb_per_s: remote.wire_bytes as f64 / remote.seconds / 1e9,
    })
}

/// The median of `xs` (the mean of the middle two of an even count).
pub fn median(xs: &[f64]) -> f64 {
    let mut s = xs.to_vec();
    s.sort_by(f64::total_cmp);
    let k = s.len() / 2;
    match s.len() % 2 {
        0 => (s[k - 1] + s[k]) / 2.0,
        _ => s[k],
    }
}

fn range(xs: &[f64]) -> (f64, f64) {
    let lo = xs.iter().copied().fold(f64::INFINITY, f64::min);
    let hi = xs.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    (lo, hi)
}

/// Runs `rounds` paired rounds for each scale's episode (the scales taken in turn within
/// each round, so a slow spell of the machine falls on every scale alike), prints each
/// round and the summary, and returns the CSV rows.
pub fn paired_rounds(
    scale_episodes: &[(String, RecordBuf)],
    episodes: usize,
    rounds: usize,
    namespaces: bool,
) -> anyhow::Result<Vec<String>> {
    let path = match namespaces {
        true => "zenoh-tcp-namespaces",
        false => "zenoh-tcp-loopback",
    };
    let recs: Vec<_> = scale_episodes
        .iter()
        .map(|(s, rec)| {
            let n = episodes_for(rec, episodes);
            (s.as_str(), (n, zenoh_episodes(rec, n)), rec)
        })
        .collect();
    let mut rows = vec![
        "scale,rollouts,path,round,local_us_per_episode,remote_us_per_episode,ratio,wire_gb_per_s"
            .to_string(),
    ];
    println!();
    println!(
        "Paired rounds ({path} against iceoryx2; µs an episode, received and read, as the learner holds it):"
    );
    println!();
    println!("| scale | round | local µs | remote µs | ratio | wire GB/s |");
    println!("|---|---|---|---|---|---|");
    let mut all: Vec<Vec<Round>> = (0..recs.len()).map(|_| Vec::new()).collect();
    for k in 1..=rounds {
        for ((s, counts, rec), done) in recs.iter().zip(&mut all) {
            let r = round(s, rec, *counts, namespaces)?;
            println!(
                "| {s} | {k} | {:.2} | {:.2} | {:.2}x | {:.2} |",
                r.local_us,
                r.remote_us,
                r.ratio(),
                r.wire_gb_per_s
            );
            rows.push(format!(
                "{s},{},{path},{k},{:.3},{:.3},{:.4},{:.4}",
                rec.shape.rollouts,
                r.local_us,
                r.remote_us,
                r.ratio(),
                r.wire_gb_per_s
            ));
            done.push(r);
        }
    }
    println!();
    println!(
        "| scale | rounds | ratio: median | range | rounds under 2x | wire GB/s: median | range |"
    );
    println!("|---|---|---|---|---|---|---|");
    for ((s, _, _), done) in recs.iter().zip(&all) {
        let ratios: Vec<f64> = done.iter().map(Round::ratio).collect();
        let wire: Vec<f64> = done.iter().map(|r| r.wire_gb_per_s).collect();
        let ((rlo, rhi), (wlo, whi)) = (range(&ratios), range(&wire));
        println!(
            "| {s} | {rounds} | {:.2}x | {rlo:.2}-{rhi:.2}x | {} | {:.2} | {wlo:.2}-{whi:.2} |",
            median(&ratios),
            ratios.iter().filter(|&&r| r <= 2.0).count(),
            median(&wire)
        );
    }
    Ok(rows)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_median_is_the_middle_value_or_the_mean_of_the_middle_two() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0]), 5.0);
    }
}
