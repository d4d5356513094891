//! `bench transport`'s rows on one host: episodes from a producer thread to a consumer
//! thread over iceoryx2 (the record in the loaned sample, read where it lies) and serialized
//! through a Unix socket (encoded, written, read into a buffer and decoded).

use std::io::{Read, Write};
use std::os::unix::net::UnixStream;
use std::time::Instant;

use uav_fleet::{EpisodeQueue, EpisodeReceiver, EpisodeSender, FleetNode, ServiceNames, checksum};
use uav_model::sim::RecordBuf;

use super::measure::{Measured, thread_cpu};

/// Reads one word in every 4 KiB page: the consumer has the record in its hands.
fn touch(words: &[u64]) -> u64 {
    words.iter().step_by(512).fold(0, |a, &w| a ^ w)
}

pub fn over_iceoryx2(
    rec: &RecordBuf,
    n: usize,
    tag: &str,
    integrity: bool,
) -> anyhow::Result<Measured> {
    let names = ServiceNames::of(&format!("bench-{}-{tag}-{integrity}", std::process::id()));
    let queue = EpisodeQueue {
        max_words: rec.shape.words(),
        depth: 16,
        held: 2,
        loans: 1,
    };
    let ready = std::sync::Barrier::new(2);
    let bytes = (rec.shape.words() * 8) as u64 * n as u64;
    // Credits: the producer stays within half the queue of the consumer, as the fleet's
    // task window keeps workers, so iceoryx2's retry-until-delivered path (slow when a
    // queue is full) is not what is measured.
    let consumed = std::sync::atomic::AtomicUsize::new(0);
    let (start, cpu) = std::thread::scope(|scope| -> anyhow::Result<(Instant, f64)> {
        let receiver = scope.spawn(|| -> anyhow::Result<(Instant, f64)> {
            let node = FleetNode::without_signals("bench-receiver")?;
            let rx = EpisodeReceiver::new(&node, &names, queue)?;
            ready.wait();
            let start = Instant::now();
            // The receiver's work: the calls that returned an episode, through its check
            // and release; the empty polls between them are idle, not cost.
            let (mut got, mut busy) = (0, 0.0);
            while got < n {
                let polled = Instant::now();
                match rx.receive()? {
                    Some(ep) => {
                        anyhow::ensure!(ep.is_intact(), "a torn sample");
                        std::hint::black_box(touch(ep.words()));
                        drop(ep);
                        busy += polled.elapsed().as_secs_f64();
                        got += 1;
                        consumed.store(got, std::sync::atomic::Ordering::Release);
                    }
                    None => std::thread::yield_now(),
                }
            }
            Ok((start, busy))
        });
        let node = FleetNode::without_signals("bench-sender")?;
        let mut tx = EpisodeSender::new(&node, &names, queue, 0, 0)?;
        ready.wait();
        for k in 0..n {
            while k - consumed.load(std::sync::atomic::Ordering::Acquire) >= queue.depth / 2 {
                std::thread::yield_now();
            }
            // With integrity the producer writes the record and its checksum, the consumer
            // verifies it; without, the record is taken as written in place by the rollout.
            tx.send_with(rec.shape, k as u64, 0, integrity, |mut w| {
                if integrity {
                    w.copy_from(&rec.words);
                }
                w.finish(rec.steps)
            })?;
        }
        receiver.join().expect("the receiver thread")
    })?;
    Ok(measured(start, bytes, cpu))
}

const HEADER_BYTES: usize = 64;

pub fn over_socket(rec: &RecordBuf, n: usize, integrity: bool) -> anyhow::Result<Measured> {
    let (mut a, mut b) = UnixStream::pair()?;
    let words = rec.shape.words();
    let bytes = (words * 8) as u64 * n as u64;
    let ready = std::sync::Barrier::new(2);
    let (start, cpu) = std::thread::scope(|scope| -> anyhow::Result<(Instant, f64)> {
        let receiver = scope.spawn(|| -> anyhow::Result<(Instant, f64)> {
            let mut header = [0u8; HEADER_BYTES];
            let mut payload = Vec::new();
            ready.wait();
            let start = Instant::now();
            let cpu0 = thread_cpu();
            for _ in 0..n {
                b.read_exact(&mut header)?;
                let len = u64::from_le_bytes(header[0..8].try_into()?) as usize;
                let sum = u64::from_le_bytes(header[8..16].try_into()?);
                payload.resize(len * 8, 0);
                b.read_exact(&mut payload)?;
                // Decode into the consumer's own words.
                let decoded: Vec<u64> = payload
                    .chunks_exact(8)
                    .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
                    .collect();
                if integrity {
                    anyhow::ensure!(checksum(&decoded) == sum, "a corrupt message");
                }
                std::hint::black_box(touch(&decoded));
            }
            Ok((start, thread_cpu() - cpu0))
        });
        let mut message = Vec::with_capacity(HEADER_BYTES + words * 8);
        ready.wait();
        for _ in 0..n {
            // Encode: a header with the length and checksum, then the words.
            message.clear();
            message.extend_from_slice(&(words as u64).to_le_bytes());
            let sum = if integrity { checksum(&rec.words) } else { 0 };
            message.extend_from_slice(&sum.to_le_bytes());
            message.resize(HEADER_BYTES, 0);
            for w in &rec.words {
                message.extend_from_slice(&w.to_le_bytes());
            }
            a.write_all(&message)?;
        }
        receiver.join().expect("the receiver thread")
    })?;
    Ok(measured(start, bytes, cpu))
}

/// What an on-host path measured from `start`: its records are its messages.
fn measured(start: Instant, bytes: u64, receiver_cpu: f64) -> Measured {
    Measured {
        seconds: start.elapsed().as_secs_f64(),
        bytes,
        wire_bytes: bytes,
        receiver_cpu,
    }
}
