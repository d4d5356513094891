//! Weights, learner -> workers: each version flat, with the task window it opens.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;

use crate::{FleetError, FleetNode, Result, ServiceNames};

/// A weight version and what workers may play with it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct WeightsHeader {
    /// Updates the learner has made.
    pub version: u64,
    /// Tasks before this one are learned from (or held) already: a restarted worker starts here.
    pub first_needed_task: u64,
    /// Tasks from here on must wait for a newer version (this bounds the policy lag).
    pub window_end_task: u64,
    /// The run's last task + 1.
    pub total_tasks: u64,
    /// 1 when training is over and workers should exit.
    pub finished: u64,
    pub n_floats: u64,
    /// Checksum of the weights' bits.
    pub checksum: u64,
}

/// The checksum of a weight vector (over the bits of the floats).
pub fn weights_checksum(w: &[f32]) -> u64 {
    crate::episode::checksum_of(w.iter().map(|x| x.to_bits() as u64))
}

type WeightsService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [f32],
    WeightsHeader,
>;

fn service(node: &FleetNode, names: &ServiceNames) -> Result<WeightsService> {
    let name: ServiceName = names
        .weights
        .as_str()
        .try_into()
        .map_err(|e| FleetError::new("weights service name", e))?;
    node.node
        .service_builder(&name)
        .publish_subscribe::<[f32]>()
        .user_header::<WeightsHeader>()
        .enable_safe_overflow(true)
        .history_size(1)
        .subscriber_max_buffer_size(1)
        .subscriber_max_borrowed_samples(1)
        .max_subscribers(256)
        .max_publishers(2)
        .max_nodes(260)
        .open_or_create()
        .map_err(|e| FleetError::new("opening the weights service", e))
}

/// The learner's end.
pub struct WeightsSender {
    publisher: Publisher<ipc::Service, [f32], WeightsHeader>,
    _service: WeightsService,
}

impl WeightsSender {
    pub fn new(node: &FleetNode, names: &ServiceNames, n_floats: usize) -> Result<Self> {
        let service = service(node, names)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(n_floats)
            .allocation_strategy(AllocationStrategy::Static)
            .backpressure_strategy(BackpressureStrategy::DiscardData)
            .create()
            .map_err(|e| FleetError::new("creating the weights publisher", e))?;
        Ok(WeightsSender {
            publisher,
            _service: service,
        })
    }

    /// Connects subscribers that arrived since the last send and hands them the newest
    /// version (the history). Call it often: a worker that starts between two versions
    /// waits for this.
    pub fn update_connections(&self) -> Result<()> {
        use iceoryx2::port::update_connections::UpdateConnections;
        self.publisher
            .update_connections()
            .map_err(|e| FleetError::new("connecting new weight subscribers", e))
    }

    /// Publishes `weights` with `header` (its size and checksum are filled in here).
    pub fn send(&self, mut header: WeightsHeader, weights: &[f32]) -> Result<()> {
        let sample = self
            .publisher
            .loan_slice_uninit(weights.len())
            .map_err(|e| FleetError::new("loaning a weights sample", e))?;
        let mut sample = sample.write_from_slice(weights);
        header.n_floats = weights.len() as u64;
        header.checksum = weights_checksum(weights);
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| FleetError::new("sending weights", e))?;
        Ok(())
    }
}

/// A worker's end.
pub struct WeightsReceiver {
    subscriber: Subscriber<ipc::Service, [f32], WeightsHeader>,
    _service: WeightsService,
}

/// Received weights, valid while this lives.
pub struct ReceivedWeights {
    sample: Sample<ipc::Service, [f32], WeightsHeader>,
}

impl ReceivedWeights {
    pub fn header(&self) -> &WeightsHeader {
        self.sample.user_header()
    }

    pub fn weights(&self) -> &[f32] {
        self.sample.payload()
    }

    pub fn is_intact(&self) -> bool {
        let h = self.header();
        self.weights().len() as u64 == h.n_floats && weights_checksum(self.weights()) == h.checksum
    }
}

impl WeightsReceiver {
    pub fn new(node: &FleetNode, names: &ServiceNames) -> Result<Self> {
        let service = service(node, names)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(1)
            .create()
            .map_err(|e| FleetError::new("creating the weights subscriber", e))?;
        Ok(WeightsReceiver {
            subscriber,
            _service: service,
        })
    }

    /// The newest version waiting, if any (older ones are skipped).
    pub fn latest(&self) -> Result<Option<ReceivedWeights>> {
        let mut newest = None;
        while let Some(sample) = self
            .subscriber
            .receive()
            .map_err(|e| FleetError::new("receiving weights", e))?
        {
            newest = Some(ReceivedWeights { sample });
        }
        Ok(newest)
    }
}
