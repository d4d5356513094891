//! The services in one process: episodes of several shapes arrive whole and in order (one
//! at a time or a chunk filled together), the newest weights win, heartbeats arrive.

use uav_fleet::{
    EpisodeQueue, EpisodeReceiver, EpisodeSender, FleetNode, Heartbeat, HeartbeatReceiver,
    HeartbeatSender, ServiceNames, WeightsHeader, WeightsReceiver, WeightsSender,
};
use uav_model::sim::RecordShape;

fn names(test: &str) -> ServiceNames {
    ServiceNames::of(&format!("test-{test}-{}", std::process::id()))
}

#[test]
fn episodes_of_several_shapes_arrive_whole_and_in_order() {
    let names = names("episodes");
    let node = FleetNode::new("transport-test").unwrap();
    let shapes = [(3, 2, 10, 3), (7, 1, 50, 10), (1, 4, 5, 6)].map(|(t, r, u, v)| RecordShape {
        steps_cap: t,
        rollouts: r,
        n_uavs: u,
        n_targets: v,
    });
    let queue = EpisodeQueue {
        max_words: shapes.iter().map(RecordShape::words).max().unwrap(),
        depth: 4,
        held: 4,
        loans: 2,
    };
    let receiver = EpisodeReceiver::new(&node, &names, queue).unwrap();
    let mut sender = EpisodeSender::new(&node, &names, queue, 3, 1).unwrap();
    let fill = |k: usize, shape: &RecordShape, rec: &mut uav_model::sim::RecordMut| {
        for t in 0..shape.steps_cap {
            rec.features_mut(t).fill(k as f32 + t as f32);
            rec.step_mut(t).0.fill(t as i32);
        }
        rec.effectiveness_mut().fill(k as f64);
        shape.steps_cap - 1
    };
    // The first alone, the other two as one chunk filled together.
    sender
        .send(shapes[0], 100, 7, |mut rec| {
            let steps = fill(0, &shapes[0], &mut rec);
            rec.finish(steps)
        })
        .unwrap();
    let chunk = [(shapes[1], 101), (shapes[2], 102)];
    let headers = sender
        .send_chunk(&chunk, 7, |records| {
            records
                .into_iter()
                .enumerate()
                .map(|(i, mut rec)| fill(i + 1, &shapes[i + 1], &mut rec))
                .collect()
        })
        .unwrap();
    assert_eq!(headers.iter().map(|h| h.seq).collect::<Vec<_>>(), [1, 2]);
    assert_eq!(sender.sent(), 3);
    for (k, shape) in shapes.iter().enumerate() {
        let ep = receiver.receive().unwrap().expect("an episode");
        assert!(ep.is_intact());
        let h = *ep.header();
        assert_eq!(
            (h.worker, h.incarnation, h.seq, h.task, h.weight_version),
            (3, 1, k as u64, 100 + k as u64, 7)
        );
        assert_eq!(h.shape(), *shape);
        let rec = ep.record();
        assert_eq!(rec.steps, shape.steps_cap - 1);
        if rec.steps > 0 {
            assert_eq!(rec.features().unwrap()[0], k as f32);
            assert_eq!(
                *rec.features().unwrap().last().unwrap(),
                k as f32 + rec.steps as f32 - 1.0
            );
        }
        assert_eq!(
            rec.effectiveness(),
            vec![k as f64; shape.rollouts].as_slice()
        );
    }
    assert!(receiver.receive().unwrap().is_none());
}

#[test]
fn a_late_subscriber_gets_the_newest_weights_only() {
    let names = names("weights");
    let node = FleetNode::new("weights-test").unwrap();
    let sender = WeightsSender::new(&node, &names, 5).unwrap();
    let early = WeightsReceiver::new(&node, &names).unwrap();
    for version in 0..3u64 {
        let header = WeightsHeader {
            version,
            ..WeightsHeader::default()
        };
        sender.send(header, &[version as f32; 5]).unwrap();
    }
    let late = WeightsReceiver::new(&node, &names).unwrap();
    sender.update_connections().unwrap();
    for receiver in [&early, &late] {
        let w = receiver.latest().unwrap().expect("weights");
        assert!(w.is_intact());
        assert_eq!(w.header().version, 2);
        assert_eq!(w.weights(), &[2.0; 5]);
    }
    assert!(early.latest().unwrap().is_none());
}

#[test]
fn heartbeats_arrive() {
    let names = names("heartbeats");
    let node = FleetNode::new("heartbeat-test").unwrap();
    let receiver = HeartbeatReceiver::new(&node, &names).unwrap();
    let sender = HeartbeatSender::new(&node, &names).unwrap();
    sender
        .send(Heartbeat {
            slot: 2,
            episodes: 9,
            ..Heartbeat::default()
        })
        .unwrap();
    let beats = receiver.drain();
    assert_eq!(beats.len(), 1);
    assert_eq!(
        (beats[0].slot, beats[0].episodes, beats[0].pid),
        (2, 9, std::process::id())
    );
    assert!(beats[0].time_ms > 0);
}
