//! The bytes of each message over Zenoh: little-endian 64-bit words, a fixed header of one
//! word per field (tagged with a message kind), then the payload. Decoding checks every
//! length and range and the episode's checksum, so a malformed message is an error, never
//! a panic or a record of the wrong shape.

use uav_fleet::{EpisodeHeader, Heartbeat, WeightsHeader, checksum, weights_checksum};
use uav_model::sim::{Record, compact};

use crate::{Malformed, PooledWords, RecordPool};

/// The first word of each message: what it is, and the wire format's version.
const EPISODE: u64 = 0x5541_5645_5049_0004; // "UAVEPI" 4: the compact residual record
const WEIGHTS: u64 = 0x5541_5657_4754_0001; // "UAVWGT" 1
const HEARTBEAT: u64 = 0x5541_5648_4254_0001; // "UAVHBT" 1

const EPISODE_WORDS: usize = 13;
const WEIGHTS_WORDS: usize = 8;
const HEARTBEAT_WORDS: usize = 18;

/// The little-endian 64-bit words of `bytes` (a whole number of them).
fn words_le(bytes: &[u8]) -> impl Iterator<Item = u64> + '_ {
    bytes
        .chunks_exact(8)
        .map(|c| u64::from_le_bytes(c.try_into().expect("8 bytes")))
}

/// Fills `words` from the little-endian words of `bytes` (as long): one copy of the bytes,
/// then a byte swap of each word on a big-endian host (none on a little-endian one).
fn copy_words_le(words: &mut [u64], bytes: &[u8]) {
    bytemuck::cast_slice_mut::<u64, u8>(words).copy_from_slice(bytes);
    if cfg!(target_endian = "big") {
        for w in words {
            *w = u64::from_le(*w);
        }
    }
}

fn bytes_of(words: &[u64]) -> Vec<u8> {
    words.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// The message's words, once its length is a whole number of them.
fn words_of(bytes: &[u8], what: &str) -> Result<Vec<u64>, Malformed> {
    if !bytes.len().is_multiple_of(8) {
        return Err(Malformed(format!(
            "{what}: {} bytes, not whole words",
            bytes.len()
        )));
    }
    Ok(words_le(bytes).collect())
}

fn u32_of(word: u64, field: &str) -> Result<u32, Malformed> {
    u32::try_from(word).map_err(|_| Malformed(format!("{field} = {word} is out of range")))
}

/// Splits a message into its header words and payload, checking the kind tag.
fn split<'a>(
    words: &'a [u64],
    tag: u64,
    header: usize,
    what: &str,
) -> Result<(&'a [u64], &'a [u64]), Malformed> {
    if words.len() < header || words[0] != tag {
        return Err(Malformed(format!("{what}: no {what} header")));
    }
    Ok(words.split_at(header))
}

/// An episode: its header, then its record's played part in compact form
/// ([`Record::compact`]), whose words the checksum covers. `record` holds the shape's
/// words, as the worker filled them.
pub fn encode_episode(h: &EpisodeHeader, record: &[u64]) -> Vec<u8> {
    let compact = Record::new(h.shape(), h.steps as usize, record).compact();
    frame_episode(h, &compact)
}

/// [`encode_episode`] of a record already in compact form (`payload`, from
/// [`Record::compact`]): the header, the checksum of `payload`, and a copy of it.
pub fn frame_episode(h: &EpisodeHeader, payload: &[u64]) -> Vec<u8> {
    let head = [
        EPISODE,
        h.worker as u64,
        h.incarnation as u64,
        h.seq,
        h.task,
        h.weight_version,
        h.steps as u64,
        h.steps_cap as u64,
        h.rollouts as u64,
        h.n_uavs as u64,
        h.n_targets as u64,
        1,
        checksum(payload),
    ];
    let mut out = Vec::with_capacity((head.len() + payload.len()) * 8);
    out.extend(bytes_of(&head));
    out.extend(bytes_of(payload));
    out
}

/// A decoded episode, or why it was refused.
pub type Decoded = Result<(EpisodeHeader, PooledWords), Malformed>;

/// An episode's header and its record's compact words, in a buffer of `pool` (read them
/// with [`Record::from_checked_compact`]: they are checked here). Checked: the shape holds
/// at most `max_words` words (the run's largest record, so a small message cannot make the
/// learner allocate for a large one), the steps fit the cap, the checksum matches, and the
/// words are ones that [`encode_episode`] could have written.
pub fn decode_episode(bytes: &[u8], max_words: usize, pool: &RecordPool) -> Decoded {
    let head = EPISODE_WORDS * 8;
    if bytes.len() < head || !bytes.len().is_multiple_of(8) {
        return Err(Malformed(format!(
            "episode: {} bytes, not a header and whole words",
            bytes.len()
        )));
    }
    let (head, payload) = bytes.split_at(head);
    let words = words_of(head, "episode")?;
    let (w, _) = split(&words, EPISODE, EPISODE_WORDS, "episode")?;
    let h = EpisodeHeader {
        worker: u32_of(w[1], "worker")?,
        incarnation: u32_of(w[2], "incarnation")?,
        seq: w[3],
        task: w[4],
        weight_version: w[5],
        steps: u32_of(w[6], "steps")?,
        steps_cap: u32_of(w[7], "steps_cap")?,
        rollouts: u32_of(w[8], "rollouts")?,
        n_uavs: u32_of(w[9], "n_uavs")?,
        n_targets: u32_of(w[10], "n_targets")?,
        checked: u32_of(w[11], "checked")?,
        checksum: w[12],
    };
    let shape = h.shape();
    // The shape's size, computed without overflow from untrusted numbers.
    let size = [shape.rollouts, shape.n_uavs, shape.n_targets]
        .iter()
        .fold(shape.steps_cap as u128, |n, &k| n * k as u128);
    if size > 1 << 32 || shape.words() > max_words {
        return Err(Malformed(format!(
            "episode of task {}: a shape of {shape:?}, larger than the run's records",
            h.task
        )));
    }
    if h.steps > h.steps_cap {
        return Err(Malformed(format!(
            "episode of task {}: {} steps over a cap of {}",
            h.task, h.steps, h.steps_cap
        )));
    }
    let most = compact::max_words(shape, h.steps as usize);
    if payload.len() / 8 > most {
        return Err(Malformed(format!(
            "episode of task {}: {} words, more than a compact record of {shape:?} with {} \
             steps can take ({most})",
            h.task,
            payload.len() / 8,
            h.steps
        )));
    }
    let mut record = pool.take(payload.len() / 8);
    copy_words_le(record.as_mut_slice(), payload);
    if h.checked != 1 || checksum(&record) != h.checksum {
        return Err(Malformed(format!(
            "episode of task {}: the checksum does not match",
            h.task
        )));
    }
    Record::from_compact(shape, h.steps as usize, &record)
        .map_err(|e| Malformed(format!("episode of task {}: {e}", h.task)))?;
    Ok((h, record))
}

/// A weight version and its floats.
pub fn encode_weights(h: &WeightsHeader, weights: &[f32]) -> Vec<u8> {
    let head = [
        WEIGHTS,
        h.version,
        h.first_needed_task,
        h.window_end_task,
        h.total_tasks,
        h.finished,
        weights.len() as u64,
        weights_checksum(weights),
    ];
    let mut out = bytes_of(&head);
    out.extend(weights.iter().flat_map(|x| x.to_le_bytes()));
    if weights.len() % 2 == 1 {
        out.extend([0u8; 4]);
    }
    out
}

/// A weight version, checked against its length and checksum.
pub fn decode_weights(bytes: &[u8]) -> Result<(WeightsHeader, Vec<f32>), Malformed> {
    let words = words_of(bytes, "weights")?;
    let (w, _) = split(&words, WEIGHTS, WEIGHTS_WORDS, "weights")?;
    let n = w[6] as usize;
    let body = &bytes[WEIGHTS_WORDS * 8..];
    if body.len() != n.div_ceil(2) * 8 {
        return Err(Malformed(format!(
            "weights: {} bytes for {n} floats",
            body.len()
        )));
    }
    let floats: Vec<f32> = body[..n * 4]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes(c.try_into().expect("4 bytes")))
        .collect();
    if weights_checksum(&floats) != w[7] {
        return Err(Malformed("weights: the checksum does not match".into()));
    }
    let h = WeightsHeader {
        version: w[1],
        first_needed_task: w[2],
        window_end_task: w[3],
        total_tasks: w[4],
        finished: w[5],
        n_floats: n as u64,
        checksum: w[7],
    };
    Ok((h, floats))
}

pub fn encode_heartbeat(b: &Heartbeat) -> Vec<u8> {
    bytes_of(&[
        HEARTBEAT,
        b.role as u64,
        b.slot as u64,
        b.incarnation as u64,
        b.pid as u64,
        b.time_ms,
        b.episodes,
        b.updates,
        b.weight_version,
        b.queue_depth,
        b.dropped_stale,
        b.dropped_repeat,
        b.torn,
        b.mean_lag.to_bits(),
        b.finished as u64,
        b.reserved as u64,
        0,
        0,
    ])
}

pub fn decode_heartbeat(bytes: &[u8]) -> Result<Heartbeat, Malformed> {
    let words = words_of(bytes, "heartbeat")?;
    let (w, rest) = split(&words, HEARTBEAT, HEARTBEAT_WORDS, "heartbeat")?;
    if !rest.is_empty() {
        return Err(Malformed("heartbeat: trailing words".into()));
    }
    Ok(Heartbeat {
        role: u32_of(w[1], "role")?,
        slot: u32_of(w[2], "slot")?,
        incarnation: u32_of(w[3], "incarnation")?,
        pid: u32_of(w[4], "pid")?,
        time_ms: w[5],
        episodes: w[6],
        updates: w[7],
        weight_version: w[8],
        queue_depth: w[9],
        dropped_stale: w[10],
        dropped_repeat: w[11],
        torn: w[12],
        mean_lag: f64::from_bits(w[13]),
        finished: u32_of(w[14], "finished")?,
        reserved: u32_of(w[15], "reserved")?,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn episode() -> (EpisodeHeader, Vec<u64>) {
        let h = EpisodeHeader {
            worker: 2,
            incarnation: 1,
            seq: 7,
            task: 40,
            weight_version: 3,
            steps: 2,
            steps_cap: 3,
            rollouts: 2,
            n_uavs: 3,
            n_targets: 2,
            checked: 1,
            checksum: 0,
        };
        let mut words: Vec<u64> = (0..h.shape().words() as u64).map(|i| i * 31 + 5).collect();
        // Masks of 0 and 1, and each action the first pair its mask allows (or -1).
        let mut w = uav_model::sim::RecordMut::new(h.shape(), &mut words);
        for t in 0..3 {
            w.mask_mut(t).iter_mut().for_each(|m| *m &= 1);
            let masks = w.mask_mut(t).to_vec();
            let (actions, _, _) = w.step_mut(t);
            for (a, m) in actions.iter_mut().zip(masks.chunks(6)) {
                *a = m.iter().position(|&x| x == 1).map_or(-1, |k| k as i32);
            }
        }
        (h, words)
    }

    #[test]
    fn an_episode_round_trips_and_every_corruption_is_caught() {
        let (h, words) = episode();
        let max = h.shape().words();
        let bytes = encode_episode(&h, &words);
        assert!(bytes.len() < max * 8, "the unplayed step is not sent");
        let compact = Record::new(h.shape(), 2, &words).compact();
        assert_eq!(frame_episode(&h, &compact), bytes);
        let pool = RecordPool::new(4);
        let (got, record) = decode_episode(&bytes, max, &pool).unwrap();
        assert_eq!((got.task, got.seq, got.shape()), (h.task, h.seq, h.shape()));
        let (sent, back) = (
            Record::new(h.shape(), 2, &words),
            Record::from_compact(got.shape(), got.steps as usize, &record).unwrap(),
        );
        let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        let states = |r: &Record| {
            let mut all = Vec::new();
            r.states(|_, f, m| all.push((bits(f), m.to_vec())));
            all
        };
        assert_eq!(states(&sent), states(&back));
        assert_eq!(sent.actions(), back.actions());
        assert_eq!(bits(sent.rewards()), bits(back.rewards()));
        assert_eq!(bits(sent.log_probs()), bits(back.log_probs()));
        assert_eq!(sent.effectiveness(), back.effectiveness());
        // A flipped payload bit, a cut, a wrong tag, an inflated shape, a shape beyond the
        // run's largest record: all refused.
        let mut flipped = bytes.clone();
        *flipped.last_mut().unwrap() ^= 1;
        let mut tag = bytes.clone();
        tag[0] ^= 1;
        let mut shape = bytes.clone();
        shape[9 * 8] = 200;
        for bad in [
            flipped,
            bytes[..bytes.len() - 8].to_vec(),
            bytes[..5].to_vec(),
            tag,
            shape,
            Vec::new(),
        ] {
            assert!(decode_episode(&bad, max, &pool).is_err());
        }
        assert!(decode_episode(&bytes, max - 1, &pool).is_err());
        // A message longer than any compact record of its shape is refused before it is
        // copied.
        let most = compact::max_words(h.shape(), h.steps as usize);
        let mut long = bytes.clone();
        long.resize(EPISODE_WORDS * 8 + (most + 1) * 8, 0);
        let err = decode_episode(&long, max, &pool).unwrap_err();
        assert!(err.0.contains("more than a compact record"), "{}", err.0);
    }

    #[test]
    fn weights_and_heartbeats_round_trip() {
        let h = WeightsHeader {
            version: 4,
            first_needed_task: 8,
            window_end_task: 16,
            total_tasks: 64,
            ..WeightsHeader::default()
        };
        let w = [0.5f32, -1.25, 3.0];
        let (got, floats) = decode_weights(&encode_weights(&h, &w)).unwrap();
        assert_eq!(floats, w);
        assert_eq!((got.version, got.window_end_task), (4, 16));
        let mut bad = encode_weights(&h, &w);
        bad[WEIGHTS_WORDS * 8] ^= 1;
        assert!(decode_weights(&bad).is_err());
        let beat = Heartbeat {
            role: 1,
            slot: 3,
            episodes: 99,
            mean_lag: 0.25,
            ..Heartbeat::default()
        };
        assert_eq!(decode_heartbeat(&encode_heartbeat(&beat)).unwrap(), beat);
        assert!(decode_heartbeat(&encode_episode(&episode().0, &episode().1)).is_err());
    }
}
