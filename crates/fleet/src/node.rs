//! Nodes, signals and the clean-up of dead processes' resources.

use std::time::Duration;

use iceoryx2::prelude::*;

use crate::{FleetError, Result};

/// A process's iceoryx2 node. It handles SIGINT and SIGTERM itself: [`FleetNode::tick`]
/// says when one arrived.
pub struct FleetNode {
    pub node: Node<ipc::Service>,
}

impl FleetNode {
    pub fn new(name: &str) -> Result<Self> {
        Self::build(name, SignalHandlingMode::HandleTerminationRequests)
    }

    /// A node that leaves SIGINT and SIGTERM to the process (the orchestrator's own handler).
    pub fn without_signals(name: &str) -> Result<Self> {
        Self::build(name, SignalHandlingMode::Disabled)
    }

    fn build(name: &str, signals: SignalHandlingMode) -> Result<Self> {
        set_log_level(LogLevel::Error);
        let name = NodeName::new(name).map_err(|e| FleetError::new("node name", e))?;
        let node = NodeBuilder::new()
            .name(&name)
            .signal_handling_mode(signals)
            .create::<ipc::Service>()
            .map_err(|e| FleetError::new("creating the node", e))?;
        Ok(FleetNode { node })
    }

    /// Sleeps up to `wait`; false once a termination signal (SIGINT, SIGTERM) has arrived.
    pub fn tick(&self, wait: Duration) -> bool {
        self.node.wait(wait).is_ok()
    }
}

/// Removes the shared-memory resources of every dead node on this machine (a crashed run's);
/// returns how many were cleaned up.
pub fn cleanup_dead_nodes() -> u64 {
    set_log_level(LogLevel::Error);
    let mut cleaned = 0;
    let _ = Node::<ipc::Service>::list(Config::global_config(), |state| {
        if let NodeState::<ipc::Service>::Dead(view) = state
            && view.try_remove_stale_resources().is_ok()
        {
            cleaned += 1;
        }
        CallbackProgression::Continue
    });
    cleaned
}
