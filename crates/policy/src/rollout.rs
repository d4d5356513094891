//! Playing training tasks ([`uav_plan::task`]) with the policy into records.
//!
//! The tasks of a chunk are played together: every step, one forward pass for the live
//! rollouts of all of them (of each size: tasks of different sizes step apart). A finished
//! rollout leaves the batch, and one with a single feasible pair takes it without the
//! network (its probability is 1). Each task draws from its own random stream, in rollout
//! order, so whoever plays a chunk (the single-process trainer, or any worker of the fleet)
//! records the same episodes from the same weights, and a fleet run with policy lag 0 is
//! the single-process run.
//!
//! With `imitate` in the training file each task's rollouts carry out its teacher's solution
//! instead ([`uav_solvers::teacher`]), in the order `imitate_order` says: by marginal return,
//! or the policy's favourite of the teacher's next steps (argmax, no draw). The teacher's
//! solve follows from the scenario and its seed, so the records still depend on nothing but
//! the configuration and the weights.
//!
//! The behaviour policy runs with batch norm in evaluation mode and no gradient, in the
//! policy's inference precision (bfloat16 when the training file says `precision =
//! "bf16"`, see [`crate::train`]); the learner recomputes the log-probabilities with
//! gradient in training mode (see [`crate::learn`]).

use std::ops::Range;

use rand_chacha::ChaCha8Rng;
use tch::{Device, Tensor};
use uav_model::sim::{EnvBatch, FEATURES, Pair, Record, RecordBuf, RecordMut, RecordShape};
use uav_model::{Scenario, Solution};
use uav_plan::{ImitationOrder, Task, TrainConfig};
use uav_solvers::Teacher;
use uav_solvers::teacher::Tutor;

use crate::decode::PolicyInMemory;
use crate::policy::{Policy, sample_index, sizes_in_order};

/// One task being played: its scenario, its random stream and where its record goes.
pub struct Game<'a> {
    pub scenario: &'a Scenario,
    pub rng: ChaCha8Rng,
    pub out: RecordMut<'a>,
    /// A teacher's solution ([`uav_solvers::teacher`]) and how its steps are ordered: every
    /// rollout of the game carries it out instead of sampling, and records a
    /// log-probability of 0 for each step.
    pub teacher: Option<(Solution, ImitationOrder)>,
}

/// Plays every game's rollouts from `policy` (sampling, evaluation mode, no gradient),
/// the games of one size in lockstep, writing every step into the games' records as it
/// goes; calls `each_step` after every step (a worker's heartbeat). Returns the finished
/// records in the order of `games`.
pub fn play_games<'a>(
    policy: &Policy,
    games: Vec<Game<'a>>,
    each_step: &mut dyn FnMut(),
) -> Vec<Record<'a>> {
    let size_of = |g: &Game| (g.out.shape.n_uavs, g.out.shape.n_targets);
    let sizes = sizes_in_order(games.iter().map(size_of));
    let mut done: Vec<Option<Record<'a>>> = (0..games.len()).map(|_| None).collect();
    let mut waiting: Vec<Option<Game<'a>>> = games.into_iter().map(Some).collect();
    for size in sizes {
        let of_size: Vec<usize> = (0..waiting.len())
            .filter(|&i| waiting[i].as_ref().is_some_and(|g| size_of(g) == size))
            .collect();
        let group = of_size
            .iter()
            .map(|&i| waiting[i].take().expect("not played yet"))
            .collect();
        for (i, record) in of_size
            .into_iter()
            .zip(play_lockstep(policy, group, each_step))
        {
            done[i] = Some(record);
        }
    }
    done.into_iter().map(|r| r.expect("played")).collect()
}

/// Games of one size, stepped together.
fn play_lockstep<'a>(
    policy: &Policy,
    mut games: Vec<Game<'a>>,
    each_step: &mut dyn FnMut(),
) -> Vec<Record<'a>> {
    let shape = games[0].out.shape;
    let (u, v) = (shape.n_uavs, shape.n_targets);
    let (pairs, per_row) = (shape.pairs(), shape.features_per_row());
    let mut batch = EnvBatch::new(
        games
            .iter()
            .flat_map(|g| std::iter::repeat_n(g.scenario, g.out.shape.rollouts)),
    );
    // The games' first environments in the batch, and one past the last.
    let mut bounds = vec![0];
    for g in &games {
        bounds.push(bounds.last().unwrap() + g.out.shape.rollouts);
    }
    let n = batch.len();
    let mut rewards = vec![0.0; n];
    let mut actions = vec![Pair { uav: 0, target: 0 }; n];
    let mut chosen = vec![0f32; n];
    let mut acted = vec![false; n];
    // Per environment of a game with a teacher: its tutor, and the heads the policy
    // chooses among this step (empty where it does not choose).
    let mut tutors: Vec<Option<Tutor>> = games
        .iter()
        .flat_map(|g| {
            let tutor = g.teacher.as_ref().map(|(s, _)| Tutor::new(s));
            std::iter::repeat_n(tutor, g.out.shape.rollouts)
        })
        .collect();
    let mut among: Vec<Vec<Pair>> = vec![Vec::new(); n];
    let mut steps = vec![0usize; games.len()];
    let (mut xs, mut ms, mut asked, mut probs) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
    let mut t = 0;
    tch::no_grad(|| {
        while !batch.all_done() {
            xs.clear();
            ms.clear();
            asked.clear();
            for (g, game) in games.iter_mut().enumerate() {
                let envs = bounds[g]..bounds[g + 1];
                if batch.envs()[envs.clone()].iter().all(|e| e.is_done()) {
                    continue;
                }
                game.out.write_state_from(t, &batch, envs.start);
                steps[g] = t + 1;
                let features = game.out.features_mut(t);
                for (k, e) in envs.enumerate() {
                    let env = &batch.envs()[e];
                    acted[e] = !env.is_done();
                    if let (Some((_, order)), Some(tutor)) = (&game.teacher, &tutors[e]) {
                        chosen[e] = 0.0;
                        among[e].clear();
                        if !acted[e] {
                            continue;
                        }
                        if *order == ImitationOrder::Policy {
                            among[e].extend(tutor.heads(env));
                        }
                        if among[e].len() > 1 {
                            asked.push((g, e));
                            xs.extend_from_slice(&features[k * per_row..(k + 1) * per_row]);
                            ms.extend_from_slice(env.mask());
                        } else {
                            among[e].clear();
                            actions[e] = tutor.by_gain(env).expect("a feasible pair");
                        }
                        continue;
                    }
                    match env.n_feasible() {
                        0 => {}
                        1 => {
                            let only = env.mask().iter().position(|&f| f).expect("one");
                            actions[e] = Pair {
                                uav: only / v,
                                target: only % v,
                            };
                            chosen[e] = 0.0;
                        }
                        _ => {
                            asked.push((g, e));
                            xs.extend_from_slice(&features[k * per_row..(k + 1) * per_row]);
                            ms.extend_from_slice(env.mask());
                        }
                    }
                }
            }
            if !asked.is_empty() {
                let rows = asked.len() as i64;
                let x = Tensor::from_slice(&xs)
                    .view([rows, u as i64, v as i64, FEATURES as i64])
                    .to_device(policy.device);
                let m = Tensor::from_slice(&ms)
                    .view([rows, pairs as i64])
                    .to_device(policy.device);
                let lp = policy.infer_log_probs(&x, &m).to_device(Device::Cpu);
                let lp = Vec::<f32>::try_from(lp.view([-1])).expect("f32 log-probabilities");
                for (row, &(g, e)) in asked.iter().enumerate() {
                    let lp = &lp[row * pairs..(row + 1) * pairs];
                    if !among[e].is_empty() {
                        // The policy's favourite of the teacher's next steps.
                        let score = |p: &Pair| lp[p.uav * v + p.target];
                        let best = among[e]
                            .iter()
                            .copied()
                            .reduce(|a, b| if score(&b) > score(&a) { b } else { a });
                        actions[e] = best.expect("two heads or more");
                        continue;
                    }
                    probs.clear();
                    probs.extend(lp.iter().map(|l| l.exp()));
                    let pick = sample_index(&probs, &mut games[g].rng);
                    actions[e] = Pair {
                        uav: pick / v,
                        target: pick % v,
                    };
                    chosen[e] = lp[pick];
                }
            }
            batch
                .step(&actions, &mut rewards)
                .expect("sampled pairs and a teacher's steps are feasible");
            for (e, tutor) in tutors.iter_mut().enumerate() {
                if let Some(tutor) = tutor.as_mut().filter(|_| acted[e]) {
                    tutor.took(actions[e]);
                }
            }
            for (g, game) in games.iter_mut().enumerate() {
                if steps[g] != t + 1 {
                    continue;
                }
                let (a, rw, lp) = game.out.step_mut(t);
                for (k, e) in (bounds[g]..bounds[g + 1]).enumerate() {
                    let flat = actions[e].uav * v + actions[e].target;
                    a[k] = if acted[e] { flat as i32 } else { -1 };
                    rw[k] = rewards[e] as f32;
                    lp[k] = if acted[e] { chosen[e] } else { 0.0 };
                }
            }
            t += 1;
            each_step();
        }
    });
    games
        .into_iter()
        .enumerate()
        .map(|(g, mut game)| {
            let envs = &batch.envs()[bounds[g]..bounds[g + 1]];
            for (e, env) in game.out.effectiveness_mut().iter_mut().zip(envs) {
                *e = env.effectiveness();
            }
            game.out.finish(steps[g])
        })
        .collect()
}

/// The tasks `tasks` of `config` (one chunk) with their scenarios.
pub fn chunk_of(config: &TrainConfig, tasks: Range<u64>) -> Vec<(Task, Scenario)> {
    tasks
        .map(|k| {
            let task = Task::new(config, k);
            (task, task.scenario())
        })
        .collect()
}

/// The solutions of `config`'s teacher (`imitate`) for the tasks of `chunk`, `None` where
/// it has none, each drawn from its task's scenario seed. An RL method decodes with
/// `policy`, the weights that play the chunk (the policy imitates its own decoding improved
/// by `+polish`: self-improvement).
///
/// # Panics
/// Where the training file's method is unknown (a checked file never has one) or a
/// teacher's search ran into its budget (see [`uav_solvers::teacher`]).
fn teacher_solutions(
    policy: &Policy,
    config: &TrainConfig,
    chunk: &[(Task, Scenario)],
) -> Option<Vec<Solution>> {
    let name = config.imitate.as_deref()?;
    let teacher = Teacher::named(name, &PolicyInMemory(policy))
        .unwrap_or_else(|e| panic!("the training file's `imitate`: {e}"));
    let scenarios: Vec<&Scenario> = chunk.iter().map(|(_, s)| s).collect();
    let seeds: Vec<u64> = chunk.iter().map(|(t, _)| t.scenario_seed).collect();
    let first = chunk.first().map_or(0, |(t, _)| t.index);
    let solutions = teacher
        .solutions(&scenarios, &seeds)
        .unwrap_or_else(|e| panic!("the teacher of the chunk from task {first}: {e}"));
    Some(solutions)
}

/// Plays the tasks of `chunk` together, each into its record in `outs` (in the same
/// order; the fleet's are loaned shared-memory samples), calling `each_step` after every
/// step. Returns each record's steps.
pub fn play_chunk_into(
    policy: &Policy,
    config: &TrainConfig,
    chunk: &[(Task, Scenario)],
    outs: Vec<RecordMut<'_>>,
    each_step: &mut dyn FnMut(),
) -> Vec<usize> {
    let teachers = teacher_solutions(policy, config, chunk);
    let games = chunk
        .iter()
        .zip(outs)
        .enumerate()
        .map(|(k, ((task, scenario), out))| Game {
            scenario,
            rng: task.rng(config.seed),
            out,
            teacher: teachers
                .as_ref()
                .map(|t| (t[k].clone(), config.imitate_order)),
        })
        .collect();
    play_games(policy, games, each_step)
        .iter()
        .map(|r| r.steps)
        .collect()
}

/// Plays the tasks `tasks` of `config` together (one chunk), each into a buffer of its own.
pub fn play_chunk(policy: &Policy, config: &TrainConfig, tasks: Range<u64>) -> Vec<RecordBuf> {
    let chunk = chunk_of(config, tasks);
    let mut bufs: Vec<RecordBuf> = chunk
        .iter()
        .map(|(task, s)| RecordBuf::new(RecordShape::of(s, task.rollouts)))
        .collect();
    let outs = bufs.iter_mut().map(RecordBuf::writer).collect();
    let steps = play_chunk_into(policy, config, &chunk, outs, &mut || {});
    for (buf, steps) in bufs.iter_mut().zip(steps) {
        buf.steps = steps;
    }
    bufs
}
