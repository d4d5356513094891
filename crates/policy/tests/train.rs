//! Algorithm 1: reproducible curves, and the critic and shared baselines run.

use tch::Device;
use uav_policy::train::{Baseline, CURVE_HEADER};
use uav_policy::{NetworkConfig, Policy, TrainConfig, train};

fn tiny() -> NetworkConfig {
    NetworkConfig {
        hidden: 16,
        stacks: 1,
        heads: 2,
        ff: 32,
    }
}

fn run(config: &TrainConfig) -> (String, Vec<uav_policy::CurveRow>) {
    tch::set_num_threads(1);
    let mut policy = Policy::seeded(tiny(), Device::Cpu, config.seed);
    let mut curve = Vec::new();
    let rows = train(&mut policy, config, 0, &mut curve).unwrap();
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
    assert_eq!(CURVE_HEADER.split(',').count(), 7);
}
