//! `learner`: the training process (Algorithm 1).
//!
//! It owns the optimizer and the critic and performs the REINFORCE updates from the
//! episodes the workers stream to it. It needs the libtorch policy network, which arrives
//! with issue 4; until then this binary says so and exits with status 2.

fn main() -> std::process::ExitCode {
    eprintln!(
        "learner: the policy network and Algorithm 1 are not built yet (issue 4); \
         nothing to train. The problem model, simulator and baselines are in `orchestrator`."
    );
    std::process::ExitCode::from(2)
}
