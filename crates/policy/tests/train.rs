//! Algorithm 1: reproducible curves, and the critic and shared baselines run.

use std::sync::atomic::AtomicBool;

use tch::Device;
use uav_model::Scenario;
use uav_model::sim::{Env, Pair, Record};
use uav_plan::{CURVE_HEADER, Keep, LrSchedule};
use uav_policy::Baseline;
use uav_policy::train::{PlayHere, Validation, best_beside, train_checkpointed};
use uav_policy::{NetworkConfig, Policy, TrainConfig, TrainPrecision, TrainState, train};

static GO_ON: AtomicBool = AtomicBool::new(false);

/// The environment after the steps of `rec` (one rollout) on `s`.
fn replayed<'a>(s: &'a Scenario, rec: &Record) -> Env<'a> {
    let v = s.n_targets() as i32;
    let mut env = Env::new(s);
    for &a in rec.actions() {
        let (uav, target) = ((a / v) as usize, (a % v) as usize);
        env.step(Pair { uav, target }).unwrap();
    }
    env
}

fn tiny() -> NetworkConfig {
    NetworkConfig {
        hidden: 16,
        stacks: 1,
        heads: 2,
        ff: 32,
    }
}

fn run(config: &TrainConfig) -> (String, Vec<uav_policy::CurvePoint>) {
    tch::set_num_threads(1);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, config.seed);
    let mut curve = Vec::new();
    let mut state = TrainState::new(&policy, config);
    let rows = train(&mut policy, config, &mut state, &mut curve, &GO_ON).unwrap();
    (String::from_utf8(curve).unwrap(), rows)
}

#[test]
fn same_seed_same_curve_on_one_thread() {
    for baseline in [Baseline::None, Baseline::Critic, Baseline::Shared] {
        let config = TrainConfig {
            episodes: 8,
            episodes_per_update: 4,
            samples_per_instance: 2,
            lr_policy: 1e-3,
            lr_critic: 1e-3,
            baseline,
            validation_instances: 2,
            validate_every: 4,
            seed: 3,
            ..TrainConfig::default()
        };
        let (a, rows) = run(&config);
        let (b, _) = run(&config);
        assert_eq!(a, b, "{baseline:?}");
        assert_eq!(rows.len(), 8);
        assert!(
            rows.iter()
                .all(|r| r.sampled_effectiveness > 0.0 && r.loss.is_finite())
        );
        assert_eq!(
            rows.iter()
                .filter(|r| r.validation_greedy.is_some())
                .count(),
            2
        );
        if baseline == Baseline::Critic {
            assert!(rows.iter().all(|r| r.critic_loss > 0.0));
        }
        let (c, _) = run(&TrainConfig {
            seed: 4,
            ..config.clone()
        });
        assert_ne!(a, c, "another seed, another curve");
    }
    assert_eq!(CURVE_HEADER.split(',').count(), 8);
}

#[test]
fn bf16_learning_is_reproducible_and_keeps_f32_master_weights() {
    let config = TrainConfig {
        episodes: 8,
        episodes_per_update: 4,
        samples_per_instance: 2,
        lr_policy: 1e-3,
        lr_critic: 1e-3,
        baseline: Baseline::Critic,
        validation_instances: 2,
        validate_every: 4,
        seed: 3,
        precision: TrainPrecision::Bf16,
        play_chunk: 1,
        ..TrainConfig::default()
    };
    let (a, rows) = run(&config);
    let (b, _) = run(&config);
    assert_eq!(a, b, "same configuration, same curve");
    assert!(
        rows.iter()
            .all(|r| r.loss.is_finite() && r.critic_loss > 0.0)
    );
    let (f32_curve, _) = run(&TrainConfig {
        precision: TrainPrecision::F32,
        ..config.clone()
    });
    assert_ne!(a, f32_curve, "bf16 computes differently");
    // The master weights stay f32 and move.
    tch::set_num_threads(1);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 3);
    let before = policy.flat_weights();
    let mut state = TrainState::new(&policy, &config);
    train(&mut policy, &config, &mut state, &mut Vec::new(), &GO_ON).unwrap();
    for (name, t) in policy.policy_vs.variables() {
        assert_eq!(t.kind(), tch::Kind::Float, "{name}");
    }
    assert_ne!(policy.flat_weights(), before);
}

#[test]
fn the_chunk_size_changes_the_batches_not_the_draws() {
    // Chunks of 1 and of 4 tasks: the same instances and random streams, played in
    // batches of different sizes. The probabilities may differ in their last bits, which
    // moves a draw only when it falls within about 1e-7 of a boundary: the episodes agree.
    let config = TrainConfig {
        episodes: 8,
        episodes_per_update: 8,
        samples_per_instance: 2,
        baseline: Baseline::Shared,
        validate_every: 0,
        play_chunk: 1,
        ..TrainConfig::default()
    };
    let (one, _) = run(&config);
    let (four, _) = run(&TrainConfig {
        play_chunk: 4,
        ..config.clone()
    });
    let effectiveness = |curve: &str| -> Vec<f64> {
        curve
            .lines()
            .map(|l| l.split(',').nth(2).unwrap().parse().unwrap())
            .collect()
    };
    let (a, b) = (effectiveness(&one), effectiveness(&four));
    assert_eq!(a.len(), 8);
    assert_eq!(a, b);
}

#[test]
fn a_resumed_run_continues_exactly() {
    for lr_schedule in [LrSchedule::Constant, LrSchedule::Cosine { episodes: 8 }] {
        a_resumed_run_continues_exactly_with(lr_schedule);
    }
}

fn a_resumed_run_continues_exactly_with(lr_schedule: LrSchedule) {
    let config = TrainConfig {
        lr_schedule,
        episodes: 8,
        episodes_per_update: 2,
        lr_policy: 1e-3,
        lr_critic: 1e-3,
        baseline: Baseline::Critic,
        validation_instances: 2,
        validate_every: 4,
        seed: 5,
        ..TrainConfig::default()
    };
    let (whole, _) = run(&config);
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("half.safetensors");
    let half = TrainConfig {
        episodes: 4,
        ..config.clone()
    };
    let (first, _) = run_saving(&half, &path);
    let mut policy = Policy::load(&path, Device::Cpu).unwrap();
    let mut state = TrainState::resume(&policy, &half, &path).unwrap();
    assert_eq!(state.episode, 4);
    let mut second = Vec::new();
    train(&mut policy, &half, &mut state, &mut second, &GO_ON).unwrap();
    assert_eq!(
        whole,
        first + &String::from_utf8(second).unwrap(),
        "{lr_schedule:?}"
    );
    // A checkpoint saved for inference only has no state to resume.
    policy.save(&path).unwrap();
    let e = TrainState::resume(&policy, &half, &path).err().unwrap();
    assert!(e.to_string().contains("train.episode"), "{e}");
}

#[test]
fn the_cosine_schedule_takes_the_full_step_first_and_smaller_ones_after() {
    let constant = TrainConfig {
        episodes: 8,
        episodes_per_update: 2,
        lr_policy: 3e-3,
        validate_every: 0,
        seed: 2,
        ..TrainConfig::default()
    };
    let cosine = TrainConfig {
        lr_schedule: LrSchedule::Cosine { episodes: 8 },
        ..constant.clone()
    };
    let (a, rows_a) = run(&constant);
    let (b, rows_b) = run(&cosine);
    // The first two updates play from the same weights (the first step is the full one);
    // from the third on, the second's smaller step shows.
    let lines = |c: &str| c.lines().map(String::from).collect::<Vec<_>>();
    assert_eq!(lines(&a)[..4], lines(&b)[..4]);
    assert!((4..8).all(|e| rows_a[e] != rows_b[e]));
    // The last update (from episode 6) ran at (1 + cos(3 pi / 4)) / 2 of the rate.
    tch::set_num_threads(1);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 2);
    let mut state = TrainState::new(&policy, &cosine);
    train(&mut policy, &cosine, &mut state, &mut Vec::new(), &GO_ON).unwrap();
    let last = 0.5 * (1.0 + (3.0 * std::f64::consts::PI / 4.0).cos());
    assert!((state.opt_policy.lr - 3e-3 * last).abs() < 1e-15);
}

#[test]
fn stop_flag_ends_training_between_updates() {
    let config = TrainConfig {
        episodes: 100,
        episodes_per_update: 2,
        validate_every: 0,
        ..TrainConfig::default()
    };
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 0);
    let mut state = TrainState::new(&policy, &config);
    let stop = AtomicBool::new(true);
    let rows = train(&mut policy, &config, &mut state, &mut Vec::new(), &stop).unwrap();
    assert!(rows.is_empty() && state.episode == 0);
}

fn run_saving(config: &TrainConfig, path: &std::path::Path) -> (String, ()) {
    tch::set_num_threads(1);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, config.seed);
    let mut state = TrainState::new(&policy, config);
    let mut curve = Vec::new();
    train(&mut policy, config, &mut state, &mut curve, &GO_ON).unwrap();
    state.save(&policy, path).unwrap();
    (String::from_utf8(curve).unwrap(), ())
}

#[test]
fn one_update_learns_from_records_of_two_scales() {
    use uav_policy::rollout::play_chunk;
    let config = TrainConfig {
        episodes_per_update: 4,
        samples_per_instance: 2,
        scales: vec![(10, 3), (5, 6)],
        baseline: Baseline::Shared,
        lr_policy: 1e-2,
        ..TrainConfig::default()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 1);
    // One chunk of two tasks of different sizes, played together.
    let records = play_chunk(&policy, &config, 0..2);
    let scales: Vec<_> = records
        .iter()
        .map(|r| (r.shape.n_uavs, r.shape.n_targets))
        .collect();
    assert_eq!(scales, vec![(10, 3), (5, 6)]);
    let before = policy.flat_weights();
    let mut state = TrainState::new(&policy, &config);
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    let stats = uav_policy::learn::update(&policy, &config, &mut state, &views);
    assert_eq!(stats.returns.len(), 4);
    assert_eq!(stats.scales, vec![(10, 3), (10, 3), (5, 6), (5, 6)]);
    assert!(stats.loss.is_finite() && stats.entropy > 0.0);
    assert!(stats.behaviour_gap.is_finite());
    assert_ne!(
        policy.flat_weights(),
        before,
        "the update moved the weights"
    );
    // Flat weights load back into a fresh policy of the same sizes.
    let mut other = Policy::new(tiny(), Device::Cpu);
    other.load_flat_weights(&policy.flat_weights()).unwrap();
    assert_eq!(other.flat_weights(), policy.flat_weights());
    assert!(other.load_flat_weights(&[0.0; 3]).is_err());
}

#[test]
fn learning_from_a_share_of_the_steps_is_unbiased_and_reproducible() {
    use uav_policy::learn::update;
    use uav_policy::rollout::play_chunk;
    tch::set_num_threads(1);
    let full = TrainConfig {
        episodes_per_update: 8,
        samples_per_instance: 2,
        baseline: Baseline::Critic,
        // No step moves the weights, so every draw sees the same policy.
        lr_policy: 0.0,
        lr_critic: 0.0,
        seed: 4,
        ..TrainConfig::default()
    };
    let half = TrainConfig {
        step_fraction: 0.5,
        ..full.clone()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 4);
    let records = play_chunk(&policy, &full, 0..4);
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    let mut state = TrainState::new(&policy, &full);
    let all = update(&policy, &full, &mut state, &views);
    // Update k draws its own steps; the same k draws the same ones again.
    let at = |k: usize| {
        let mut state = TrainState::new(&policy, &half);
        state.episode = k * 8;
        update(&policy, &half, &mut state, &views)
    };
    assert_eq!(at(3), at(3));
    assert_ne!(at(3).steps, all.steps);
    let draws = 400;
    let (mut loss, mut critic, mut steps) = (0.0, 0.0, 0.0);
    for k in 0..draws {
        let s = at(k);
        loss += s.loss / draws as f64;
        critic += s.critic_loss / draws as f64;
        steps += s.steps as f64 / draws as f64;
    }
    // The weighted sums estimate the full pass's (up to the batch-norm statistics of the
    // drawn rows), and about half the steps are drawn.
    let near = |a: f64, b: f64| (a / b - 1.0).abs() < 0.03;
    assert!(near(loss, all.loss), "{loss} vs {}", all.loss);
    assert!(
        near(critic, all.critic_loss),
        "{critic} vs {}",
        all.critic_loss
    );
    assert!(
        near(steps, all.steps as f64 / 2.0),
        "{steps} of {}",
        all.steps
    );
}

#[test]
fn a_run_can_start_from_another_policy_s_weights() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("stage1.safetensors");
    let stage1 = TrainConfig {
        episodes: 4,
        episodes_per_update: 2,
        lr_policy: 1e-3,
        validate_every: 0,
        seed: 6,
        ..TrainConfig::default()
    };
    run_saving(&stage1, &path);
    let trained = Policy::load(&path, Device::Cpu).unwrap();
    let stage2 = TrainConfig {
        init_from: Some(path.clone()),
        scales: vec![(5, 20)],
        ..stage1.clone()
    };
    let (policy, state) = TrainState::start(&stage2, tiny(), Device::Cpu, None).unwrap();
    assert_eq!(policy.flat_weights(), trained.flat_weights());
    assert_eq!(state.episode, 0, "a new run, not a resumed one");
    let wider = NetworkConfig {
        hidden: 32,
        ..tiny()
    };
    let e = TrainState::start(&stage2, wider, Device::Cpu, None)
        .err()
        .unwrap();
    assert!(e.to_string().contains("init_from"), "{e}");
}

#[test]
fn keep_best_saves_the_best_validated_policy_and_its_ratio_survives_a_resume() {
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = dir.path().join("policy.safetensors");
    let config = TrainConfig {
        episodes: 12,
        episodes_per_update: 2,
        lr_policy: 3e-3,
        validation_instances: 2,
        validate_every: 2,
        validation_scales: vec![(4, 3), (6, 3)],
        keep: Keep::Best,
        seed: 7,
        ..TrainConfig::default()
    };
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 7);
    let mut state = TrainState::new(&policy, &config);
    let rows = train_checkpointed(
        &mut policy,
        &config,
        &mut state,
        &mut Vec::new(),
        &GO_ON,
        &mut PlayHere::new(&config),
        &checkpoint,
    )
    .unwrap();
    let ratios: Vec<f64> = rows.iter().filter_map(|r| r.validation_ratio).collect();
    assert_eq!(ratios.len(), 6);
    assert!(
        ratios.iter().all(|r| *r > 0.0 && r.is_finite()),
        "{ratios:?}"
    );
    let best = ratios.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(state.best_ratio, Some(best));
    // The saved policy is the one that scored it (validation decodes deterministically).
    let kept = Policy::load(best_beside(&checkpoint), Device::Cpu).unwrap();
    let (_, again) = Validation::new(&config).score(&kept);
    assert!((again - best).abs() < 1e-9, "{again} against {best}");
    // The best ratio is part of the training state.
    let resumed = Policy::load(&checkpoint, Device::Cpu).unwrap();
    let state = TrainState::resume(&resumed, &config, &checkpoint).unwrap();
    assert_eq!(state.best_ratio, Some(best));
    // With keep = "last" nothing but the checkpoint is written.
    let last = dir.path().join("last");
    std::fs::create_dir(&last).unwrap();
    let config = TrainConfig {
        keep: Keep::Last,
        ..config
    };
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 7);
    let mut state = TrainState::new(&policy, &config);
    train_checkpointed(
        &mut policy,
        &config,
        &mut state,
        &mut Vec::new(),
        &GO_ON,
        &mut PlayHere::new(&config),
        &last.join("policy.safetensors"),
    )
    .unwrap();
    assert!(!best_beside(&last.join("policy.safetensors")).exists());
    assert_eq!(state.best_ratio, None);
}

#[test]
fn a_run_stopped_mid_chunk_keeps_every_later_best_validation_after_its_resume() {
    use std::sync::atomic::Ordering;
    tch::set_num_threads(1);
    let dir = tempfile::tempdir().unwrap();
    let checkpoint = dir.path().join("policy.safetensors");
    let config = TrainConfig {
        episodes: 10,
        episodes_per_update: 2,
        lr_policy: 3e-3,
        validation_instances: 2,
        validate_every: 4,
        validation_scales: vec![(4, 3)],
        keep: Keep::Best,
        seed: 5,
        ..TrainConfig::default()
    };
    // Ctrl-C after the first update: the checkpoint holds episode 2, inside the first chunk.
    let stop = AtomicBool::new(false);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, 5);
    let mut state = TrainState::new(&policy, &config);
    let mut play = PlayHere::new(&config).each_update(|updates| {
        if updates == 1 {
            stop.store(true, Ordering::Relaxed);
        }
    });
    let first = train_checkpointed(
        &mut policy,
        &config,
        &mut state,
        &mut Vec::new(),
        &stop,
        &mut play,
        &checkpoint,
    )
    .unwrap();
    drop(play);
    assert_eq!(state.episode, 2);
    assert!(first.iter().all(|r| r.validation_ratio.is_none()));
    // The resume trains the 8 episodes left; its validations (episodes 4 and 8) must still
    // fall on a chunk's last update, or none of them could be kept.
    let mut policy = Policy::load(&checkpoint, Device::Cpu).unwrap();
    let rest = TrainConfig {
        episodes: 8,
        ..config.clone()
    };
    let mut state = TrainState::resume(&policy, &rest, &checkpoint).unwrap();
    let rows = train_checkpointed(
        &mut policy,
        &rest,
        &mut state,
        &mut Vec::new(),
        &GO_ON,
        &mut PlayHere::new(&rest),
        &checkpoint,
    )
    .unwrap();
    assert_eq!(state.episode, 10);
    let ratios: Vec<f64> = rows.iter().filter_map(|r| r.validation_ratio).collect();
    assert_eq!(ratios.len(), 2, "validations at episodes 4 and 8");
    let best = ratios.iter().copied().fold(f64::MIN, f64::max);
    assert_eq!(state.best_ratio, Some(best));
    assert!(best_beside(&checkpoint).exists());
}

#[test]
fn imitation_plays_the_teachers_steps_and_learns_them() {
    use uav_plan::Task;
    use uav_policy::rollout::play_chunk;
    use uav_solvers::Teacher;
    tch::set_num_threads(1);
    let config = TrainConfig {
        episodes_per_update: 4,
        scales: vec![(10, 3), (5, 6)],
        baseline: Baseline::None,
        lr_policy: 1e-2,
        imitate: Some("greedy+polish".into()),
        ..TrainConfig::default()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 1);
    let records = play_chunk(&policy, &config, 0..4);
    let teacher = Teacher::named("greedy+polish", &uav_solvers::NoPolicy).unwrap();
    for (k, rec) in records.iter().enumerate() {
        let task = Task::new(&config, k as u64);
        let steps = teacher.steps(&task.scenario(), task.scenario_seed).unwrap();
        let v = task.scale.1;
        let flat: Vec<i32> = steps
            .iter()
            .map(|p| (p.uav * v + p.target) as i32)
            .collect();
        let rec = rec.record();
        assert_eq!(rec.actions(), flat, "task {k} plays its teacher's steps");
        assert!(rec.log_probs().iter().all(|&l| l == 0.0));
    }
    // The cross-entropy of the teacher's steps (the behaviour gap) falls as it learns them.
    let mut state = TrainState::new(&policy, &config);
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    let first = uav_policy::learn::update(&policy, &config, &mut state, &views);
    assert!(first.behaviour_gap > 0.0 && first.loss > 0.0);
    let mut last = first.clone();
    for _ in 0..30 {
        last = uav_policy::learn::update(&policy, &config, &mut state, &views);
    }
    assert!(
        last.behaviour_gap < 0.5 * first.behaviour_gap,
        "cross-entropy per step {} -> {}",
        first.behaviour_gap,
        last.behaviour_gap
    );
}

#[test]
fn imitation_in_the_policy_s_order_carries_out_the_teachers_plans() {
    use uav_plan::{ImitationOrder, Task};
    use uav_policy::rollout::play_chunk;
    use uav_solvers::Teacher;
    tch::set_num_threads(1);
    let config = TrainConfig {
        episodes_per_update: 4,
        scales: vec![(10, 3), (20, 6)],
        imitate: Some("greedy+polish".into()),
        imitate_order: ImitationOrder::Policy,
        ..TrainConfig::default()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 1);
    let records = play_chunk(&policy, &config, 0..4);
    let teacher = Teacher::named("greedy+polish", &uav_solvers::NoPolicy).unwrap();
    let mut reordered = 0;
    for (k, rec) in records.iter().enumerate() {
        let task = Task::new(&config, k as u64);
        let s = task.scenario();
        let solution = teacher.solution(&s, task.scenario_seed).unwrap();
        let rec = rec.record();
        let env = replayed(&s, &rec);
        assert!(env.is_done() && rec.log_probs().iter().all(|&l| l == 0.0));
        for (plan, done) in solution.plans.iter().zip(&env.solution().plans) {
            assert_eq!(
                plan[..],
                done[..plan.len()],
                "task {k}: each UAV's plan, in order"
            );
        }
        assert!(env.effectiveness() >= uav_model::effectiveness(&s, &solution) - 1e-9);
        let by_gain = teacher.steps(&s, task.scenario_seed).unwrap();
        reordered += usize::from(env.actions() != by_gain);
    }
    assert!(
        reordered > 0,
        "the untrained policy orders some steps its own way"
    );
}

#[test]
fn an_rl_teacher_decodes_with_the_weights_in_training() {
    use uav_plan::{ImitationOrder, Task};
    use uav_policy::rollout::play_chunk;
    use uav_policy::{Decoding, Precision, decode};
    tch::set_num_threads(1);
    let config = TrainConfig {
        episodes_per_update: 3,
        scales: vec![(10, 3), (5, 6)],
        imitate: Some("rl-greedy".into()),
        imitate_order: ImitationOrder::Policy,
        ..TrainConfig::default()
    };
    // Two different policies: each is taught its own greedy decoding, step for step (the
    // policy's favourite of the heads is its overall favourite, so no step is reordered).
    for seed in [1, 2] {
        let mut policy = Policy::seeded(tiny(), Device::Cpu, seed);
        policy.set_precision(Precision::F32).unwrap();
        let records = play_chunk(&policy, &config, 0..3);
        for (k, rec) in records.iter().enumerate() {
            let task = Task::new(&config, k as u64);
            let s = task.scenario();
            let own = decode(&policy, &s, Decoding::Greedy, task.scenario_seed);
            let rec = rec.record();
            let env = replayed(&s, &rec);
            assert_eq!(env.solution(), own, "policy {seed}, task {k}");
        }
    }
}

#[test]
fn imitating_the_plans_learns_their_next_steps_and_bounds_the_steps_loss() {
    use uav_plan::{ImitationLoss, ImitationOrder};
    use uav_policy::rollout::play_chunk;
    tch::set_num_threads(1);
    let step = TrainConfig {
        episodes_per_update: 4,
        scales: vec![(10, 3), (20, 6)],
        baseline: Baseline::None,
        lr_policy: 1e-2,
        imitate: Some("greedy+polish".into()),
        imitate_order: ImitationOrder::Policy,
        ..TrainConfig::default()
    };
    let plans = TrainConfig {
        imitate_loss: ImitationLoss::Plans,
        ..step.clone()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 1);
    let records = play_chunk(&policy, &plans, 0..4);
    // The same records either way: the loss changes what is learned, not what is played.
    let steps_played: Vec<_> = play_chunk(&policy, &step, 0..4)
        .iter()
        .map(|r| r.record().actions().to_vec())
        .collect();
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    for (rec, played) in views.iter().zip(&steps_played) {
        assert_eq!(rec.actions(), played.as_slice());
    }
    // At the same weights, any of the next steps is at least as likely as the one taken.
    let twin = Policy::seeded(tiny(), Device::Cpu, 1);
    let mut at_step = TrainState::new(&twin, &step);
    let by_step = uav_policy::learn::update(&twin, &step, &mut at_step, &views);
    let mut state = TrainState::new(&policy, &plans);
    let first = uav_policy::learn::update(&policy, &plans, &mut state, &views);
    assert!(first.behaviour_gap > 0.0);
    assert!(
        first.behaviour_gap < by_step.behaviour_gap,
        "the plans' cross-entropy {} against the steps' {}",
        first.behaviour_gap,
        by_step.behaviour_gap
    );
    let mut last = first.clone();
    for _ in 0..30 {
        last = uav_policy::learn::update(&policy, &plans, &mut state, &views);
    }
    assert!(
        last.behaviour_gap < 0.5 * first.behaviour_gap,
        "cross-entropy of the plans' next steps per step {} -> {}",
        first.behaviour_gap,
        last.behaviour_gap
    );
}

#[test]
fn self_labeling_learns_the_steps_of_each_task_s_best_rollout_only() {
    use uav_policy::learn::update;
    use uav_policy::rollout::play_chunk;
    tch::set_num_threads(1);
    let config = TrainConfig {
        episodes_per_update: 12,
        samples_per_instance: 4,
        scales: vec![(10, 3), (5, 6)],
        baseline: Baseline::Shared,
        advantage: uav_plan::Advantage::Best,
        lr_policy: 1e-2,
        seed: 5,
        ..TrainConfig::default()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 5);
    let records = play_chunk(&policy, &config, 0..3);
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    // By hand: the live steps of each task's best rollout (the first of a tie).
    let best_steps: usize = views
        .iter()
        .map(|rec| {
            let e = rec.effectiveness();
            let best = (0..e.len())
                .find(|&k| e.iter().all(|&x| x <= e[k]))
                .unwrap();
            let r = rec.shape.rollouts;
            (0..rec.steps)
                .filter(|t| rec.actions()[t * r + best] >= 0)
                .count()
        })
        .sum();
    let mut state = TrainState::new(&policy, &config);
    let first = update(&policy, &config, &mut state, &views);
    assert_eq!(first.steps, best_steps, "only the best rollouts' steps");
    assert!(first.loss > 0.0, "a cross-entropy: {}", first.loss);
    // Learning the same records again and again makes the best rollouts likelier.
    let mut last = first.clone();
    for _ in 0..30 {
        last = update(&policy, &config, &mut state, &views);
    }
    assert_eq!(last.steps, best_steps);
    assert!(
        last.loss < 0.5 * first.loss,
        "the best rollouts' cross-entropy fell: {} to {}",
        first.loss,
        last.loss
    );
}

#[test]
fn with_running_batch_norm_statistics_the_pass_learns_the_policy_that_played() {
    use uav_policy::learn::update;
    use uav_policy::rollout::play_chunk;
    tch::set_num_threads(1);
    let batch = TrainConfig {
        episodes_per_update: 8,
        samples_per_instance: 4,
        scales: vec![(10, 3), (5, 6)],
        baseline: Baseline::Shared,
        lr_policy: 0.0,
        seed: 6,
        ..TrainConfig::default()
    };
    let running = TrainConfig {
        batch_norm: uav_plan::BatchNormStats::Running,
        ..batch.clone()
    };
    let policy = Policy::seeded(tiny(), Device::Cpu, 6);
    let records = play_chunk(&policy, &batch, 0..2);
    let views: Vec<_> = records.iter().map(|r| r.record()).collect();
    let before = policy.flat_weights();
    // The played log-probabilities, recomputed: equal on the running statistics, not on
    // the pass's own.
    let same = update(
        &policy,
        &running,
        &mut TrainState::new(&policy, &running),
        &views,
    );
    assert!(same.behaviour_gap.abs() < 1e-5, "{}", same.behaviour_gap);
    assert_eq!(
        policy.flat_weights(),
        before,
        "the statistics stay as they were"
    );
    let other = update(
        &policy,
        &batch,
        &mut TrainState::new(&policy, &batch),
        &views,
    );
    assert!(other.behaviour_gap.abs() > 1e-3, "{}", other.behaviour_gap);
    assert_ne!(
        policy.flat_weights(),
        before,
        "training mode moves the statistics"
    );
    // And it learns: a step with a learning rate moves the weights.
    let now = policy.flat_weights();
    let learning = TrainConfig {
        lr_policy: 1e-2,
        ..running
    };
    update(
        &policy,
        &learning,
        &mut TrainState::new(&policy, &learning),
        &views,
    );
    assert_ne!(policy.flat_weights(), now);
}
