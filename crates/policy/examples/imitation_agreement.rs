//! How far a policy's own choices are from a teacher's next steps: the diagnostic behind the
//! imitation runs (`imitate`, docs/ablations.md). On fresh instances (seeds 9000..), each
//! episode carries out the teacher's solution in the policy's order (`imitate_order =
//! "policy"`) and counts, over the steps with a teacher's next step to take: how often the
//! policy's most probable pair is one of them, how often it is a later target of its UAV's
//! plan (the search reordered the route) or no part of the rest of the plan at all, and the
//! cross-entropy per step of the policy's favourite among them.
//! `cargo run --release -p uav-policy --example imitation_agreement [CHECKPOINT] [PER_CELL]`

use std::time::Duration;

use tch::Device;
use uav_model::DistanceModel;
use uav_model::generator::{GeneratorConfig, generate};
use uav_model::sim::{Env, FeatureScale};
use uav_policy::policy::state_tensors;
use uav_policy::{Decoding, Policy, decode_candidates_batch};
use uav_solvers::teacher::Tutor;
use uav_solvers::{Teacher, polish_starts};

fn main() {
    let mut args = std::env::args().skip(1);
    let checkpoint = args
        .next()
        .unwrap_or_else(|| "checkpoints/policy-mixed-balanced-lr5e-5.safetensors".into());
    let per_cell: u64 = args.next().map_or(5, |n| n.parse().expect("PER_CELL"));
    let policy = Policy::load(&checkpoint, Device::Cpu).expect("a policy checkpoint");
    let greedy_polish =
        Teacher::named("greedy+polish", &uav_solvers::NoPolicy).expect("a classical teacher");
    println!("checkpoint {checkpoint}, {per_cell} instances per cell (seeds 9000..)");
    println!(
        "| teacher | scale | distance model | steps | argmax a next step | a later target of its UAV | elsewhere | cross-entropy per step |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    // rl-greedy, the policy's own decoding unsearched, is the check: it agrees everywhere.
    for teacher in ["rl-greedy", "greedy+polish", "rl-greedy+polish"] {
        for (u, v) in [(10, 10), (20, 6), (50, 10)] {
            for model in [DistanceModel::Sequential, DistanceModel::FromStart] {
                let generator = GeneratorConfig {
                    distance_model: model,
                    ..GeneratorConfig::paper(u, v)
                };
                let (mut steps, mut agree, mut later, mut nll) = (0usize, 0usize, 0usize, 0.0);
                for seed in 9000..9000 + per_cell {
                    let s = generate(&generator, seed);
                    let solution = match teacher {
                        "greedy+polish" => greedy_polish.solution(&s, seed).expect("solved"),
                        _ => {
                            let starts =
                                decode_candidates_batch(&policy, &[&s], Decoding::Greedy, &[seed]);
                            match teacher {
                                "rl-greedy" => starts[0][0].clone(),
                                _ => polish_starts(&s, &starts[0], Duration::from_secs(600)),
                            }
                        }
                    };
                    let (mut env, mut tutor) = (Env::new(&s), Tutor::new(&solution));
                    let scale = FeatureScale::of(&s);
                    let mut buf = Vec::new();
                    loop {
                        let heads: Vec<_> = tutor.heads(&env).collect();
                        let pair = if heads.is_empty() {
                            match tutor.by_gain(&env) {
                                Some(pair) => pair,
                                None => break,
                            }
                        } else {
                            let (x, mask) = state_tensors(&env, &scale, &mut buf, Device::Cpu);
                            let lp = policy.infer_log_probs(&x, &mask).view([-1]);
                            let lp = Vec::<f32>::try_from(lp).expect("f32");
                            let score = |p: &uav_model::sim::Pair| lp[p.uav * v + p.target];
                            let best = (0..lp.len())
                                .max_by(|&a, &b| lp[a].total_cmp(&lp[b]))
                                .expect("pairs");
                            let (bu, bt) = (best / v, best % v);
                            steps += 1;
                            if heads.iter().any(|h| (h.uav, h.target) == (bu, bt)) {
                                agree += 1;
                            } else if tutor.remaining(bu).contains(&bt) {
                                later += 1;
                            }
                            let pick = heads
                                .iter()
                                .copied()
                                .reduce(|a, b| if score(&b) > score(&a) { b } else { a })
                                .expect("a head");
                            nll -= score(&pick) as f64;
                            pick
                        };
                        env.step(pair).expect("feasible");
                        tutor.took(pair);
                    }
                }
                let pct = |n: usize| 100.0 * n as f64 / steps.max(1) as f64;
                println!(
                    "| {teacher} | {u}x{v} | {} | {steps} | {:.1}% | {:.1}% | {:.1}% | {:.3} |",
                    model.as_str(),
                    pct(agree),
                    pct(later),
                    pct(steps - agree - later),
                    nll / steps.max(1) as f64
                );
            }
        }
    }
}
