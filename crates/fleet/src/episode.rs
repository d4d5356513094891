//! Episodes, worker -> learner: a task's record written in place into shared memory.

use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample::Sample;
use uav_model::sim::{Record, RecordMut, RecordShape};
use uav_plan::FleetPlan;

use crate::{FleetError, FleetNode, Result, ServiceNames};

/// What comes before an episode's record. `seq` counts the samples of one worker
/// incarnation from 0, so the learner sees any gap or repeat.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, ZeroCopySend)]
#[repr(C)]
pub struct EpisodeHeader {
    /// The worker's slot (which tasks it plays) and incarnation (restarts count up).
    pub worker: u32,
    pub incarnation: u32,
    pub seq: u64,
    /// The task played (see `uav_policy::rollout`).
    pub task: u64,
    /// The weight version that played it.
    pub weight_version: u64,
    pub steps: u32,
    pub steps_cap: u32,
    pub rollouts: u32,
    pub n_uavs: u32,
    pub n_targets: u32,
    /// 1 when `checksum` is set.
    pub checked: u32,
    /// [`checksum`] of the payload words.
    pub checksum: u64,
}

impl EpisodeHeader {
    /// The header of a record of `shape` with `steps` played, from `(worker, incarnation,
    /// seq)`, without a checksum.
    pub fn of(
        (worker, incarnation, seq): (u32, u32, u64),
        task: u64,
        weight_version: u64,
        shape: RecordShape,
        steps: usize,
    ) -> EpisodeHeader {
        EpisodeHeader {
            worker,
            incarnation,
            seq,
            task,
            weight_version,
            steps: steps as u32,
            steps_cap: shape.steps_cap as u32,
            rollouts: shape.rollouts as u32,
            n_uavs: shape.n_uavs as u32,
            n_targets: shape.n_targets as u32,
            checked: 0,
            checksum: 0,
        }
    }

    pub fn shape(&self) -> RecordShape {
        RecordShape {
            steps_cap: self.steps_cap as usize,
            rollouts: self.rollouts as usize,
            n_uavs: self.n_uavs as usize,
            n_targets: self.n_targets as usize,
        }
    }
}

/// A cheap checksum of a payload (wrapping sum of the words, each rotated by its index), so
/// a torn or overwritten sample would not pass unnoticed.
pub fn checksum(words: &[u64]) -> u64 {
    checksum_of(words.iter().copied())
}

/// [`checksum`] over any sequence of words.
pub fn checksum_of(words: impl Iterator<Item = u64>) -> u64 {
    words.enumerate().fold(0u64, |acc, (i, w)| {
        acc.wrapping_add(w.rotate_left((i % 64) as u32))
    })
}

type EpisodeService = iceoryx2::service::port_factory::publish_subscribe::PortFactory<
    ipc::Service,
    [u64],
    EpisodeHeader,
>;

/// How big and how deep the episode service is; the learner and every worker must agree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EpisodeQueue {
    /// The largest record, in words.
    pub max_words: usize,
    /// Samples the learner's queue holds before a worker's send waits.
    pub depth: usize,
    /// Samples the learner may hold at once while it gathers an update.
    pub held: usize,
    /// Samples a worker fills at once (the tasks of one chunk).
    pub loans: usize,
}

impl EpisodeQueue {
    /// The queue of a run, as its learner and every worker size it: records of up to the
    /// plan's largest, as many held as may be outstanding, a chunk's filled at a time.
    pub fn of(plan: &FleetPlan) -> Self {
        let outstanding = plan.outstanding_tasks();
        EpisodeQueue {
            max_words: plan.max_record_words(),
            depth: outstanding,
            held: outstanding,
            loans: plan.train.play_chunk.max(1),
        }
    }
}

fn service(node: &FleetNode, names: &ServiceNames, q: EpisodeQueue) -> Result<EpisodeService> {
    let name: ServiceName = names
        .episodes
        .as_str()
        .try_into()
        .map_err(|e| FleetError::new("episode service name", e))?;
    node.node
        .service_builder(&name)
        .publish_subscribe::<[u64]>()
        .user_header::<EpisodeHeader>()
        .enable_safe_overflow(false)
        .history_size(0)
        .subscriber_max_buffer_size(q.depth)
        .subscriber_max_borrowed_samples(q.held)
        .max_subscribers(2)
        .max_publishers(256)
        .max_nodes(260)
        .open_or_create()
        .map_err(|e| FleetError::new("opening the episode service", e))
}

/// A worker's end.
pub struct EpisodeSender {
    publisher: Publisher<ipc::Service, [u64], EpisodeHeader>,
    _service: EpisodeService,
    pub worker: u32,
    pub incarnation: u32,
    seq: u64,
}

impl EpisodeSender {
    pub fn new(
        node: &FleetNode,
        names: &ServiceNames,
        queue: EpisodeQueue,
        worker: u32,
        incarnation: u32,
    ) -> Result<Self> {
        let service = service(node, names, queue)?;
        let publisher = service
            .publisher_builder()
            .initial_max_slice_len(queue.max_words)
            .allocation_strategy(AllocationStrategy::Static)
            .backpressure_strategy(BackpressureStrategy::RetryUntilDelivered)
            .max_loaned_samples(queue.loans.max(1))
            .create()
            .map_err(|e| FleetError::new("creating the episode publisher", e))?;
        Ok(EpisodeSender {
            publisher,
            _service: service,
            worker,
            incarnation,
            seq: 0,
        })
    }

    /// Episodes sent so far.
    pub fn sent(&self) -> u64 {
        self.seq
    }

    /// Loans a sample for a record of `shape`, lets `fill` write the record in place and
    /// sends it with its checksum. Waits while the learner's queue is full.
    pub fn send(
        &mut self,
        shape: RecordShape,
        task: u64,
        weight_version: u64,
        fill: impl for<'a> FnOnce(RecordMut<'a>) -> Record<'a>,
    ) -> Result<EpisodeHeader> {
        self.send_with(shape, task, weight_version, true, fill)
    }

    /// Sends the records of several tasks filled together (a chunk): `fill` gets one
    /// loaned sample per `(shape, task)` and returns each record's steps; the samples go
    /// out in order, each with its sequence number and checksum.
    pub fn send_chunk(
        &mut self,
        tasks: &[(RecordShape, u64)],
        weight_version: u64,
        fill: impl for<'a> FnOnce(Vec<RecordMut<'a>>) -> Vec<usize>,
    ) -> Result<Vec<EpisodeHeader>> {
        let mut samples = Vec::with_capacity(tasks.len());
        for (shape, _) in tasks {
            samples.push(self.loan(*shape)?);
        }
        let records = samples
            .iter_mut()
            .zip(tasks)
            .map(|(sample, (shape, _))| RecordMut::new(*shape, sample.payload_mut()))
            .collect();
        let steps = fill(records);
        samples
            .into_iter()
            .zip(tasks)
            .zip(steps)
            .map(|((sample, &(shape, task)), steps)| {
                self.publish(sample, shape, task, weight_version, steps, true)
            })
            .collect()
    }

    /// [`Self::send`], with the checksum (one pass over the payload) only when `checked`.
    pub fn send_with(
        &mut self,
        shape: RecordShape,
        task: u64,
        weight_version: u64,
        checked: bool,
        fill: impl for<'a> FnOnce(RecordMut<'a>) -> Record<'a>,
    ) -> Result<EpisodeHeader> {
        let mut sample = self.loan(shape)?;
        let steps = fill(RecordMut::new(shape, sample.payload_mut())).steps;
        self.publish(sample, shape, task, weight_version, steps, checked)
    }

    fn loan(&self, shape: RecordShape) -> Result<EpisodeSample> {
        self.publisher
            .loan_slice(shape.words())
            .map_err(|e| FleetError::new("loaning an episode sample", e))
    }

    /// Heads a filled sample with the next sequence number (and its checksum when
    /// `checked`) and sends it.
    fn publish(
        &mut self,
        mut sample: EpisodeSample,
        shape: RecordShape,
        task: u64,
        weight_version: u64,
        steps: usize,
        checked: bool,
    ) -> Result<EpisodeHeader> {
        let header = EpisodeHeader {
            checked: checked as u32,
            checksum: if checked {
                checksum(sample.payload())
            } else {
                0
            },
            ..EpisodeHeader::of(
                (self.worker, self.incarnation, self.seq),
                task,
                weight_version,
                shape,
                steps,
            )
        };
        *sample.user_header_mut() = header;
        sample
            .send()
            .map_err(|e| FleetError::new("sending an episode", e))?;
        self.seq += 1;
        Ok(header)
    }
}

/// A loaned episode sample.
type EpisodeSample = iceoryx2::sample_mut::SampleMut<ipc::Service, [u64], EpisodeHeader>;

/// The learner's end.
pub struct EpisodeReceiver {
    subscriber: Subscriber<ipc::Service, [u64], EpisodeHeader>,
    _service: EpisodeService,
}

/// A received episode: the sample stays borrowed (and its memory valid) while this lives.
pub struct ReceivedEpisode {
    sample: Sample<ipc::Service, [u64], EpisodeHeader>,
}

impl ReceivedEpisode {
    pub fn header(&self) -> &EpisodeHeader {
        self.sample.user_header()
    }

    /// The payload matches its shape and (when the sender set one) its checksum.
    pub fn is_intact(&self) -> bool {
        let h = self.header();
        let words = self.sample.payload();
        words.len() == h.shape().words()
            && h.steps <= h.steps_cap
            && (h.checked == 0 || checksum(words) == h.checksum)
    }

    /// The payload as it lies in shared memory.
    pub fn words(&self) -> &[u64] {
        self.sample.payload()
    }

    /// The record, read where it lies in shared memory. Check [`Self::is_intact`] first.
    pub fn record(&self) -> Record<'_> {
        let h = self.header();
        Record::new(h.shape(), h.steps as usize, self.sample.payload())
    }
}

impl EpisodeReceiver {
    pub fn new(node: &FleetNode, names: &ServiceNames, queue: EpisodeQueue) -> Result<Self> {
        let service = service(node, names, queue)?;
        let subscriber = service
            .subscriber_builder()
            .buffer_size(queue.depth)
            .create()
            .map_err(|e| FleetError::new("creating the episode subscriber", e))?;
        Ok(EpisodeReceiver {
            subscriber,
            _service: service,
        })
    }

    /// The next episode in the queue, if any.
    pub fn receive(&self) -> Result<Option<ReceivedEpisode>> {
        self.subscriber
            .receive()
            .map(|s| s.map(|sample| ReceivedEpisode { sample }))
            .map_err(|e| FleetError::new("receiving an episode", e))
    }
}
