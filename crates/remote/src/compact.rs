//! A record as it crosses the network: only what the learner reads, each step's features
//! as a change from the step before.
//!
//! A local worker writes its record in place into shared memory, so its size costs
//! nothing. Over TCP every byte is copied several times, and most of a record is
//! repetition: the steps a rollout did not play (the record is sized for the most steps
//! any rollout could take), and, from one step to the next, the features of every pair
//! that the step left alone (only the acting UAV's and the struck target's change). So a
//! remote episode carries, as little-endian 32-bit words:
//!
//! | part | words |
//! |---|---|
//! | step 0's features | `R * N_U * N_V * 12` |
//! | each later step's features | `k`, then the `k` indices (ascending) of the feature words that differ from the step before, then their `k` new values |
//! | the masks, one bit per pair (1 = feasible) | `ceil(R * N_U * N_V / 32)` per step |
//! | actions, rewards, log-probabilities | `steps * R` each |
//! | the rollouts' E | `2 R` (f64) |
//!
//! for the `steps` played steps only, padded with zeros to whole 64-bit words. It is
//! exact: [`expand`] rebuilds every value the learner reads ([`Record`]'s sections) bit for
//! bit; the unplayed steps, which nothing reads, are not sent.

use uav_model::sim::{Record, RecordMut, RecordShape};

use crate::Malformed;

/// Words of 32 bits per step of each section.
struct PerStep {
    features: usize,
    mask_words: usize,
    rows: usize,
}

impl PerStep {
    fn of(shape: RecordShape) -> Self {
        let pairs = shape.rollouts * shape.pairs();
        PerStep {
            features: pairs * uav_model::sim::FEATURES,
            mask_words: pairs.div_ceil(32),
            rows: shape.rollouts,
        }
    }
}

/// The compact form of `record`'s played steps: little-endian bytes, a whole number of
/// 64-bit words.
pub fn compact(record: &Record<'_>) -> Vec<u8> {
    let per = PerStep::of(record.shape);
    let steps = record.steps;
    let features: &[u32] = bytemuck::cast_slice(record.features());
    let mut out: Vec<u32> = Vec::with_capacity(
        per.features + steps * (per.mask_words + 3 * per.rows) + 2 * per.rows + 64,
    );
    let mut steps_of = features.chunks_exact(per.features.max(1));
    if let Some(first) = steps_of.next() {
        out.extend_from_slice(first);
        let mut last = first;
        for step in steps_of {
            let at = out.len();
            out.push(0);
            // Blocks of 16 compared at once; only a block that differs is scanned.
            for (b, (x, y)) in step.chunks(16).zip(last.chunks(16)).enumerate() {
                if x != y {
                    let changed = (0..x.len()).filter(|&i| x[i] != y[i]);
                    out.extend(changed.map(|i| (b * 16 + i) as u32));
                }
            }
            let k = out.len() - at - 1;
            out[at] = k as u32;
            for n in at + 1..at + 1 + k {
                let i = out[n] as usize;
                out.push(step[i]);
            }
            last = step;
        }
    }
    // One step's masks, of every rollout, are one string of bits.
    let step_pairs = per.features / uav_model::sim::FEATURES;
    for mask in record.mask().chunks_exact(step_pairs.max(1)) {
        out.extend(mask.chunks(32).map(|bits| {
            bits.iter()
                .enumerate()
                .fold(0u32, |w, (b, &m)| w | (((m != 0) as u32) << b))
        }));
    }
    out.extend(record.actions().iter().map(|&a| a as u32));
    out.extend(record.rewards().iter().map(|x| x.to_bits()));
    out.extend(record.log_probs().iter().map(|x| x.to_bits()));
    out.extend(record.effectiveness().iter().flat_map(|x| {
        let b = x.to_bits();
        [b as u32, (b >> 32) as u32]
    }));
    if out.len() % 2 == 1 {
        out.push(0);
    }
    out.iter().flat_map(|w| w.to_le_bytes()).collect()
}

/// Reads little-endian 32-bit words off a compact payload, refusing to run past its end.
struct Reader<'a> {
    bytes: &'a [u8],
}

impl<'a> Reader<'a> {
    /// The next `n` words' bytes.
    fn take(&mut self, n: usize, what: &str) -> Result<&'a [u8], Malformed> {
        let Some(len) = n.checked_mul(4).filter(|&l| l <= self.bytes.len()) else {
            return Err(Malformed(format!(
                "episode: the payload ends inside {what}"
            )));
        };
        let (got, rest) = self.bytes.split_at(len);
        self.bytes = rest;
        Ok(got)
    }

    fn word(&mut self, what: &str) -> Result<u32, Malformed> {
        Ok(words(self.take(1, what)?).next().expect("one word"))
    }
}

fn words(bytes: &[u8]) -> impl Iterator<Item = u32> + '_ {
    bytes
        .chunks_exact(4)
        .map(|c| u32::from_le_bytes(c.try_into().expect("4 bytes")))
}

/// Writes the record of `shape` with `steps` played that `payload` (from [`compact`])
/// holds into `words` (`shape.words()` of them): every value the learner reads; the
/// unplayed steps keep what `words` held. Every length and index is checked: a payload
/// that is not one [`compact`] could have written is an error.
pub fn expand(
    shape: RecordShape,
    steps: usize,
    payload: &[u8],
    record: &mut [u64],
) -> Result<(), Malformed> {
    let per = PerStep::of(shape);
    let mut r = Reader { bytes: payload };
    let mut rec = RecordMut::new(shape, record);
    let n = per.features;
    let features: &mut [u32] = bytemuck::cast_slice_mut(rec.all_features_mut());
    for t in 0..steps {
        if t == 0 {
            let first = r.take(n, "step 0's features")?;
            features[..n]
                .iter_mut()
                .zip(words(first))
                .for_each(|(d, w)| *d = w);
            continue;
        }
        let k = r.word("a step's change count")? as usize;
        if k > n {
            return Err(Malformed(format!(
                "episode: {k} changed features in a step of {n}"
            )));
        }
        let (index, value) = (
            r.take(k, "a step's changed indices")?,
            r.take(k, "a step's changed values")?,
        );
        features.copy_within((t - 1) * n..t * n, t * n);
        let step = &mut features[t * n..(t + 1) * n];
        let mut last = None;
        for (i, v) in words(index).zip(words(value)) {
            let i = i as usize;
            if i >= n || last.is_some_and(|l| i <= l) {
                return Err(Malformed(
                    "episode: a step's changed indices are out of order or range".into(),
                ));
            }
            step[i] = v;
            last = Some(i);
        }
    }
    for t in 0..steps {
        let bits = r.take(per.mask_words, "the masks")?;
        for (m, w) in rec.mask_mut(t).chunks_mut(32).zip(words(bits)) {
            for (b, dst) in m.iter_mut().enumerate() {
                *dst = (w >> b & 1) as u8;
            }
        }
    }
    let n = steps * per.rows;
    let (actions, rewards, log_probs) = (
        r.take(n, "the actions")?,
        r.take(n, "the rewards")?,
        r.take(n, "the log-probabilities")?,
    );
    for t in 0..steps {
        let (a, rw, lp) = rec.step_mut(t);
        let row = 4 * t * per.rows..4 * (t + 1) * per.rows;
        a.iter_mut()
            .zip(words(&actions[row.clone()]))
            .for_each(|(d, s)| *d = s as i32);
        rw.iter_mut()
            .zip(words(&rewards[row.clone()]))
            .for_each(|(d, s)| *d = f32::from_bits(s));
        lp.iter_mut()
            .zip(words(&log_probs[row]))
            .for_each(|(d, s)| *d = f32::from_bits(s));
    }
    let e = r.take(2 * per.rows, "the rollouts' E")?;
    for (d, w) in rec.effectiveness_mut().iter_mut().zip(e.chunks_exact(8)) {
        *d = f64::from_le_bytes(w.try_into().expect("8 bytes"));
    }
    let rest = r.bytes;
    if rest.len() > 4 || rest.iter().any(|&b| b != 0) {
        return Err(Malformed(format!(
            "episode: {} bytes after the record",
            rest.len()
        )));
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use uav_model::sim::RecordBuf;

    /// A record whose features change in a few places a step, like a played one.
    fn played(shape: RecordShape, steps: usize) -> RecordBuf {
        let mut buf = RecordBuf::new(shape);
        let mut w = buf.writer();
        for t in 0..steps {
            for (i, x) in w.features_mut(t).iter_mut().enumerate() {
                *x = if i % 16 == t {
                    t as f32
                } else {
                    i as f32 * 0.5
                };
            }
            for (i, m) in w.mask_mut(t).iter_mut().enumerate() {
                *m = ((i + t) % 3 != 0) as u8;
            }
            let (a, r, l) = w.step_mut(t);
            a.iter_mut().for_each(|x| *x = t as i32 - 1);
            r.iter_mut().for_each(|x| *x = 0.25 * t as f32);
            l.iter_mut().for_each(|x| *x = -1.5 - t as f32);
        }
        w.effectiveness_mut()
            .iter_mut()
            .enumerate()
            .for_each(|(k, x)| *x = 3.0 + k as f64 / 7.0);
        buf.steps = steps;
        buf
    }

    fn same_reads(a: &Record<'_>, b: &Record<'_>) {
        let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(a.features()), bits(b.features()));
        assert_eq!(a.mask(), b.mask());
        assert_eq!(a.actions(), b.actions());
        assert_eq!(bits(a.rewards()), bits(b.rewards()));
        assert_eq!(bits(a.log_probs()), bits(b.log_probs()));
        assert_eq!(a.effectiveness(), b.effectiveness());
    }

    #[test]
    fn every_read_comes_back_bit_for_bit_and_the_payload_is_smaller() {
        let shape = RecordShape {
            steps_cap: 9,
            rollouts: 3,
            n_uavs: 5,
            n_targets: 3,
        };
        for steps in [0, 1, 2, 6, 9] {
            let buf = played(shape, steps);
            let payload = compact(&buf.record());
            let mut words = vec![u64::MAX; shape.words()];
            expand(shape, steps, &payload, &mut words).unwrap();
            same_reads(&buf.record(), &Record::new(shape, steps, &words));
            assert!(payload.len() < shape.words() * 8 / 2, "{steps} steps");
            assert!(payload.len().is_multiple_of(8));
        }
    }

    #[test]
    fn a_payload_that_compact_could_not_have_written_is_refused() {
        let shape = RecordShape {
            steps_cap: 4,
            rollouts: 2,
            n_uavs: 3,
            n_targets: 2,
        };
        let payload = compact(&played(shape, 3).record());
        let features = 2 * 3 * 2 * 12;
        let word = |p: &mut Vec<u8>, i: usize, w: u32| {
            p[4 * i..4 * i + 4].copy_from_slice(&w.to_le_bytes())
        };
        let read = |p: &[u8], i: usize| u32::from_le_bytes(p[4 * i..4 * i + 4].try_into().unwrap());
        let mut count = payload.clone();
        word(&mut count, features, features as u32 + 1);
        let mut order = payload.clone();
        let (a, b) = (read(&order, features + 1), read(&order, features + 2));
        word(&mut order, features + 1, b);
        word(&mut order, features + 2, a);
        let mut range = payload.clone();
        let k = read(&range, features) as usize;
        word(&mut range, features + k, features as u32);
        for bad in [
            payload[..payload.len() - 8].to_vec(),
            [payload.clone(), vec![1; 8]].concat(),
            count,
            order,
            range,
        ] {
            assert!(expand(shape, 3, &bad, &mut vec![0; shape.words()]).is_err());
        }
        // Fewer steps than were sent leave words over; more run past the end.
        for steps in [2, 4] {
            assert!(expand(shape, steps, &payload, &mut vec![0; shape.words()]).is_err());
        }
    }

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

        /// Any record, however its steps change, comes back bit for bit; and no payload,
        /// cut anywhere or with any byte changed, makes `expand` panic.
        #[test]
        fn any_record_round_trips_and_no_payload_panics(
            (u, v, r, cap) in (1usize..5, 1usize..5, 1usize..4, 1usize..7),
            steps_seed in 0usize..100,
            seed: u64,
            cut in 0usize..4096,
            flip in 0usize..4096,
        ) {
            use rand::{Rng, SeedableRng};
            let shape = RecordShape { steps_cap: cap, rollouts: r, n_uavs: u, n_targets: v };
            let steps = steps_seed % (cap + 1);
            let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
            let mut buf = RecordBuf::new(shape);
            let mut w = buf.writer();
            for t in 0..steps {
                let before: Vec<f32> = if t == 0 { Vec::new() } else { w.features_mut(t - 1).to_vec() };
                for (i, x) in w.features_mut(t).iter_mut().enumerate() {
                    *x = if t > 0 && rng.random_bool(0.8) { before[i] } else { rng.random() };
                }
                for m in w.mask_mut(t) {
                    *m = rng.random_bool(0.5) as u8;
                }
                let (a, rw, l) = w.step_mut(t);
                a.iter_mut().for_each(|x| *x = rng.random_range(-1..(u * v) as i32));
                rw.iter_mut().for_each(|x| *x = rng.random());
                l.iter_mut().for_each(|x| *x = -rng.random::<f32>());
            }
            w.effectiveness_mut().iter_mut().for_each(|x| *x = rng.random());
            buf.steps = steps;
            let payload = compact(&buf.record());
            let mut words = vec![0; shape.words()];
            expand(shape, steps, &payload, &mut words).unwrap();
            same_reads(&buf.record(), &Record::new(shape, steps, &words));
            let cut = &payload[..cut % (payload.len() + 1)];
            let _ = expand(shape, steps, cut, &mut words);
            let mut flipped = payload.clone();
            if !flipped.is_empty() {
                let at = flip % flipped.len();
                flipped[at] ^= 1 << (flip % 8);
                let _ = expand(shape, steps, &flipped, &mut words);
            }
        }
    }
}
