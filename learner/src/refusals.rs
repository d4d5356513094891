//! Sessions the learner's Zenoh listener refused for a wrong secret. Zenoh turns them away
//! in its transport, before anything reaches this program, and says so only in its log
//! (zenoh 1.10: a DEBUG event of `zenoh_transport::unicast::establishment::accept`, "UsrPwd
//! extension - Recv OpenSyn. Invalid password." or "... Invalid user."). This layer counts
//! those events for the learner's summary, whatever the log's own level.

use std::fmt::Write as _;
use std::sync::atomic::{AtomicU64, Ordering};

use tracing::field::{Field, Visit};
use tracing::{Event, Level, Subscriber};
use tracing_subscriber::Layer;
use tracing_subscriber::filter::Targets;
use tracing_subscriber::layer::Context;

static REFUSED: AtomicU64 = AtomicU64::new(0);

/// Refused sessions so far.
pub fn refused() -> u64 {
    REFUSED.load(Ordering::Relaxed)
}

/// The counting layer, with the filter that lets only the events it counts through.
pub fn layer<S: Subscriber + for<'a> tracing_subscriber::registry::LookupSpan<'a>>() -> impl Layer<S>
{
    Counter.with_filter(
        Targets::new().with_target("zenoh_transport::unicast::establishment", Level::DEBUG),
    )
}

struct Counter;

#[derive(Default)]
struct Message(String);

impl Visit for Message {
    fn record_debug(&mut self, field: &Field, value: &dyn std::fmt::Debug) {
        if field.name() == "message" {
            let _ = write!(self.0, "{value:?}");
        }
    }
}

/// Whether a log message is Zenoh refusing a session's user or password.
fn is_refusal(message: &str) -> bool {
    message.contains("UsrPwd") && message.contains("Invalid")
}

impl<S: Subscriber> Layer<S> for Counter {
    fn on_event(&self, event: &Event<'_>, _: Context<'_, S>) {
        let mut m = Message::default();
        event.record(&mut m);
        if is_refusal(&m.0) {
            REFUSED.fetch_add(1, Ordering::Relaxed);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn zenoh_s_refusals_are_told_from_its_other_messages() {
        assert!(is_refusal(
            "UsrPwd extension - Recv OpenSyn. Invalid password."
        ));
        assert!(is_refusal("UsrPwd extension - Recv OpenSyn. Invalid user."));
        assert!(!is_refusal(
            "UsrPwd extension - From config. User-password authentication is enabled."
        ));
    }
}
