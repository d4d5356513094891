//! Heartbeats, every process -> orchestrator: liveness and the counters of the run.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;

use crate::{FleetError, FleetNode, Result, ServiceNames};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    Learner = 0,
    Worker = 1,
}

/// A process's state. Workers fill the episode counters of their side, the learner its own.
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[repr(C)]
pub struct Heartbeat {
    /// [`Role`] as a number.
    pub role: u32,
    pub slot: u32,
    pub incarnation: u32,
    pub pid: u32,
    /// Milliseconds since the Unix epoch.
    pub time_ms: u64,
    /// Worker: episodes sent. Learner: episodes learned from.
    pub episodes: u64,
    /// Learner: updates made (= the newest weight version).
    pub updates: u64,
    /// Worker: the weight version it plays with.
    pub weight_version: u64,
    /// Learner: episodes waiting in its queue or held for an update.
    pub queue_depth: u64,
    /// Learner: episodes dropped as older than the allowed lag, or as repeats of a task
    /// already learned from (a restarted worker's replays).
    pub dropped_stale: u64,
    pub dropped_repeat: u64,
    /// Learner: samples whose checksum failed (never expected).
    pub torn: u64,
    /// Learner: mean policy lag (updates) of the episodes of the last update.
    pub mean_lag: f64,
    /// 1 in the last heartbeat of a process that finished its work.
    pub finished: u32,
    pub reserved: u32,
}

impl Heartbeat {
    pub fn now_ms() -> u64 {
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.as_millis() as u64)
    }
}

type HeartbeatService =
    iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, Heartbeat, ()>;

fn service(node: &FleetNode, names: &ServiceNames) -> Result<HeartbeatService> {
    let name: ServiceName = names
        .heartbeats
        .as_str()
        .try_into()
        .map_err(|e| FleetError::new("heartbeat service name", e))?;
    node.node
        .service_builder(&name)
        .publish_subscribe::<Heartbeat>()
        .enable_safe_overflow(true)
        .history_size(0)
        .subscriber_max_buffer_size(1024)
        .max_subscribers(4)
        .max_publishers(256)
        .max_nodes(260)
        .open_or_create()
        .map_err(|e| FleetError::new("opening the heartbeat service", e))
}

pub struct HeartbeatSender {
    publisher: Publisher<ipc::Service, Heartbeat, ()>,
    _service: HeartbeatService,
}

impl HeartbeatSender {
    pub fn new(node: &FleetNode, names: &ServiceNames) -> Result<Self> {
        let service = service(node, names)?;
        let publisher = service
            .publisher_builder()
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| FleetError::new("creating the heartbeat publisher", e))?;
        Ok(HeartbeatSender {
            publisher,
            _service: service,
        })
    }

    pub fn send(&self, mut beat: Heartbeat) -> Result<()> {
        beat.time_ms = Heartbeat::now_ms();
        beat.pid = std::process::id();
        self.publisher
            .send_copy(beat)
            .map_err(|e| FleetError::new("sending a heartbeat", e))?;
        Ok(())
    }
}

pub struct HeartbeatReceiver {
    subscriber: Subscriber<ipc::Service, Heartbeat, ()>,
    _service: HeartbeatService,
}

impl HeartbeatReceiver {
    pub fn new(node: &FleetNode, names: &ServiceNames) -> Result<Self> {
        let service = service(node, names)?;
        let subscriber = service
            .subscriber_builder()
            .create()
            .map_err(|e| FleetError::new("creating the heartbeat subscriber", e))?;
        Ok(HeartbeatReceiver {
            subscriber,
            _service: service,
        })
    }

    /// Every heartbeat that arrived since the last call.
    pub fn drain(&self) -> Vec<Heartbeat> {
        let mut out = Vec::new();
        while let Ok(Some(sample)) = self.subscriber.receive() {
            out.push(*sample.payload());
        }
        out
    }
}
