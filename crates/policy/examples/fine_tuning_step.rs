//! How much the first updates of a fine-tuning run move a trained policy: the entropy per
//! step (running statistics, as in play) over the states of one chunk of 10x10 tasks, before
//! and after each of the first updates that learn from that chunk, per learning rate.
//! `cargo run --release -p uav-policy --example fine_tuning_step [CHECKPOINT]`

use tch::{Device, Kind};
use uav_model::DistanceModel;
use uav_model::generator::PMode;
use uav_plan::{Advantage, BatchNormStats};
use uav_policy::learn::{entropy_per_row, stack_live_states, update};
use uav_policy::rollout::play_chunk;
use uav_policy::{Baseline, Policy, Precision, TrainConfig, TrainState};

fn main() {
    let checkpoint = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "checkpoints/policy-mixed-balanced-lr5e-5.safetensors".into());
    tch::set_num_threads(2);
    println!("| advantage | Adam | entropy per step before | after update 1 | 2 | 3 | 4 | 5 |");
    println!("|---|---|---|---|---|---|---|---|");
    for (advantage, samples) in [(Advantage::Best, 16), (Advantage::Raw, 8)] {
        for lr in [5e-5, 1e-5, 2e-6] {
            let mut policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
            policy.set_precision(Precision::F32).unwrap();
            let config = TrainConfig {
                episodes_per_update: 8 * samples,
                samples_per_instance: samples,
                scales: vec![(10, 10)],
                p_modes: vec![PMode::Pair],
                distance_models: vec![DistanceModel::Sequential],
                baseline: Baseline::Shared,
                advantage,
                batch_norm: BatchNormStats::Running,
                lr_policy: lr,
                seed: 9000,
                init_from: Some(checkpoint.clone().into()),
                ..TrainConfig::default()
            };
            let records = play_chunk(&policy, &config, 0..8);
            let views: Vec<_> = records.iter().map(|r| r.record()).collect();
            let refs: Vec<_> = views.iter().collect();
            let (x, mask) = stack_live_states(&refs, Device::Cpu);
            let entropy = |p: &Policy| {
                let lp = tch::no_grad(|| p.net.log_probs(&x, &mask, false));
                entropy_per_row(&lp).mean(Kind::Float).double_value(&[])
            };
            let mut row = format!(
                "| {} | {lr:e} | {:.3} |",
                advantage.as_str(),
                entropy(&policy)
            );
            let mut state = TrainState::new(&policy, &config);
            for _ in 0..5 {
                update(&policy, &config, &mut state, &views);
                row += &format!(" {:.3} |", entropy(&policy));
            }
            println!("{row}");
        }
    }
}
