//! The export of a recorded take against the simulator's truth: a sim take is
//! played into a raw log as the MVN Network Streamer and the OpenGo app send it
//! (fragmented MVN messages, OpenGo text datagrams), a few datagrams are
//! dropped on purpose, and the exported MVNX and OpenGo files must hold exactly
//! what was sent, with the lost samples absent, and sync like the sim's own files.

use std::collections::{BTreeMap, BTreeSet};
use std::path::Path;

use underfoot_acquisition::config::SubjectConfig;
use underfoot_acquisition::export::{ExportOptions, export_take};
use underfoot_acquisition::manifest::{DeviceEntry, Manifest, TakeEntry, TakeStatus};
use underfoot_acquisition::rawlog::{ChannelSpec, LogOptions, RawLog, TAKE_METADATA, Times};
use underfoot_drivers::ble::InsoleFrame;
use underfoot_drivers::mvn_stream::{Body, Encoder, Header, MessageType};
use underfoot_drivers::mvnx::{Element, FrameType, read_mvnx};
use underfoot_drivers::opengo::{Quantity, UdpLayout, UdpSample, read_opengo};
use underfoot_drivers::underpressure::{read_subjects, write_subjects};
use underfoot_drivers::{SEGMENT_COUNT, Side, Subject};
use underfoot_sim::pose::Pose;
use underfoot_sim::session::session_subjects;
use underfoot_sim::stream::mvn::{frame_messages, scale_info, time_code};
use underfoot_sim::stream::opengo::export_row;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{SyncOptions, open_take, sync_take};

const TAKE: &str = "walk_1";
/// Small enough that every pose (23 x 32 bytes) and kinematics message
/// (23 x 40 bytes) is fragmented, as a real MTU-limited stream is.
const MAX_PAYLOAD: usize = 300;
/// Pose sample counters whose every fragment is dropped.
const DROPPED_POSES: [u32; 3] = [50, 51, 700];
/// A pose whose second fragment alone is dropped: it never completes.
const TORN_POSE: u32 = 900;
/// OpenGo rows (datagrams) dropped.
const DROPPED_ROWS: [usize; 3] = [120, 121, 480];

fn sim_take() -> Take {
    let subject = session_subjects(1, 11).remove(0);
    let mut config = TakeConfig::new(Activity::Walk, 4.0);
    // Skipped timestamps are the app's own gaps; this test drops its own rows.
    config.clock.skipped_timestamps = 0;
    config.clock.gaps_per_minute = 0.0;
    Take::new(&subject, TAKE, &config, 11)
}

/// What the test sent, for the assertions.
struct Sent {
    /// Per pose sample counter that was delivered whole: time code and poses.
    poses: BTreeMap<u32, (u32, Body, Body, Body)>,
    scale: Vec<(String, [f32; 3])>,
    /// Per OpenGo row: the datagram's values as the app sent them (parsed
    /// back from its text), or `None` when dropped.
    rows: Vec<Option<UdpSample>>,
    frames: u32,
}

struct Recording {
    subject: SubjectConfig,
    /// Extra raw datagrams written after the suit's (garbage, for the error test).
    garbage: Vec<Vec<u8>>,
    /// Write the scale (13) message at the first frame.
    scale: bool,
    /// Record the insoles as two BLE devices (left, right) instead of OpenGo.
    ble: bool,
}

/// BLE frames dropped on purpose, by each side's sequence number.
const DROPPED_BLE: [u32; 2] = [200, 201];

/// Records the sim take into `<dir>/walk_1.mcap` with its manifest.
fn record(dir: &Path, take: &Take, rec: &Recording) -> Sent {
    let layout = UdpLayout::all_channels();
    let layout_text: Vec<String> = layout.channels.iter().map(|c| c.to_string()).collect();
    let ble = |name: &str| ChannelSpec {
        device: name.into(),
        kind: "ble".into(),
        raw_encoding: "underfoot-ble-v1".into(),
        schema_name: "underfoot.BleInsoleSample".into(),
        schema_json: "{}".into(),
        metadata: BTreeMap::from([("rate_hz".into(), "100".into())]),
    };
    let mut devices = vec![
        ChannelSpec {
            device: "suit".into(),
            kind: "mvn".into(),
            raw_encoding: "mvn-mxtp".into(),
            schema_name: "underfoot.MvnPose".into(),
            schema_json: "{}".into(),
            metadata: BTreeMap::from([
                ("transport".into(), "udp".into()),
                ("listen".into(), "0.0.0.0:9763".into()),
            ]),
        },
        ChannelSpec {
            device: "insoles".into(),
            kind: "opengo".into(),
            raw_encoding: "opengo-udp-text".into(),
            schema_name: "underfoot.OpenGoSample".into(),
            schema_json: "{}".into(),
            metadata: BTreeMap::from([
                ("layout".into(), layout_text.join(",")),
                ("rate_hz".into(), "100".into()),
                ("listen".into(), "0.0.0.0:8888".into()),
            ]),
        },
    ];
    if rec.ble {
        devices.truncate(1);
        devices.push(ble("left"));
        devices.push(ble("right"));
    }
    let start = take.start.and_utc();
    let start_utc = start.to_rfc3339_opts(chrono::SecondsFormat::Millis, true);
    let start_ns = start.timestamp_nanos_opt().unwrap() as u64;
    let subject_json = serde_json::to_value(&rec.subject).unwrap();
    let meta = BTreeMap::from([
        ("take".to_string(), TAKE.to_string()),
        ("session".to_string(), "day1".to_string()),
        ("subject".to_string(), subject_json.to_string()),
        ("start_utc".to_string(), start_utc.clone()),
        ("config".to_string(), String::new()),
    ]);
    assert_eq!(meta.len(), 5, "{TAKE_METADATA} keys");
    let mut log = RawLog::create(
        &dir.join(format!("{TAKE}.mcap")),
        LogOptions::default(),
        &devices,
        meta,
    )
    .unwrap();

    // The suit, as sim's MVN emitter sends it: pose, time code, linear
    // kinematics and centre of mass per frame, the scale at the start.
    let rate = take.suit_rate_hz();
    let dt = (1.0 / rate) as f32;
    let frames = take.suit_frames as u32;
    let at = |i: i64| take.pose(i as f64 / rate);
    let mut window: [Pose; 3] = [at(-1), at(0), at(1)];
    let scale = scale_info(take);
    let mut encoder = Encoder::new();
    let mut sent = Sent {
        poses: BTreeMap::new(),
        scale: scale.segments.clone(),
        rows: Vec::new(),
        frames,
    };
    for i in 0..frames {
        let t = f64::from(i) / rate;
        let time_ms = (t * 1000.0).round() as u32;
        let m = frame_messages(&window, dt, false);
        let mut bodies = vec![
            m.pose.clone(),
            Body::TimeCode(time_code(t)),
            m.linear.clone(),
            m.com.clone(),
        ];
        if i == 0 && rec.scale {
            bodies.push(Body::Scale(scale.clone()));
        }
        let log_ns = start_ns + (t * 1e9) as u64 + 2_000_000;
        let mut pose_whole = true;
        for body in &bodies {
            let mut h = Header::new(body.message_type(), i, time_ms);
            h.body_segments = SEGMENT_COUNT as u8;
            let mut datagrams = Vec::new();
            encoder
                .encode(&h, body, MAX_PAYLOAD, |d| datagrams.push(d.to_vec()))
                .unwrap();
            let is_pose = body.message_type() == MessageType::PoseQuaternion;
            if is_pose {
                assert!(datagrams.len() > 1, "poses must be fragmented");
            }
            for (k, d) in datagrams.iter().enumerate() {
                let drop = is_pose && (DROPPED_POSES.contains(&i) || (i == TORN_POSE && k == 1));
                if drop {
                    pose_whole = false;
                    continue;
                }
                let times = Times {
                    log_ns,
                    publish_ns: u64::from(time_ms) * 1_000_000,
                };
                log.write_raw(0, times, d).unwrap();
            }
        }
        if pose_whole {
            sent.poses.insert(
                i,
                (time_ms, m.pose.clone(), m.linear.clone(), m.com.clone()),
            );
        }
        window.rotate_left(1);
        window[2] = at(i64::from(i) + 2);
    }
    for g in &rec.garbage {
        let times = Times {
            log_ns: start_ns,
            publish_ns: start_ns,
        };
        log.write_raw(0, times, g).unwrap();
    }

    // The insoles, as sim's OpenGo emitter sends them: one text datagram per
    // row of the app's timeline.
    let export = take.opengo();
    let rows = export.rows();
    let mut datagram = Vec::new();
    let mut sequence = [0u32; 2];
    // With BLE insoles the OpenGo app sends nothing.
    for j in (0..rows).filter(|_| !rec.ble) {
        let sample = export_row(&export, j);
        layout.write_datagram(&sample, &mut datagram);
        if DROPPED_ROWS.contains(&j) {
            sent.rows.push(None);
            continue;
        }
        let mut back = UdpSample::missing();
        layout.parse_datagram(&datagram, &mut back).unwrap();
        sent.rows.push(Some(back));
        let log_ns = start_ns + (sample.time_s * 1e9) as u64;
        let times = Times {
            log_ns,
            publish_ns: (sample.time_s * 1e9) as u64,
        };
        log.write_raw(1, times, &datagram).unwrap();
    }
    if rec.ble {
        // One notification per side's sample, its own counter from 0; the
        // host receives it at the app's time (the sim's insoles share it).
        for j in 0..rows {
            for (i, side) in Side::BOTH.into_iter().enumerate() {
                let Some(sample) = export.sample(side, j) else {
                    continue;
                };
                let frame = InsoleFrame::from_sample(&sample, sequence[i]);
                sequence[i] += 1;
                if DROPPED_BLE.contains(&frame.sequence) {
                    continue;
                }
                let log_ns = start_ns + (export.time_s[j] * 1e9) as u64;
                let times = Times {
                    log_ns,
                    publish_ns: u64::from(frame.device_ticks) * 100_000,
                };
                log.write_raw(1 + i, times, &frame.encode()).unwrap();
            }
        }
    }
    log.finish().unwrap();

    let mut manifest = Manifest::new(subject_json, "[subject]\n".into());
    let device = DeviceEntry::new;
    manifest.takes.push(TakeEntry {
        name: TAKE.into(),
        file: format!("{TAKE}.mcap"),
        start_utc,
        stop_utc: None,
        status: TakeStatus::Complete,
        subject: Some(rec.subject.clone()),
        devices: if rec.ble {
            vec![
                device("suit", "mvn"),
                device("left", "ble"),
                device("right", "ble"),
            ]
        } else {
            vec![device("suit", "mvn"), device("insoles", "opengo")]
        },
        jumps: Vec::new(),
        notes: Vec::new(),
    });
    manifest.save(dir).unwrap();
    sent
}

fn items_wxyz(body: &Body) -> (Vec<f32>, Vec<f32>) {
    let Body::PoseQuaternion(items) = body else {
        panic!("not a pose")
    };
    (
        items.iter().flat_map(|i| i.orientation_wxyz).collect(),
        items.iter().flat_map(|i| i.position_m).collect(),
    )
}

fn side_values(s: &UdpSample, side: Side, q: Quantity) -> f32 {
    let v = s.side(side);
    match q {
        Quantity::Pressure(c) => v.pressure_n_cm2[usize::from(c) - 1],
        Quantity::Acceleration(a) => v.acceleration_g[usize::from(a)],
        Quantity::AngularRate(a) => v.angular_rate_dps[usize::from(a)],
        Quantity::TotalForce => v.total_force_n,
        Quantity::Cop(a) => v.cop[usize::from(a)],
    }
}

#[test]
fn a_recorded_take_exports_what_was_sent_and_syncs() {
    let take = sim_take();
    let session = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let sim_subject = take.subject.subject.clone();
    let rec = Recording {
        subject: SubjectConfig::from_subject(&sim_subject),
        garbage: Vec::new(),
        scale: true,
        ble: false,
    };
    let sent = record(session.path(), &take, &rec);
    // A subjects.csv already in the output: S1's stale row is replaced, S9 kept.
    let s9 = Subject {
        id: "S9".into(),
        ..sim_subject.clone()
    };
    let stale = Subject {
        age_years: Some(99),
        ..sim_subject.clone()
    };
    write_subjects(out.path().join("subjects.csv"), &[s9.clone(), stale]).unwrap();

    let summary = export_take(session.path(), TAKE, out.path(), &ExportOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    println!("{}", serde_json::to_string_pretty(&summary).unwrap());

    // The suit: one frame per whole pose, exactly as sent.
    let lost: BTreeSet<u32> = DROPPED_POSES.iter().copied().chain([TORN_POSE]).collect();
    assert_eq!(
        summary.suit_frames,
        u64::from(sent.frames) - lost.len() as u64
    );
    assert_eq!(summary.suit_frames_missing, lost.len() as u64);
    assert_eq!(summary.suit_rate_hz, 240.0);
    assert_eq!(summary.suit_malformed, 0);
    assert!(summary.suit_calibrated);
    let mvnx = read_mvnx(&summary.mvnx).unwrap();
    assert_eq!(
        summary.mvnx,
        out.path()
            .join("S1/xsens.mvnx")
            .join(format!("{TAKE}.mvnx"))
    );
    assert_eq!(mvnx.header.frame_rate_hz, 240.0);
    assert_eq!(mvnx.frames.len(), sent.poses.len());
    let indices: BTreeSet<u32> = mvnx.frames.iter().map(|f| f.index as u32).collect();
    let expected: BTreeSet<u32> = (0..sent.frames).filter(|i| !lost.contains(i)).collect();
    assert_eq!(
        indices, expected,
        "the dropped samples are the missing indices"
    );
    for f in &mvnx.frames {
        let (time_ms, pose, linear, com) = &sent.poses[&(f.index as u32)];
        assert_eq!(f.time_ms, f64::from(*time_ms));
        let (q, p) = items_wxyz(pose);
        assert_eq!(f.get(Element::Orientation).unwrap(), q.as_slice());
        assert_eq!(f.get(Element::Position).unwrap(), p.as_slice());
        let Body::LinearKinematics(lin) = linear else {
            panic!()
        };
        let v: Vec<f32> = lin.iter().flat_map(|i| i.velocity_m_s).collect();
        let a: Vec<f32> = lin.iter().flat_map(|i| i.acceleration_m_s2).collect();
        assert_eq!(f.get(Element::Velocity).unwrap(), v.as_slice());
        assert_eq!(f.get(Element::Acceleration).unwrap(), a.as_slice());
        let Body::CentreOfMass(c) = com else { panic!() };
        let mut cv = c.position_m.to_vec();
        cv.extend(c.velocity_m_s.unwrap());
        cv.extend(c.acceleration_m_s2.unwrap());
        assert_eq!(f.get(Element::CenterOfMass).unwrap(), cv.as_slice());
    }
    // Calibration: the scale's rest origins with identity orientations.
    let kinds: Vec<FrameType> = mvnx
        .calibration
        .iter()
        .map(|f| f.frame_type.clone())
        .collect();
    assert_eq!(
        kinds,
        [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb]
    );
    let rest: Vec<f32> = sent.scale.iter().flat_map(|(_, o)| *o).collect();
    assert_eq!(
        mvnx.calibration[0].get(Element::Position).unwrap(),
        rest.as_slice()
    );
    // The skeleton read back is the simulated subject's.
    let sk = mvnx.skeleton().unwrap();
    for (a, b) in sk.offsets_m.iter().zip(&take.subject.skeleton.offsets_m) {
        assert!((*a - *b).length() < 1e-5, "{a} vs {b}");
    }

    // The insoles: every sent row with the app's values, the dropped rows
    // present on the time grid with empty fields.
    let text = read_opengo(&summary.opengo).unwrap();
    assert_eq!(text.rows(), sent.rows.len());
    assert_eq!(text.header.insole_size, Some(sim_subject.insole_size));
    assert_eq!(text.header.name.as_deref(), Some(TAKE));
    assert_eq!(summary.insole_rows, sent.rows.len() as u64);
    let sent_side = |side: Side| {
        sent.rows
            .iter()
            .filter(|r| r.is_some_and(|r| r.side(side).has_pressure()))
            .count() as u64
    };
    assert_eq!(
        summary.insole_rows_per_side,
        [sent_side(Side::Left), sent_side(Side::Right)]
    );
    let mut compared = 0;
    for (j, row) in sent.rows.iter().enumerate() {
        assert!((text.time_s[j] - j as f64 / 100.0).abs() < 1e-9, "row {j}");
        for side in Side::BOTH {
            for q in Quantity::all() {
                let c = text.channel(side, q).unwrap();
                let want = row.map_or(f32::NAN, |r| side_values(&r, side, q));
                if want.is_nan() {
                    assert!(!c.present[j], "row {j} {side} {q:?}");
                } else {
                    assert!(c.present[j], "row {j} {side} {q:?}");
                    assert_eq!(c.values[j], want, "row {j} {side} {q:?}");
                    compared += 1;
                }
            }
        }
    }
    assert!(compared > 40_000, "{compared} values compared");
    for j in DROPPED_ROWS {
        assert_eq!(
            text.missing_rows(Side::Left),
            summary.insole_rows_missing[0] as usize
        );
        assert!(text.sample(Side::Left, j).is_none());
        assert!(text.sample(Side::Right, j).is_none());
    }

    // The builder's reader and the sync take the export as a vendor take.
    let (motion, insoles) = open_take(&summary.mvnx, &summary.opengo).unwrap();
    assert_eq!(motion.rate_hz, 240.0);
    assert_eq!(motion.filled.iter().filter(|f| **f).count(), lost.len());
    let result = sync_take(
        TAKE,
        &motion,
        [&insoles[0], &insoles[1]],
        &SyncOptions::default(),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let jumps = &result.report.jumps;
    println!(
        "jumps: suit {}, left {}, right {}",
        jumps.suit.len(),
        jumps.left_insole.len(),
        jumps.right_insole.len()
    );
    assert!(jumps.suit.len() >= 2 && jumps.left_insole.len() >= 2 && jumps.right_insole.len() >= 2);
    for (side, fit) in [
        (Side::Left, &result.report.left_insole),
        (Side::Right, &result.report.right_insole),
    ] {
        let err = take.sync_errors_ms(side, |t| fit.model.to_suit(t));
        println!("{side} sync errors vs the sim's truth, ms: {err:?}");
        assert!(err.iter().all(|e| e.abs() <= 5.0), "{side}: {err:?}");
    }

    // subjects.csv: S9 kept, S1 replaced by the manifest's subject.
    let subjects = read_subjects(&summary.subjects_csv).unwrap();
    assert_eq!(subjects.len(), 2);
    assert_eq!(subjects[0], s9);
    let want = rec.subject.to_subject().unwrap();
    assert_eq!(subjects[1], want);
    assert_eq!(subjects[1].sex, sim_subject.sex);
    assert_eq!(subjects[1].age_years, sim_subject.age_years);
    assert!((subjects[1].height_cm - sim_subject.height_cm).abs() < 1e-3);
}

#[test]
fn garbage_is_counted_and_a_missing_take_is_named() {
    let take = sim_take();
    let session = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let rec = Recording {
        subject: SubjectConfig::from_subject(&take.subject.subject),
        garbage: vec![b"MXTP02 this is not a datagram".to_vec()],
        scale: false,
        ble: false,
    };
    record(session.path(), &take, &rec);
    let summary = export_take(session.path(), TAKE, out.path(), &ExportOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.suit_malformed, 1);
    assert!(!summary.suit_calibrated);
    assert!(
        summary.notes.iter().any(|n| n.contains("no scale (13)")),
        "{:?}",
        summary.notes
    );
    let mvnx = read_mvnx(&summary.mvnx).unwrap();
    assert!(mvnx.calibration.is_empty());

    let e = export_take(
        session.path(),
        "run_7",
        out.path(),
        &ExportOptions::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("run_7") && e.contains("session.json"), "{e}");

    let opts = ExportOptions {
        suit: Some("kinect".into()),
        ..ExportOptions::default()
    };
    let e = export_take(session.path(), TAKE, out.path(), &opts)
        .unwrap_err()
        .to_string();
    assert!(e.contains("kinect") && e.contains("suit"), "{e}");
}

#[test]
fn a_subject_without_its_metadata_exports_with_empty_cells() {
    // The minimal [subject] of docs/recording.md: no sex, age or arm span.
    let take = sim_take();
    let session = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let mut subject = SubjectConfig::from_subject(&take.subject.subject);
    subject.sex = None;
    subject.age_years = None;
    subject.arm_span_cm = None;
    let rec = Recording {
        subject: subject.clone(),
        garbage: Vec::new(),
        scale: true,
        ble: false,
    };
    record(session.path(), &take, &rec);
    let summary = export_take(session.path(), TAKE, out.path(), &ExportOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    let s = subject.to_subject().unwrap();
    assert_eq!(
        std::fs::read_to_string(out.path().join("subjects.csv")).unwrap(),
        format!(
            "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\n{},,,{},{},,{},{}\n",
            s.id, s.height_cm, s.shoe_length_cm, s.weight_kg, s.insole_size
        )
    );
    assert!(
        summary
            .notes
            .iter()
            .any(|n| n.contains("sex, age_years, arm_span_cm")),
        "{:?}",
        summary.notes
    );
}

#[test]
fn two_ble_insoles_export_on_one_grid_with_their_lost_frames_absent() {
    let take = sim_take();
    let session = tempfile::tempdir().unwrap();
    let out = tempfile::tempdir().unwrap();
    let rec = Recording {
        subject: SubjectConfig::from_subject(&take.subject.subject),
        garbage: Vec::new(),
        scale: true,
        ble: true,
    };
    record(session.path(), &take, &rec);
    let summary = export_take(session.path(), TAKE, out.path(), &ExportOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(summary.insole_devices, ["left", "right"]);
    assert_eq!(summary.insole_malformed, 0);
    let text = read_opengo(&summary.opengo).unwrap();
    // Each side's samples in the sim's export, in order: what the frames carried.
    let sim = take.opengo();
    let rows_of = |side: Side| -> Vec<usize> {
        (0..sim.rows())
            .filter(|&j| sim.sample(side, j).is_some())
            .collect()
    };
    let sides = [rows_of(Side::Left), rows_of(Side::Right)];
    let first = sides[0][0].min(sides[1][0]);
    for (i, side) in Side::BOTH.into_iter().enumerate() {
        let sent = sides[i].len() as u64 - DROPPED_BLE.len() as u64;
        assert_eq!(summary.insole_rows_per_side[i], sent, "{side}");
        for (seq, &j) in sides[i].iter().enumerate() {
            let row = j - first;
            let got = text.sample(side, row);
            if DROPPED_BLE.contains(&(seq as u32)) {
                assert!(got.is_none(), "{side} sequence {seq} was dropped");
                continue;
            }
            let frame = InsoleFrame::from_sample(&sim.sample(side, j).unwrap(), seq as u32);
            let want = InsoleFrame::decode(&frame.encode()).unwrap().to_sample(0.0);
            let got = got.unwrap_or_else(|| panic!("{side} row {row} missing"));
            // The text export's decimals (pressure and force 2, the rest 6)
            // hold the pressure and force steps (0.25 N/cm², 1 N) exactly; the
            // IMU's to half the sixth decimal plus the f32 rounding of the value read.
            assert_eq!(got.pressure_n_cm2, want.pressure_n_cm2, "{side} row {row}");
            assert_eq!(got.total_force_n, want.total_force_n);
            let close = |a: glam::Vec3, b: glam::Vec3| {
                (a - b)
                    .abs()
                    .cmple(glam::Vec3::splat(5e-7) + b.abs() * f32::EPSILON)
                    .all()
            };
            assert!(
                close(got.acceleration_g, want.acceleration_g),
                "{side} row {row}: {} vs {}",
                got.acceleration_g,
                want.acceleration_g
            );
            assert!(
                close(got.angular_rate_dps, want.angular_rate_dps),
                "{side} row {row}: {} vs {}",
                got.angular_rate_dps,
                want.angular_rate_dps
            );
        }
    }
}
