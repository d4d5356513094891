//! The compact form of a record (`uav_model::sim::compact`): every value a learner reads
//! comes back bit for bit, and words it could not have written are refused.

use proptest::prelude::*;
use rand::{Rng, SeedableRng};
use uav_model::generator::GeneratorConfig;
use uav_model::sim::{FEATURES, Record, RecordBuf, RecordShape, compact};

fn halves(words: &[u64]) -> &[u32] {
    bytemuck::cast_slice(words)
}

/// A record of random values whose features change in a fifth of their words a step.
fn played(shape: RecordShape, steps: usize, seed: u64) -> RecordBuf {
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(seed);
    let mut buf = RecordBuf::new(shape);
    let mut w = buf.writer();
    for t in 0..steps {
        let before: Vec<f32> = if t == 0 {
            Vec::new()
        } else {
            w.features_mut(t - 1).to_vec()
        };
        for (i, x) in w.features_mut(t).iter_mut().enumerate() {
            *x = if t > 0 && rng.random_bool(0.8) {
                before[i]
            } else {
                rng.random()
            };
        }
        for m in w.mask_mut(t) {
            *m = rng.random_bool(0.5) as u8;
        }
        // Each rollout acts on a pair its mask allows, or is over (-1).
        let masks = w.mask_mut(t).to_vec();
        let (a, r, l) = w.step_mut(t);
        for (x, mask) in a.iter_mut().zip(masks.chunks(shape.pairs())) {
            let allowed: Vec<usize> = (0..mask.len()).filter(|&k| mask[k] == 1).collect();
            *x = if allowed.is_empty() || rng.random_bool(0.2) {
                -1
            } else {
                allowed[rng.random_range(0..allowed.len())] as i32
            };
        }
        r.iter_mut().for_each(|x| *x = rng.random());
        l.iter_mut().for_each(|x| *x = -rng.random::<f32>());
    }
    w.effectiveness_mut()
        .iter_mut()
        .for_each(|x| *x = rng.random());
    buf.steps = steps;
    buf
}

/// Every step's state, flat, as a record's readers give it.
fn states(r: &Record<'_>) -> (Vec<u32>, Vec<u8>) {
    let (mut f, mut m) = (Vec::new(), Vec::new());
    r.states(|_, x, y| {
        f.extend(x.iter().map(|v| v.to_bits()));
        m.extend_from_slice(y);
    });
    (f, m)
}

fn same_reads(a: &Record<'_>, b: &Record<'_>) {
    let bits = |x: &[f32]| x.iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    assert_eq!(states(a), states(b));
    assert_eq!(a.actions(), b.actions());
    assert_eq!(bits(a.rewards()), bits(b.rewards()));
    assert_eq!(bits(a.log_probs()), bits(b.log_probs()));
    assert_eq!(a.effectiveness(), b.effectiveness());
}

#[test]
fn a_compact_record_reads_as_the_whole_one_and_is_smaller() {
    let shape = RecordShape {
        steps_cap: 9,
        rollouts: 3,
        n_uavs: 5,
        n_targets: 3,
    };
    for steps in [0, 1, 2, 6, 9] {
        let buf = played(shape, steps, steps as u64);
        let words = buf.record().compact();
        let back = Record::from_compact(shape, steps, &words).unwrap();
        same_reads(&buf.record(), &back);
        assert_eq!(back.features(), None);
        assert!(words.len() < shape.words(), "{steps} steps");
    }
}

#[test]
fn a_record_whose_every_feature_changes_every_step_takes_the_most_words() {
    let shape = RecordShape {
        steps_cap: 4,
        rollouts: 2,
        n_uavs: 3,
        n_targets: 2,
    };
    let mut buf = RecordBuf::new(shape);
    let mut w = buf.writer();
    // Random bits: every word of the residual the compact form keeps (a pair's UAV's and
    // target's own features XORed with their first pair's) differs from the step before's,
    // and rollout 1's from rollout 0's.
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for t in 0..4 {
        for x in w.features_mut(t).iter_mut() {
            *x = f32::from_bits(rng.random());
        }
        let (a, _, _) = w.step_mut(t);
        a.iter_mut().for_each(|x| *x = -1);
    }
    buf.steps = 4;
    let words = buf.record().compact();
    assert_eq!(words.len(), compact::max_words(shape, 4));
    assert!(Record::from_compact(shape, 4, &words).is_ok());
    // With no step played, only the rollouts' E.
    let empty = RecordBuf::new(shape).record().compact();
    assert_eq!(compact::max_words(shape, 0), empty.len());
}

#[test]
fn words_that_compact_could_not_have_written_are_refused() {
    let shape = RecordShape {
        steps_cap: 4,
        rollouts: 2,
        n_uavs: 3,
        n_targets: 2,
    };
    let words = played(shape, 3, 1).record().compact();
    // The layout: E (2 R), three [steps, R] rows, a mask word a step, rollout 0's step-0
    // features, step 0's changes from them (count, indices, values), then step 1's count.
    let (r, steps, block) = (2, 3, 3 * 2 * FEATURES);
    let features = r * block;
    let at0 = 2 * r + 3 * steps * r + steps + block;
    let k0 = halves(&words)[at0] as usize;
    assert_eq!(k0, block, "rollout 1 starts from other (random) features");
    let at = at0 + 1 + 2 * k0;
    let set = |i: usize, v: u32| {
        let mut h = halves(&words).to_vec();
        h[i] = v;
        bytemuck::cast_slice::<u32, u64>(&h).to_vec()
    };
    let k = halves(&words)[at];
    assert!(k >= 2, "step 1 changes at least two words");
    let first = halves(&words)[at + 1];
    for bad in [
        // Step 0 changing a word of rollout 0, which it holds whole.
        set(at0 + 1, block as u32 - 1),
        words[..words.len() - 1].to_vec(),
        [words.clone(), vec![0]].concat(),
        set(at, 1000),
        set(at + 1, halves(&words)[at + 2]),
        set(at + k as usize, features as u32),
        set(at + 2, first),
    ] {
        assert!(Record::from_compact(shape, 3, &bad).is_err());
    }
    for steps in [2, 4] {
        assert!(Record::from_compact(shape, steps, &words).is_err());
    }
    // An action outside the pairs, or on a pair its step's mask forbids.
    let (masks, pairs) = (2 * r + 3 * steps * r, 3 * 2);
    let forbidden = (0..pairs).find(|&k| halves(&words)[masks] >> k & 1 == 0);
    let mut bad_actions = vec![set(2 * r, pairs as u32), set(2 * r, u32::MAX - 1)];
    if let Some(k) = forbidden {
        bad_actions.push(set(2 * r, k as u32));
    }
    for bad in bad_actions {
        assert!(Record::from_compact(shape, 3, &bad).is_err());
    }
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    /// Any record, however its steps change, reads back bit for bit from its compact
    /// form; and words cut anywhere or with any bit flipped are refused or read
    /// without a panic.
    #[test]
    fn any_record_round_trips_and_no_words_panic(
        (u, v, r, cap) in (1usize..5, 1usize..5, 1usize..4, 1usize..7),
        steps_seed in 0usize..100,
        seed: u64,
        cut in 0usize..4096,
        flip in 0usize..65536,
    ) {
        let shape = RecordShape { steps_cap: cap, rollouts: r, n_uavs: u, n_targets: v };
        let steps = steps_seed % (cap + 1);
        let buf = played(shape, steps, seed);
        let words = buf.record().compact();
        prop_assert!(words.len() <= compact::max_words(shape, steps));
        same_reads(&buf.record(), &Record::from_compact(shape, steps, &words).unwrap());
        // Words accepted once read the same through the view that does not check again.
        same_reads(&buf.record(), &Record::from_checked_compact(shape, steps, &words));
        let cut = &words[..cut % (words.len() + 1)];
        if let Ok(rec) = Record::from_compact(shape, steps, cut) {
            states(&rec);
        }
        let mut flipped = words.clone();
        if !flipped.is_empty() {
            let at = (flip / 64) % flipped.len();
            flipped[at] ^= 1 << (flip % 64);
            if let Ok(rec) = Record::from_compact(shape, steps, &flipped) {
                states(&rec);
            }
        }
    }
}

#[test]
fn a_simulated_episode_crosses_as_its_residual_and_reads_back_exactly() {
    let scenario = uav_model::generator::generate(&GeneratorConfig::paper(6, 3), 11);
    let buf = RecordBuf::played_at_random(&scenario, 3, 11);
    let (shape, steps) = (buf.shape, buf.steps);
    assert!(steps >= 2, "{steps} steps");
    let words = buf.record().compact();
    same_reads(
        &buf.record(),
        &Record::from_compact(shape, steps, &words).unwrap(),
    );
    same_reads(
        &buf.record(),
        &Record::from_checked_compact(shape, steps, &words),
    );
    // The rollouts start from the same state: step 0 is rollout 0's block and no change.
    let (r, block) = (shape.rollouts, shape.pairs() * FEATURES);
    let at0 = 2 * r + 3 * steps * r + steps * (r * shape.pairs()).div_ceil(32) + block;
    assert_eq!(halves(&words)[at0], 0);
    // A UAV's move changes its own features in each of its pairs, but its residual in one.
    let mut feats = Vec::new();
    buf.record().states(|t, f, _| {
        if t < 2 {
            feats.push(f.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        }
    });
    let changed = feats[0]
        .iter()
        .zip(&feats[1])
        .filter(|(a, b)| a != b)
        .count();
    let k1 = halves(&words)[at0 + 1] as usize;
    assert!(
        k1 < changed,
        "{k1} residual words against {changed} feature words"
    );
}
