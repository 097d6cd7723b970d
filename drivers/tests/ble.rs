#![cfg(feature = "mock")]
//! BLE insoles: the profile's frame byte for byte and under arbitrary input,
//! and the driver against a mocked transport (decoding, reconnection,
//! reordering, duplicates, malformed frames, nothing found).

use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

use glam::{Vec2, Vec3};
use proptest::prelude::*;
use underfoot_drivers::ble::profile::{SAMPLE_CHARACTERISTIC_UUID, SERVICE_UUID};
use underfoot_drivers::ble::{
    Backoff, BleConfig, BleError, BleInsoleDriver, BtleplugTransport, FRAME_LEN, FrameError,
    InsoleFrame, MockBleTransport, NotificationStream, PeripheralInfo, ScanFilter, Uuid,
};
use underfoot_drivers::{Arrival, Counters, InsoleSample, Side};

const EXAMPLE_BYTES: [u8; FRAME_LEN] = [
    0x01, 0x01, 0x04, 0x03, 0x02, 0x01, 0x0d, 0x0c, 0x0b, 0x0a, 0x00, 0x00, 0x01, 0x00, 0x02, 0x00,
    0x03, 0x00, 0x04, 0x00, 0x05, 0x00, 0x06, 0x00, 0x07, 0x00, 0x08, 0x00, 0x09, 0x00, 0x0a, 0x00,
    0x0b, 0x00, 0x0c, 0x00, 0x0d, 0x00, 0x0e, 0x00, 0x0f, 0x00, 0x00, 0x08, 0x00, 0xf8, 0x01, 0x00,
    0x64, 0x00, 0xff, 0xff, 0x00, 0x00, 0xbc, 0x02, 0x2e, 0xfb, 0x88, 0x13, 0x7e, 0xb6,
];

fn example_frame() -> InsoleFrame {
    InsoleFrame {
        side: Side::Right,
        sequence: 0x0102_0304,
        device_ticks: 0x0A0B_0C0D,
        pressure_quarter_n_cm2: std::array::from_fn(|i| i as u16),
        acceleration: [2048, -2048, 1],
        angular_rate: [100, -1, 0],
        total_force_n: 700,
        cop: [-1234, 5000],
    }
}

#[test]
fn ble_encode_writes_the_documented_bytes() {
    assert_eq!(example_frame().encode(), EXAMPLE_BYTES);
    assert_eq!(InsoleFrame::decode(&EXAMPLE_BYTES), Ok(example_frame()));
}

#[test]
fn ble_decoded_units_are_the_profiles() {
    let s = example_frame().to_sample(1.5);
    let mut p = [0.0f32; 16];
    for (i, v) in p.iter_mut().enumerate() {
        *v = i as f32 * 0.25;
    }
    assert_eq!(
        s,
        InsoleSample {
            side: Side::Right,
            device_time_s: 1.5,
            pressure_n_cm2: p,
            acceleration_g: Vec3::new(1.0, -1.0, 1.0 / 2048.0),
            angular_rate_dps: Vec3::new(100.0 * 0.07, -0.07, 0.0),
            total_force_n: 700.0,
            cop: Vec2::new(-1234.0 * 1e-4, 5000.0 * 1e-4),
        }
    );
    assert_eq!(example_frame().device_time_s(), 168496141.0 * 1e-4);
}

#[test]
fn ble_wrong_length_bad_check_version_and_side_are_errors() {
    assert_eq!(
        InsoleFrame::decode(&EXAMPLE_BYTES[..20]),
        Err(FrameError::WrongLength {
            len: 20,
            expected: 62
        })
    );
    let mut b = EXAMPLE_BYTES;
    b[10] ^= 1;
    assert!(matches!(
        InsoleFrame::decode(&b),
        Err(FrameError::BadCheck { .. })
    ));
    let mut f = example_frame().encode();
    f[0] = 2;
    let crc = underfoot_drivers::ble::profile::crc16_ccitt_false(&f[..60]);
    f[60..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(InsoleFrame::decode(&f), Err(FrameError::UnknownVersion(2)));
    f[0] = 1;
    f[1] = 7;
    let crc = underfoot_drivers::ble::profile::crc16_ccitt_false(&f[..60]);
    f[60..].copy_from_slice(&crc.to_le_bytes());
    assert_eq!(InsoleFrame::decode(&f), Err(FrameError::BadSide(7)));
}

fn any_frame() -> impl Strategy<Value = InsoleFrame> {
    (
        any::<bool>(),
        any::<u32>(),
        any::<u32>(),
        any::<[u16; 16]>(),
        any::<[i16; 3]>(),
        any::<[i16; 3]>(),
        any::<u16>(),
        any::<[i16; 2]>(),
    )
        .prop_map(
            |(right, sequence, device_ticks, p, a, w, f, cop)| InsoleFrame {
                side: if right { Side::Right } else { Side::Left },
                sequence,
                device_ticks,
                pressure_quarter_n_cm2: p,
                acceleration: a,
                angular_rate: w,
                total_force_n: f,
                cop,
            },
        )
}

proptest! {
    #[test]
    fn ble_decode_inverts_encode(f in any_frame()) {
        prop_assert_eq!(InsoleFrame::decode(&f.encode()), Ok(f));
        // And the physical round trip is exact too: every step is representable.
        let s = f.to_sample(f.device_time_s());
        prop_assert_eq!(InsoleFrame::from_sample(&s, f.sequence), f);
    }

    #[test]
    fn ble_any_prefix_is_an_error(f in any_frame(), cut in 0usize..FRAME_LEN) {
        let b = f.encode();
        prop_assert!(
            matches!(InsoleFrame::decode(&b[..cut]), Err(FrameError::WrongLength { .. })),
            "prefix was accepted"
        );
    }

    #[test]
    fn ble_any_bit_flip_is_an_error(f in any_frame(), bit in 0usize..FRAME_LEN * 8) {
        let mut b = f.encode();
        b[bit / 8] ^= 1 << (bit % 8);
        prop_assert!(InsoleFrame::decode(&b).is_err());
    }

    #[test]
    fn ble_longer_frames_are_errors(f in any_frame(), extra in proptest::collection::vec(any::<u8>(), 1..40)) {
        let mut b = f.encode().to_vec();
        b.extend(extra);
        let is_wrong_length = matches!(InsoleFrame::decode(&b), Err(FrameError::WrongLength { .. }));
        prop_assert!(is_wrong_length);
    }

    #[test]
    fn ble_arbitrary_bytes_never_panic(b in proptest::collection::vec(any::<u8>(), 0..80)) {
        let _ = InsoleFrame::decode(&b);
    }

    #[test]
    fn ble_from_sample_never_panics(v in any::<[f32; 8]>(), t in any::<f64>()) {
        let s = InsoleSample {
            side: Side::Left,
            device_time_s: t,
            pressure_n_cm2: [v[0]; 16],
            acceleration_g: Vec3::new(v[1], v[2], v[3]),
            angular_rate_dps: Vec3::new(v[4], v[5], v[6]),
            total_force_n: v[7],
            cop: Vec2::new(v[0], v[1]),
        };
        let f = InsoleFrame::from_sample(&s, 0);
        prop_assert_eq!(InsoleFrame::decode(&f.encode()), Ok(f));
    }
}

// ---- driver against a mocked transport ----

const ID: &str = "/org/bluez/hci0/dev_00_11_22_33_44_55";

fn insole() -> PeripheralInfo {
    PeripheralInfo {
        id: ID.into(),
        name: Some("underfoot-insole-L-0001".into()),
        services: vec![Uuid::from_u128(SERVICE_UUID)],
    }
}

/// A left frame whose values all derive from `seq`.
fn frame(seq: u32) -> InsoleFrame {
    InsoleFrame {
        side: Side::Left,
        sequence: seq,
        device_ticks: 1000 + 100 * seq,
        pressure_quarter_n_cm2: std::array::from_fn(|i| (i as u16) * 4 + seq as u16),
        acceleration: [0, 0, -2048],
        angular_rate: [seq as i16, 0, -(seq as i16)],
        total_force_n: 300 + seq as u16,
        cop: [100, -100],
    }
}

/// A closed stream holding these notifications: the link is lost after them.
fn stream(notifications: Vec<Vec<u8>>) -> NotificationStream {
    let (tx, rx) = tokio::sync::mpsc::channel(notifications.len().max(1));
    for n in notifications {
        tx.try_send(n).expect("capacity");
    }
    rx
}

fn frames(seqs: &[u32]) -> Vec<Vec<u8>> {
    seqs.iter().map(|&s| frame(s).encode().to_vec()).collect()
}

fn config(max_reconnects: u32) -> BleConfig {
    BleConfig {
        backoff: Backoff {
            initial: Duration::from_millis(1),
            max: Duration::from_millis(4),
            factor: 2.0,
        },
        max_reconnects: Some(max_reconnects),
        scan_timeout: Duration::from_millis(10),
        ..BleConfig::default()
    }
}

/// A transport that finds the insole on the first `findable` scans, and
/// hands out `streams` one per subscription.
fn transport(findable: usize, streams: Vec<NotificationStream>) -> MockBleTransport {
    let mut t = MockBleTransport::new();
    let scans = Arc::new(Mutex::new(0usize));
    t.expect_scan()
        .withf(|f, _| *f == ScanFilter::underfoot())
        .returning(move |_, _| {
            let mut n = scans.lock().unwrap();
            *n += 1;
            Ok(if *n <= findable {
                vec![insole()]
            } else {
                vec![]
            })
        });
    let connects = streams.len();
    t.expect_connect()
        .withf(|id| id == ID)
        .times(connects)
        .returning(|_| Ok(()));
    let mut streams: VecDeque<_> = streams.into();
    t.expect_subscribe()
        .withf(|id, c| id == ID && *c == Uuid::from_u128(SAMPLE_CHARACTERISTIC_UUID))
        .times(connects)
        .returning(move |_, _| {
            streams
                .pop_front()
                .ok_or(BleError::Bluetooth("no more".into()))
        });
    t.expect_disconnect().returning(|_| Ok(()));
    t
}

/// Every delivered sample, and the error that ended the run.
async fn drain(
    d: &mut BleInsoleDriver<MockBleTransport>,
) -> (Vec<underfoot_drivers::ble::BleSample>, BleError) {
    let mut out = Vec::new();
    loop {
        match tokio::time::timeout(Duration::from_secs(5), d.next()).await {
            Ok(Some(Ok(s))) => out.push(s),
            Ok(Some(Err(e))) => {
                assert!(d.next().await.is_none(), "the driver ends after giving up");
                return (out, e);
            }
            Ok(None) => panic!("ended without an error"),
            Err(_) => panic!("driver hung"),
        }
    }
}

#[tokio::test]
async fn ble_notifications_decode_to_the_expected_samples() {
    let t = transport(1, vec![stream(frames(&[7, 8]))]);
    let mut d = BleInsoleDriver::new(t, config(0));
    let (got, end) = drain(&mut d).await;
    assert!(matches!(
        end,
        BleError::ReconnectsExhausted { attempts: 0, .. }
    ));
    assert_eq!(got.len(), 2);
    let s = &got[0];
    assert_eq!(s.raw, frame(7).encode().to_vec());
    assert_eq!((s.sequence, s.arrival), (7, Arrival::InOrder));
    assert_eq!(s.peripheral, ID);
    assert_eq!(s.stamped.stamp.device_time_s, Some(1700.0 * 1e-4));
    let mut p = [0.0f32; 16];
    for (i, v) in p.iter_mut().enumerate() {
        *v = (i as f32 * 4.0 + 7.0) * 0.25;
    }
    assert_eq!(
        s.stamped.sample,
        InsoleSample {
            side: Side::Left,
            device_time_s: 1700.0 * 1e-4,
            pressure_n_cm2: p,
            acceleration_g: Vec3::new(0.0, 0.0, -1.0),
            angular_rate_dps: Vec3::new(7.0 * 0.07, 0.0, -7.0 * 0.07),
            total_force_n: 307.0,
            cop: Vec2::new(100.0 * 1e-4, -100.0 * 1e-4),
        }
    );
    assert_eq!(got[1].stamped.sample.total_force_n, 308.0);
    assert!(got[1].stamped.stamp.host_time_s >= s.stamped.stamp.host_time_s);
    assert_eq!(
        d.counters(),
        Counters {
            received: 2,
            ..Counters::default()
        }
    );
}

#[tokio::test]
async fn ble_a_lost_link_reconnects_and_counts_what_it_missed() {
    let t = transport(2, vec![stream(frames(&[0, 1, 2])), stream(frames(&[5, 6]))]);
    let mut d = BleInsoleDriver::new(t, config(2));
    let (got, end) = drain(&mut d).await;
    let seqs: Vec<u64> = got.iter().map(|s| s.sequence).collect();
    assert_eq!(seqs, vec![0, 1, 2, 5, 6]);
    assert_eq!(got[3].arrival, Arrival::Gap(2));
    assert_eq!(d.reconnects(), 1);
    assert_eq!(
        d.counters(),
        Counters {
            received: 5,
            lost: 2,
            ..Counters::default()
        }
    );
    // After the second loss the insole is gone: two attempts, then the end.
    match end {
        BleError::ReconnectsExhausted { attempts, last } => {
            assert_eq!(attempts, 2);
            assert!(last.contains("no insole found"), "{last}");
        }
        e => panic!("{e}"),
    }
}

#[tokio::test]
async fn ble_reordered_and_duplicated_notifications_are_counted_exactly() {
    let t = transport(1, vec![stream(frames(&[0, 1, 3, 2, 2, 4, 4, 5]))]);
    let mut d = BleInsoleDriver::new(t, config(0));
    let (got, _) = drain(&mut d).await;
    let seqs: Vec<(u64, Arrival)> = got.iter().map(|s| (s.sequence, s.arrival)).collect();
    assert_eq!(
        seqs,
        vec![
            (0, Arrival::InOrder),
            (1, Arrival::InOrder),
            (3, Arrival::Gap(1)),
            (2, Arrival::Late),
            (4, Arrival::InOrder),
            (5, Arrival::InOrder),
        ]
    );
    assert_eq!(
        d.counters(),
        Counters {
            received: 8,
            lost: 0,
            out_of_order: 1,
            duplicated: 2,
            malformed: 0
        }
    );
}

#[tokio::test]
async fn ble_short_long_and_corrupted_frames_are_malformed() {
    let good = frames(&[0, 1, 2]);
    let mut flipped = frame(9).encode().to_vec();
    flipped[30] ^= 0x10;
    let truncated = good[1][..20].to_vec(); // what an ATT MTU of 23 would deliver
    let mut long = good[1].clone();
    long.push(0);
    let notes = vec![
        good[0].clone(),
        truncated,
        flipped,
        long,
        vec![],
        good[1].clone(),
        good[2].clone(),
    ];
    let t = transport(1, vec![stream(notes)]);
    let mut d = BleInsoleDriver::new(t, config(0));
    let (got, _) = drain(&mut d).await;
    assert_eq!(got.len(), 3);
    assert_eq!(
        d.counters(),
        Counters {
            received: 3,
            malformed: 4,
            ..Counters::default()
        }
    );
}

#[tokio::test]
async fn ble_silence_counts_as_a_lost_link() {
    // The first stream stays open but says nothing after frame 0.
    let (tx, rx) = tokio::sync::mpsc::channel(4);
    tx.try_send(frame(0).encode().to_vec()).expect("capacity");
    let t = transport(2, vec![rx, stream(frames(&[1]))]);
    let mut c = config(0);
    c.max_reconnects = Some(1);
    c.silence_timeout = Some(Duration::from_millis(30));
    let mut d = BleInsoleDriver::new(t, c);
    let (got, _) = drain(&mut d).await;
    assert_eq!(got.len(), 2);
    assert_eq!(d.reconnects(), 1);
    drop(tx);
}

#[tokio::test]
async fn ble_finding_nothing_is_a_clear_error() {
    let t = transport(0, vec![]);
    let mut d = BleInsoleDriver::new(t, config(3));
    let e = d
        .next()
        .await
        .expect("an answer")
        .expect_err("nothing to find");
    assert!(matches!(e, BleError::NotFound { .. }), "{e:?}");
    let msg = e.to_string();
    assert!(
        msg.contains("no insole found") && msg.contains(&Uuid::from_u128(SERVICE_UUID).to_string()),
        "{msg}"
    );
    // The first connection is not a reconnection: asking again scans again.
    assert!(matches!(
        d.next().await,
        Some(Err(BleError::NotFound { .. }))
    ));
    assert_eq!(d.counters(), Counters::default());
}

#[tokio::test]
async fn ble_scan_by_name_reaches_the_transport() {
    let mut t = MockBleTransport::new();
    t.expect_scan()
        .withf(|f, timeout| {
            f.name.as_deref() == Some("underfoot-insole-R")
                && f.service.is_none()
                && *timeout == Duration::from_millis(10)
        })
        .times(1)
        .returning(|_, _| Ok(vec![]));
    let mut c = config(0);
    c.filter = ScanFilter {
        name: Some("underfoot-insole-R".into()),
        service: None,
    };
    let mut d = BleInsoleDriver::new(t, c);
    let e = d.next().await.unwrap().unwrap_err();
    assert!(e.to_string().contains("underfoot-insole-R"), "{e}");
}

#[test]
fn ble_scan_filters_match_name_prefix_and_service() {
    let p = insole();
    assert!(ScanFilter::default().matches(&p));
    assert!(ScanFilter::underfoot().matches(&p));
    let by_name = |n: &str| ScanFilter {
        name: Some(n.into()),
        service: None,
    };
    assert!(by_name("underfoot-insole-L").matches(&p));
    assert!(!by_name("underfoot-insole-R").matches(&p));
    let other = ScanFilter {
        name: None,
        service: Some(Uuid::from_u128(1)),
    };
    assert!(!other.matches(&p));
    assert!(!by_name("x").matches(&PeripheralInfo::default()));
}

/// On a machine without a D-Bus system bus (CI) this is the typed error; with
/// a bus but no BlueZ or no adapter, the other; with hardware, a transport.
/// Either way promptly and without a panic.
#[tokio::test]
async fn ble_btleplug_transport_opens_or_says_why_not() {
    match tokio::time::timeout(Duration::from_secs(20), BtleplugTransport::new()).await {
        Err(_) => panic!("BtleplugTransport::new hung"),
        Ok(Ok(_)) => {}
        Ok(Err(e @ (BleError::NoSystemBus(_) | BleError::NoAdapter(_)))) => {
            let msg = e.to_string();
            eprintln!("BtleplugTransport::new: {msg}");
            assert!(
                msg.contains("no D-Bus system bus (is BlueZ running?)")
                    || msg.contains("no Bluetooth adapter"),
                "{msg}"
            );
        }
        Ok(Err(e)) => panic!("unexpected error: {e}"),
    }
}
