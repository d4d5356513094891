//! `uav-solve-alone`: one solve in a process of its own ([`uav_solvers::alone`]). A request
//! (JSON) on standard input, the reply (JSON) on standard output, messages on standard
//! error (`RUST_LOG` filters them; warnings by default).

use std::io::Read;
use std::process::ExitCode;

fn main() -> ExitCode {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| "warn,highs=error".into()),
        )
        .with_writer(std::io::stderr)
        .init();
    let mut request = String::new();
    if let Err(e) = std::io::stdin().read_to_string(&mut request) {
        eprintln!("error: reading the request from standard input: {e}");
        return ExitCode::FAILURE;
    }
    match uav_solvers::alone::serve(&request) {
        Ok(reply) => {
            println!(
                "{}",
                serde_json::to_string(&reply).expect("a reply serializes")
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("error: {e}");
            ExitCode::FAILURE
        }
    }
}
