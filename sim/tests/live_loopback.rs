//! The simulator's MVN and OpenGo emitters against the drivers' receivers on
//! 127.0.0.1: no loss at 240 Hz from five suits, TCP with fragmented finger
//! poses, and injected loss, swaps, duplicates and garbage counted exactly.

use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use underfoot_drivers::mvn_stream::{Body, MessageType, MvnReceiver, SegmentKind, Transport};
use underfoot_drivers::opengo::{OpenGoReceiver, UdpLayout};
use underfoot_drivers::{Counters, HostClock};
use underfoot_sim::stream::opengo::export_row;
use underfoot_sim::stream::{
    EmitterReport, Impairments, MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo,
};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};

fn take(seconds: f64) -> Take {
    let mut rng = ChaCha8Rng::seed_from_u64(5);
    let subject = random_subject(&mut rng, "S1");
    Take::new(
        &subject,
        "walk",
        &TakeConfig::new(Activity::Walk, seconds),
        5,
    )
}

fn runtime() -> tokio::runtime::Runtime {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(1)
        .enable_all()
        .build()
        .unwrap()
}

fn local() -> SocketAddr {
    "127.0.0.1:0".parse().unwrap()
}

/// Receives MVN messages until the emitter is done and the line is quiet.
async fn receive_mvn(
    rx: &mut MvnReceiver,
    emitter: std::thread::JoinHandle<EmitterReport>,
) -> (
    Vec<underfoot_drivers::mvn_stream::MvnPacket>,
    EmitterReport,
    Counters,
) {
    let mut got = Vec::new();
    loop {
        match tokio::time::timeout(Duration::from_millis(300), rx.next()).await {
            Ok(p) => got.push(p.unwrap().sample),
            Err(_) if emitter.is_finished() => break,
            Err(_) => {}
        }
    }
    (got, emitter.join().unwrap(), rx.counters())
}

#[test]
fn five_suits_at_240_hz_over_udp_lose_nothing() {
    let take = take(5.0);
    runtime().block_on(async {
        let mut rx = MvnReceiver::bind(local(), Transport::Udp, HostClock::new())
            .await
            .unwrap();
        let mut cfg = MvnEmitterConfig::new(rx.local_addr());
        cfg.senders = 5;
        cfg.seconds = Some(2.0);
        let emitter =
            std::thread::spawn(move || emit_mvn(&take, &cfg, &AtomicBool::new(false)).unwrap());
        let (got, report, c) = receive_mvn(&mut rx, emitter).await;
        assert_eq!(report.samples, 480);
        let poses: Vec<_> = got
            .iter()
            .filter(|p| p.header.message_type == MessageType::PoseQuaternion)
            .collect();
        assert_eq!(poses.len(), 5 * 480);
        assert_eq!(
            (c.lost, c.out_of_order, c.duplicated, c.malformed),
            (0, 0, 0, 0)
        );
        let Body::PoseQuaternion(items) = &poses[0].body else {
            unreachable!()
        };
        assert_eq!(items.len(), 23);
        // The pelvis at hip height, unit quaternions.
        assert!(items[0].position_m[2] > 0.7 && items[0].position_m[2] < 1.2);
        for it in items {
            let q = it.orientation_wxyz;
            let n = (q[0] * q[0] + q[1] * q[1] + q[2] * q[2] + q[3] * q[3]).sqrt();
            assert!((n - 1.0).abs() < 1e-5);
        }
        let time_codes = got
            .iter()
            .filter(|p| matches!(&p.body, Body::TimeCode(t) if t == "00:00:01.000"))
            .count();
        assert_eq!(time_codes, 5);
        assert!(
            got.iter()
                .any(|p| matches!(&p.body, Body::Scale(s) if s.segments.len() == 23))
        );
    });
}

#[test]
fn tcp_carries_fragmented_finger_poses_and_the_extra_messages() {
    let take = take(5.0);
    runtime().block_on(async {
        let mut rx = MvnReceiver::bind(local(), Transport::Tcp, HostClock::new())
            .await
            .unwrap();
        let mut cfg = MvnEmitterConfig::new(rx.local_addr());
        cfg.transport = Transport::Tcp;
        cfg.senders = 2;
        cfg.seconds = Some(1.0);
        cfg.speed = 4.0;
        cfg.fingers = true;
        cfg.extras.linear = true;
        cfg.extras.angular = true;
        cfg.extras.centre_of_mass = true;
        // 63 items of 32 bytes: two fragments each.
        cfg.max_payload = 1400;
        let emitter =
            std::thread::spawn(move || emit_mvn(&take, &cfg, &AtomicBool::new(false)).unwrap());
        let (got, report, c) = receive_mvn(&mut rx, emitter).await;
        assert_eq!(report.samples, 240);
        let count = |t: MessageType| got.iter().filter(|p| p.header.message_type == t).count();
        assert_eq!(count(MessageType::PoseQuaternion), 480);
        assert_eq!(count(MessageType::LinearKinematics), 480);
        assert_eq!(count(MessageType::AngularKinematics), 480);
        assert_eq!(count(MessageType::CentreOfMass), 480);
        assert_eq!((c.lost, c.malformed), (0, 0));
        let pose = got
            .iter()
            .find(|p| p.header.message_type == MessageType::PoseQuaternion)
            .unwrap();
        let Body::PoseQuaternion(items) = &pose.body else {
            unreachable!()
        };
        assert_eq!(items.len(), 63);
        assert_eq!(pose.header.segment_kind(30), SegmentKind::LeftFinger);
        assert_eq!(pose.header.segment_kind(50), SegmentKind::RightFinger);
        // A left finger follows the left hand (segment 15).
        assert_eq!(items[30].position_m, items[14].position_m);
        let com = got
            .iter()
            .find_map(|p| match &p.body {
                Body::CentreOfMass(c) => Some(*c),
                _ => None,
            })
            .unwrap();
        assert!(com.velocity_m_s.is_some() && com.acceleration_m_s2.is_some());
    });
}

#[test]
fn injected_faults_are_counted_exactly_over_udp_and_tcp() {
    for transport in [Transport::Udp, Transport::Tcp] {
        let take = take(5.0);
        runtime().block_on(async {
            let mut rx = MvnReceiver::bind(local(), transport, HostClock::new())
                .await
                .unwrap();
            let mut cfg = MvnEmitterConfig::new(rx.local_addr());
            cfg.transport = transport;
            cfg.seconds = Some(4.0);
            cfg.speed = 4.0;
            cfg.impair = Impairments {
                loss: 0.03,
                reorder: 0.03,
                duplicate: 0.03,
                garbage: 0.01,
                seed: 3,
            };
            let emitter =
                std::thread::spawn(move || emit_mvn(&take, &cfg, &AtomicBool::new(false)).unwrap());
            let (_, report, c) = receive_mvn(&mut rx, emitter).await;
            let i = report.injected;
            assert!(
                i.dropped > 10 && i.reordered > 10 && i.duplicated > 10 && i.garbage > 5,
                "{i:?}"
            );
            assert_eq!(c.lost, i.dropped, "{transport:?}: {c:?} vs {i:?}");
            assert_eq!(c.out_of_order, i.reordered, "{transport:?}");
            assert_eq!(c.duplicated, i.duplicated, "{transport:?}");
            assert_eq!(c.malformed, i.garbage, "{transport:?}");
        });
    }
}

#[test]
fn opengo_datagrams_arrive_with_their_values_and_faults_counted() {
    let take = take(5.0);
    let export = take.opengo();
    runtime().block_on(async {
        let mut rx =
            OpenGoReceiver::bind(local(), UdpLayout::all_channels(), 100.0, HostClock::new())
                .await
                .unwrap();
        let mut cfg = OpenGoEmitterConfig::new(rx.local_addr().unwrap());
        cfg.seconds = Some(5.0);
        cfg.speed = 5.0;
        cfg.impair = Impairments {
            loss: 0.02,
            reorder: 0.02,
            duplicate: 0.02,
            garbage: 0.01,
            seed: 9,
        };
        let emitter =
            std::thread::spawn(move || emit_opengo(&take, &cfg, &AtomicBool::new(false)).unwrap());
        let mut got = Vec::new();
        loop {
            match tokio::time::timeout(Duration::from_millis(300), rx.next()).await {
                Ok(s) => got.push(s.unwrap()),
                Err(_) if emitter.is_finished() => break,
                Err(_) => {}
            }
        }
        let report = emitter.join().unwrap();
        let c = rx.counters();
        let i = report.injected;
        assert!(
            i.dropped > 3 && i.reordered > 3 && i.duplicated > 3,
            "{i:?}"
        );
        assert_eq!(c.lost, i.dropped);
        assert_eq!(c.out_of_order, i.reordered);
        assert_eq!(c.duplicated, i.duplicated);
        assert_eq!(c.malformed, i.garbage);
        // Values as the app would send them: Moticon's decimals.
        let first = &got[0];
        let row = export_row(&export, 0);
        assert_eq!(first.sample.time_s, (row.time_s * 1000.0).round() / 1000.0);
        assert_eq!(first.stamp.device_time_s, Some(first.sample.time_s));
        for k in 0..16 {
            let (a, b) = (
                first.sample.right.pressure_n_cm2[k],
                row.right.pressure_n_cm2[k],
            );
            assert!(
                (a.is_nan() && b.is_nan()) || (a - b).abs() <= 0.005,
                "cell {k}: {a} vs {b}"
            );
        }
    });
}

#[test]
fn faults_on_fragmented_messages_of_two_characters_are_counted_exactly() {
    let take = take(5.0);
    runtime().block_on(async {
        let mut rx = MvnReceiver::bind(local(), Transport::Udp, HostClock::new())
            .await
            .unwrap();
        let mut cfg = MvnEmitterConfig::new(rx.local_addr());
        cfg.seconds = Some(3.0);
        cfg.speed = 4.0;
        cfg.characters_per_sender = 2;
        // 63 items: every pose in two fragments.
        cfg.fingers = true;
        cfg.max_payload = 1400;
        cfg.impair = Impairments {
            loss: 0.03,
            reorder: 0.03,
            duplicate: 0.03,
            garbage: 0.01,
            seed: 8,
        };
        let emitter =
            std::thread::spawn(move || emit_mvn(&take, &cfg, &AtomicBool::new(false)).unwrap());
        let (got, report, c) = receive_mvn(&mut rx, emitter).await;
        let i = report.injected;
        assert!(
            i.dropped > 10 && i.reordered > 10 && i.duplicated > 10,
            "{i:?}"
        );
        assert_eq!(c.lost, i.dropped, "{c:?} vs {i:?}");
        assert_eq!(c.out_of_order, i.reordered);
        assert_eq!(c.duplicated, i.duplicated);
        assert_eq!(c.malformed, i.garbage);
        // Both characters' poses arrive whole.
        for character in 0..2 {
            let poses = got
                .iter()
                .filter(|p| {
                    p.header.character == character
                        && p.header.message_type == MessageType::PoseQuaternion
                })
                .count();
            assert!(poses > 600, "character {character}: {poses}");
        }
    });
}

#[test]
fn the_receivers_are_also_streams() {
    use futures_util::StreamExt;
    let take = take(5.0);
    runtime().block_on(async {
        let rx = MvnReceiver::bind(local(), Transport::Udp, HostClock::new())
            .await
            .unwrap();
        let og = OpenGoReceiver::bind(local(), UdpLayout::all_channels(), 100.0, HostClock::new())
            .await
            .unwrap();
        let mut mcfg = MvnEmitterConfig::new(rx.local_addr());
        mcfg.seconds = Some(1.0);
        mcfg.speed = 4.0;
        let mut ocfg = OpenGoEmitterConfig::new(og.local_addr().unwrap());
        ocfg.seconds = Some(1.0);
        ocfg.speed = 4.0;
        let mvn = rx.into_stream();
        let opengo = og.into_stream();
        let take = std::sync::Arc::new(take);
        let t2 = take.clone();
        let e1 =
            std::thread::spawn(move || emit_mvn(&take, &mcfg, &AtomicBool::new(false)).unwrap());
        let e2 =
            std::thread::spawn(move || emit_opengo(&t2, &ocfg, &AtomicBool::new(false)).unwrap());
        let poses: Vec<_> = mvn
            .filter(|p| {
                std::future::ready(
                    p.as_ref().unwrap().sample.header.message_type == MessageType::PoseQuaternion,
                )
            })
            .take(120)
            .collect()
            .await;
        let rows: Vec<_> = opengo.take(50).collect().await;
        e1.join().unwrap();
        e2.join().unwrap();
        assert_eq!(poses.len(), 120);
        // In order from the first frame (one sender, loopback).
        assert_eq!(poses[0].as_ref().unwrap().sample.header.sample_counter, 0);
        assert!(poses[119].as_ref().unwrap().sample.header.sample_counter >= 119);
        assert_eq!(rows.len(), 50);
        assert!(rows.iter().all(|r| r.is_ok()));
    });
}
