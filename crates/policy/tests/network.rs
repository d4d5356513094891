//! The network's contract: shapes at any scale, masking, permutation equivariance, the
//! direction of the REINFORCE gradient, checkpoint round trips, and feasible decoding.

use tch::nn::OptimizerConfig;
use tch::{Device, Kind, Tensor, nn};
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{Env, FEATURES, FeatureScale};
use uav_model::{Scenario, check, effectiveness};
use uav_policy::calibrate::{Calibration, calibrate};
use uav_policy::network::Norm;
use uav_policy::policy::{probabilities, state_tensors};
use uav_policy::{Decoding, NetworkConfig, Policy, Precision, decode, decode_batch, native_bf16};

fn small() -> NetworkConfig {
    NetworkConfig {
        hidden: 32,
        stacks: 2,
        heads: 4,
        ff: 64,
    }
}

fn random_state(b: i64, u: i64, v: i64) -> (Tensor, Tensor) {
    tch::manual_seed(7);
    let x = Tensor::rand([b, u, v, FEATURES as i64], (Kind::Float, Device::Cpu));
    let mask = Tensor::ones([b, u * v], (Kind::Bool, Device::Cpu));
    (x, mask)
}

#[test]
fn shapes_at_several_scales() {
    let p = Policy::new(small(), Device::Cpu);
    for (b, u, v) in [(1, 1, 1), (2, 10, 3), (3, 7, 6), (2, 50, 10)] {
        let (x, mask) = random_state(b, u, v);
        assert_eq!(p.net.log_probs(&x, &mask, true).size(), [b, u * v]);
        assert_eq!(p.net.log_probs(&x, &mask, false).size(), [b, u * v]);
        assert_eq!(p.critic.value(&x, false).size(), [b]);
    }
}

#[test]
fn masked_pairs_get_probability_zero() {
    for precision in [Precision::F32, Precision::Bf16] {
        masked_pairs_get_probability_zero_in(precision);
    }
}

fn masked_pairs_get_probability_zero_in(precision: Precision) {
    let mut p = Policy::new(small(), Device::Cpu);
    p.set_precision(precision).unwrap();
    let s = generate(&GeneratorConfig::paper(10, 6), 3);
    let mut env = Env::new(&s);
    uav_solvers::greedy_episode(&mut env);
    env.reset();
    // Part-way through an episode many pairs are masked.
    for _ in 0..8 {
        let nv = s.n_targets();
        let k = env.mask().iter().position(|&f| f).unwrap();
        env.step(uav_model::sim::Pair {
            uav: k / nv,
            target: k % nv,
        })
        .unwrap();
    }
    let (x, mask) = state_tensors(&env, &FeatureScale::of(&s), &mut Vec::new(), Device::Cpu);
    let probs = Vec::<f32>::try_from(probabilities(&p, &x, &mask).view([-1])).unwrap();
    for (pr, &feasible) in probs.iter().zip(env.mask()) {
        if !feasible {
            assert_eq!(*pr, 0.0);
        }
    }
    assert!((probs.iter().sum::<f32>() - 1.0).abs() < 1e-5);
}

#[test]
fn masked_pairs_keep_probability_zero_in_bf16_training() {
    // The learning pass's bfloat16 copy, batch norm in training mode, with gradient.
    let p = Policy::seeded(small(), Device::Cpu, 2);
    let copy = uav_policy::bf16::Bf16Copy::new(&p);
    let (x, _) = random_state(6, 10, 6);
    let mask = Tensor::rand([6, 60], (Kind::Float, Device::Cpu)).gt(0.6);
    let lp = copy.net.log_probs(&x.to_kind(Kind::BFloat16), &mask, true);
    assert_eq!(lp.kind(), Kind::Float, "log-probabilities come out in f32");
    let probs = Vec::<f32>::try_from(lp.exp().view([-1])).unwrap();
    let feasible = Vec::<bool>::try_from(mask.view([-1])).unwrap();
    for (pr, &f) in probs.iter().zip(&feasible) {
        if !f {
            assert_eq!(*pr, 0.0, "a masked pair has probability exactly 0");
        }
    }
    // Gradients flow to the copy's bfloat16 weights and come back finite, in f32.
    let picked = lp.masked_fill(&mask.logical_not(), 0.0).sum(Kind::Float);
    picked.backward();
    let [grads, _] = copy.gradients();
    assert!(!grads.is_empty());
    for (name, g) in &grads {
        assert_eq!(g.kind(), Kind::Float, "{name}");
        assert!(g.isfinite().all().int64_value(&[]) == 1, "{name}");
    }
}

#[test]
fn bf16_inference_stays_close_to_f32() {
    let mut p = Policy::seeded(NetworkConfig::default(), Device::Cpu, 3);
    let (x, mask) = random_state(2, 50, 10);
    let full = probabilities(&p, &x, &mask);
    p.set_precision(Precision::Bf16).unwrap();
    let half = probabilities(&p, &x, &mask);
    assert_eq!(half.kind(), Kind::Float);
    let diff = f64::try_from((&full - &half).abs().max()).unwrap();
    assert!(diff < 0.01, "max probability difference {diff}");
    // Auto keeps f32 on a small state and takes bf16 on a large one where the CPU computes
    // bf16 natively, f32 where it would only emulate it.
    p.set_precision(Precision::Auto).unwrap();
    let (small_x, small_mask) = random_state(1, 10, 3);
    assert!(
        probabilities(&p, &small_x, &small_mask)
            .equal(&tch::no_grad(|| p.net.log_probs(&small_x, &small_mask, false)).exp())
    );
    let expected = if native_bf16(Device::Cpu) {
        &half
    } else {
        &full
    };
    assert!(probabilities(&p, &x, &mask).equal(expected));
}

#[test]
fn permuting_uavs_or_targets_permutes_the_logits() {
    let p = Policy::new(small(), Device::Cpu);
    let (u, v) = (6, 4);
    let (x, mask) = random_state(1, u, v);
    let base = p.net.logits(&x, &mask, false).view([u, v]);
    let uav_perm = Tensor::from_slice(&[3i64, 0, 5, 1, 4, 2]);
    let target_perm = Tensor::from_slice(&[2i64, 3, 1, 0]);
    let permuted = x.index_select(1, &uav_perm).index_select(2, &target_perm);
    let out = p.net.logits(&permuted, &mask, false).view([u, v]);
    let expected = base
        .index_select(0, &uav_perm)
        .index_select(1, &target_perm);
    let diff = f64::try_from((out - expected).abs().max()).unwrap();
    assert!(diff < 1e-4, "max difference {diff}");
    // The critic is invariant.
    let (a, b) = (p.critic.value(&x, false), p.critic.value(&permuted, false));
    assert!(f64::try_from((a - b).abs().max()).unwrap() < 1e-4);
}

#[test]
fn reinforce_gradient_raises_the_log_probability_of_a_rewarded_action() {
    let p = Policy::new(small(), Device::Cpu);
    let mut opt = nn::Sgd::default().build(&p.policy_vs, 1e-2).unwrap();
    let (x, mask) = random_state(1, 5, 3);
    let action = 7i64;
    let before = f64::try_from(p.net.log_probs(&x, &mask, false).get(0).get(action)).unwrap();
    // REINFORCE: loss = -gamma^t * delta * log pi(a | s) with a positive advantage.
    let loss = -(p.net.log_probs(&x, &mask, false).get(0).get(action) * 2.5);
    opt.backward_step(&loss);
    let after = f64::try_from(p.net.log_probs(&x, &mask, false).get(0).get(action)).unwrap();
    assert!(after > before, "{before} -> {after}");
}

#[test]
fn checkpoint_round_trip_gives_identical_logits() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("policy.safetensors");
    let p = Policy::new(small(), Device::Cpu);
    // Move the batch-norm statistics away from their start so they are tested too.
    let (x, mask) = random_state(4, 6, 3);
    let _ = p.net.log_probs(&x, &mask, true);
    p.save(&path).unwrap();
    let q = Policy::load(&path, Device::Cpu).unwrap();
    assert_eq!(q.config, p.config);
    let (a, b) = (
        p.net.logits(&x, &mask, false),
        q.net.logits(&x, &mask, false),
    );
    assert!(a.equal(&b));
    assert!(p.critic.value(&x, false).equal(&q.critic.value(&x, false)));
    // Something that is not a checkpoint is refused with the path in the message.
    let bogus = dir.path().join("bogus.safetensors");
    Tensor::write_safetensors(
        &[("x", Tensor::zeros([2], (Kind::Float, Device::Cpu)))],
        &bogus,
    )
    .unwrap();
    let e = Policy::load(&bogus, Device::Cpu).err().unwrap().to_string();
    assert!(
        e.contains("bogus.safetensors") && e.contains("config"),
        "{e}"
    );
}

#[test]
fn a_scale_s_own_statistics_normalize_its_states_and_travel_with_the_checkpoint() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("calibrated.safetensors");
    let mut p = Policy::seeded(small(), Device::Cpu, 5);
    let calibration = Calibration {
        instances: 2,
        rollouts: 2,
        ..Calibration::default()
    };
    let stats = calibrate(&p, (6, 3), &calibration);
    p.scale_statistics.insert((6, 3), stats);
    let (x, mask) = random_state(2, 6, 3);
    let (y, mask_y) = random_state(2, 5, 3);
    // At 6x3 inference uses that scale's statistics, at 5x3 the running ones.
    let calibrated = p.infer_log_probs(&x, &mask);
    let given = p
        .net
        .log_probs_norm(&x, &mask, Norm::Given(&p.scale_statistics[&(6, 3)]));
    assert!(calibrated.equal(&given));
    assert!(!calibrated.allclose(&p.net.log_probs(&x, &mask, false), 1e-4, 1e-4, false));
    assert!(
        p.infer_log_probs(&y, &mask_y)
            .equal(&p.net.log_probs(&y, &mask_y, false))
    );
    // The checkpoint and a decoding copy keep them; decoding differs from the uncalibrated
    // policy's only through them.
    p.save(&path).unwrap();
    let q = Policy::load(&path, Device::Cpu).unwrap();
    assert_eq!(q.scale_statistics.keys().collect::<Vec<_>>(), vec![&(6, 3)]);
    assert!(q.infer_log_probs(&x, &mask).equal(&calibrated));
    let copy = p.decoding_copy().unwrap();
    assert!(copy.infer_log_probs(&x, &mask).equal(&calibrated));
    let s = generate(&GeneratorConfig::paper(6, 3), 11);
    let mut plain = Policy::load(&path, Device::Cpu).unwrap();
    plain.scale_statistics.clear();
    for policy in [&q, &plain] {
        let solution = decode(policy, &s, Decoding::Sample(4), 3);
        check(&s, &solution).unwrap();
    }
    // Training from it starts from the weights alone.
    let config = uav_policy::TrainConfig {
        init_from: Some(path.clone()),
        ..uav_policy::TrainConfig::default()
    };
    let (trained, _) = uav_policy::TrainState::start(&config, small(), Device::Cpu, None).unwrap();
    assert!(trained.scale_statistics.is_empty());
    assert!(
        trained
            .infer_log_probs(&x, &mask)
            .equal(&plain.infer_log_probs(&x, &mask))
    );
}

fn instances() -> Vec<Scenario> {
    [(10, 3), (20, 6), (7, 10)]
        .iter()
        .enumerate()
        .map(|(k, &(m, n))| generate(&GeneratorConfig::paper(m, n), k as u64))
        .collect()
}

#[test]
fn decoders_never_pick_an_infeasible_pair() {
    let mut p = Policy::new(small(), Device::Cpu);
    for (s, precision) in
        instances()
            .into_iter()
            .zip([Precision::F32, Precision::Bf16, Precision::Auto])
    {
        p.set_precision(precision).unwrap();
        for decoding in [
            Decoding::Greedy,
            Decoding::Sample(4),
            Decoding::MultiStart(5),
            Decoding::Augment(8),
        ] {
            let sol = decode(&p, &s, decoding, 1);
            assert!(check(&s, &sol).is_ok());
            // Rollouts run to the end: no feasible pair is left.
            let mut env = Env::new(&s);
            for (uav, plan) in sol.plans.iter().enumerate() {
                for &target in plan {
                    env.step(uav_model::sim::Pair { uav, target }).unwrap();
                }
            }
            assert!(env.is_done());
        }
        assert_eq!(
            decode(&p, &s, Decoding::Sample(3), 9),
            decode(&p, &s, Decoding::Sample(3), 9)
        );
    }
}

/// Eight instances of three sizes, mixed in order.
fn mixed() -> Vec<Scenario> {
    [
        (10, 3),
        (20, 6),
        (10, 3),
        (5, 10),
        (20, 6),
        (10, 3),
        (5, 10),
        (10, 3),
    ]
    .iter()
    .enumerate()
    .map(|(k, &(m, n))| generate(&GeneratorConfig::paper(m, n), 100 + k as u64))
    .collect()
}

#[test]
fn batched_decoding_gives_the_plans_of_single_decoding() {
    let mut p = Policy::seeded(small(), Device::Cpu, 3);
    let scenarios = mixed();
    let refs: Vec<&Scenario> = scenarios.iter().collect();
    let seeds: Vec<u64> = (0..scenarios.len() as u64).map(|k| 7 * k + 1).collect();
    for precision in [Precision::F32, Precision::Auto] {
        p.set_precision(precision).unwrap();
        for decoding in [
            Decoding::Greedy,
            Decoding::Sample(4),
            Decoding::MultiStart(3),
            Decoding::Augment(5),
        ] {
            let batched = decode_batch(&p, &refs, decoding, &seeds);
            for ((s, &seed), plan) in scenarios.iter().zip(&seeds).zip(&batched) {
                assert!(check(s, plan).is_ok(), "{precision:?} {decoding:?}");
                assert_eq!(
                    plan,
                    &decode(&p, s, decoding, seed),
                    "{precision:?} {decoding:?} on {}x{}",
                    s.n_uavs(),
                    s.n_targets()
                );
            }
        }
    }
}

#[test]
fn multi_start_rollouts_start_from_distinct_feasible_pairs() {
    use uav_policy::decode::first_pairs;
    let mut p = Policy::seeded(small(), Device::Cpu, 5);
    p.set_precision(Precision::F32).unwrap();
    let scenarios = instances();
    for k in [1, 4, 1000] {
        for s in &scenarios {
            let firsts = first_pairs(&p, &[s], k).pop().unwrap();
            let env = Env::new(s);
            let feasible = env.n_feasible();
            assert_eq!(firsts.len(), k.min(feasible));
            let distinct: std::collections::HashSet<_> =
                firsts.iter().map(|q| (q.uav, q.target)).collect();
            assert_eq!(distinct.len(), firsts.len(), "distinct first pairs");
            let mask = env.mask();
            assert!(
                firsts
                    .iter()
                    .all(|q| mask[q.uav * s.n_targets() + q.target]),
                "feasible first pairs"
            );
        }
    }
    // The first start is greedy's own first pair, so K starts never do worse than greedy.
    for s in &scenarios {
        let greedy = effectiveness(s, &decode(&p, s, Decoding::Greedy, 0));
        let multi = effectiveness(s, &decode(&p, s, Decoding::MultiStart(8), 0));
        assert!(multi >= greedy - 1e-9, "{multi} < {greedy}");
    }
}

/// The rollouts `+polish` starts from: distinct, feasible, best first, the first being the
/// decoder's own solution; and `rl-sample-K+polish` is never below its best rollout polished.
#[test]
fn polish_starts_from_every_distinct_rollout_best_first() {
    use uav_policy::decode_candidates_batch;
    use uav_solvers::{polish, polish_starts};
    let mut p = Policy::seeded(small(), Device::Cpu, 3);
    p.set_precision(Precision::F32).unwrap();
    let scenarios = mixed();
    let refs: Vec<&Scenario> = scenarios.iter().collect();
    let seeds: Vec<u64> = (0..scenarios.len() as u64).map(|k| 3 * k + 2).collect();
    let budget = std::time::Duration::from_secs(3600);
    for decoding in [
        Decoding::Greedy,
        Decoding::Sample(6),
        Decoding::MultiStart(4),
        Decoding::Augment(8),
    ] {
        let best = decode_batch(&p, &refs, decoding, &seeds);
        let candidates = decode_candidates_batch(&p, &refs, decoding, &seeds);
        for ((s, best), starts) in scenarios.iter().zip(&best).zip(&candidates) {
            assert_eq!(&starts[0], best, "{decoding:?}");
            assert!(starts.len() <= decoding.rollouts());
            if decoding == Decoding::Greedy {
                assert_eq!(starts.len(), 1);
            }
            for (k, start) in starts.iter().enumerate() {
                assert!(check(s, start).is_ok());
                assert!(!starts[..k].contains(start), "distinct");
                assert!(k == 0 || effectiveness(s, start) <= effectiveness(s, &starts[k - 1]));
            }
            let all = effectiveness(s, &polish_starts(s, starts, budget));
            assert!(all >= effectiveness(s, &polish(s, best, budget)));
        }
    }
}

/// Augmentation's first view is the plane as it is, so its rollouts include rl-greedy's
/// plan; the other views give other plans where the policy's choices depend on the
/// orientation (an untrained policy's do).
#[test]
fn augmented_decoding_includes_the_greedy_plan_and_others() {
    use uav_policy::decode_candidates_batch;
    let mut p = Policy::seeded(small(), Device::Cpu, 5);
    p.set_precision(Precision::F32).unwrap();
    let mut other_plans = 0;
    for s in &instances() {
        let greedy = decode(&p, s, Decoding::Greedy, 0);
        let views = decode_candidates_batch(&p, &[s], Decoding::Augment(8), &[0])
            .pop()
            .unwrap();
        assert!(views.contains(&greedy));
        assert!(views.len() <= 8);
        other_plans += views.len() - 1;
        let augmented = effectiveness(s, &decode(&p, s, Decoding::Augment(8), 0));
        assert!(augmented >= effectiveness(s, &greedy) - 1e-9);
    }
    assert!(other_plans > 0, "the views gave no other plan");
}
