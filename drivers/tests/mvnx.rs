//! MVNX writer/reader round trips, error reporting and property tests.

use glam::{Quat, Vec3};
use proptest::prelude::*;
use underfoot_drivers::mvnx::{
    BodyError, Element, FrameCounts, FrameType, JointInfo, MvnxErrorKind, MvnxFile, MvnxFrame,
    MvnxHeader, MvnxReader, MvnxWriter, PointInfo, SegmentInfo,
};
use underfoot_drivers::{SEGMENT_COUNT, Segment};

fn header(labels: &[&str], sensors: usize) -> MvnxHeader {
    MvnxHeader {
        version: 4,
        mvn_version: Some("2022.0.0".into()),
        mvn_build: Some("test".into()),
        comment: Some("a <quoted> & escaped comment".into()),
        subject_label: Some("S1".into()),
        frame_rate_hz: 240.0,
        rec_date: Some("Mon Dec 12 10:00:00 2026".into()),
        rec_date_ms: Some(1_796_000_000_000),
        original_filename: Some(r"C:\captures\S1\walk.mvn".into()),
        subject_comment: None,
        configuration: Some("FullBody".into()),
        user_scenario: Some("noLevel".into()),
        security_code: Some("999f80c6".into()),
        segments: labels
            .iter()
            .enumerate()
            .map(|(i, l)| SegmentInfo {
                label: l.to_string(),
                id: i as u32 + 1,
                points: vec![PointInfo {
                    label: format!("p{l}"),
                    position_m: Vec3::new(0.1, -0.2, 0.3 * i as f32),
                }],
            })
            .collect(),
        sensors: (0..sensors)
            .map(|i| labels[i % labels.len()].to_string())
            .collect(),
        joints: labels
            .windows(2)
            .map(|w| JointInfo {
                label: format!("j{}", w[1]),
                connector1: format!("{}/j", w[0]),
                connector2: format!("{}/j", w[1]),
            })
            .collect(),
        ergonomic_joints: vec![],
        foot_contacts: vec![
            "LeftFoot_Heel".into(),
            "LeftFoot_Toe".into(),
            "RightFoot_Heel".into(),
            "RightFoot_Toe".into(),
        ],
        frame_counts: FrameCounts {
            segments: labels.len(),
            sensors,
            joints: labels.len().saturating_sub(1),
        },
    }
}

fn full_header() -> MvnxHeader {
    let labels: Vec<&str> = Segment::ALL.iter().map(|s| s.label()).collect();
    header(&labels, 17)
}

fn frame(h: &MvnxHeader, frame_type: FrameType, index: i64, seed: f32) -> MvnxFrame {
    let n = h.frame_counts.segments;
    let mut f = MvnxFrame::new(
        frame_type.clone(),
        index.max(0) as f64 * 1000.0 / 240.0,
        index,
    );
    f.tc = Some("10:00:00:000".into());
    f.ms = Some(1_796_000_000_000.0 + index as f64);
    let q: Vec<f32> = (0..n)
        .flat_map(|i| {
            let q = if frame_type == FrameType::Identity {
                Quat::IDENTITY
            } else {
                Quat::from_rotation_z(seed + i as f32 * 0.1)
            };
            [q.w, q.x, q.y, q.z]
        })
        .collect();
    f.set(Element::Orientation, q);
    f.set(
        Element::Position,
        (0..3 * n).map(|i| seed + i as f32 * 0.01).collect(),
    );
    if frame_type == FrameType::Normal {
        f.set(
            Element::Velocity,
            (0..3 * n).map(|i| -(i as f32) * 0.5).collect(),
        );
        f.set(Element::FootContacts, vec![1.0, 0.0, 0.0, 1.0]);
        f.set(
            Element::SensorFreeAcceleration,
            (0..3 * h.frame_counts.sensors).map(|i| i as f32).collect(),
        );
        f.set(
            Element::JointAngle,
            (0..3 * h.frame_counts.joints)
                .map(|i| i as f32 * 1.5)
                .collect(),
        );
        f.set(Element::CenterOfMass, vec![0.1, 0.2, 0.9]);
    }
    f
}

fn file(h: MvnxHeader, normal: usize) -> MvnxFile {
    let calibration = [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb]
        .into_iter()
        .map(|t| frame(&h, t, -1, 0.0))
        .collect();
    let frames = (0..normal)
        .map(|i| frame(&h, FrameType::Normal, i as i64, 0.25 * i as f32))
        .collect();
    MvnxFile {
        header: h,
        calibration,
        frames,
    }
}

fn write(file: &MvnxFile) -> Vec<u8> {
    let mut w = MvnxWriter::new(Vec::new(), &file.header).unwrap();
    for f in file.calibration.iter().chain(&file.frames) {
        w.write_frame(f).unwrap();
    }
    w.finish().unwrap()
}

fn read(bytes: &[u8]) -> Result<MvnxFile, underfoot_drivers::mvnx::MvnxError> {
    let mut r = MvnxReader::new(bytes, "mem.mvnx")?;
    let frames = r.by_ref().collect::<Result<Vec<_>, _>>()?;
    let (header, calibration) = r.into_parts();
    Ok(MvnxFile {
        header,
        calibration,
        frames,
    })
}

#[test]
fn v4_round_trip_is_exact() {
    let f = file(full_header(), 5);
    let back = read(&write(&f)).unwrap();
    assert_eq!(back, f);
    assert_eq!(
        back.frames[2].foot_contacts(),
        Some(vec![true, false, false, true])
    );
}

#[test]
fn v4_identity_frame_gives_the_skeleton() {
    let f = file(full_header(), 1);
    let sk = f.skeleton().unwrap();
    // Identity frame positions are seed + 0.01 * value index.
    assert_eq!(sk.offsets_m[0], Vec3::new(0.0, 0.01, 0.02));
    let d = sk.offsets_m[Segment::LeftToe.index()];
    let want = 0.01 * 3.0 * (Segment::LeftToe.index() - Segment::LeftFoot.index()) as f32;
    assert!((d - Vec3::splat(want)).length() < 1e-5, "{d}");
}

#[test]
fn upper_body_reads_and_full_body_code_refuses_it() {
    let f = file(
        header(&["Pelvis", "L5", "L3", "T12", "T8", "Neck", "Head"], 3),
        2,
    );
    let back = read(&write(&f)).unwrap();
    assert_eq!(back, f);
    assert_eq!(
        back.frames[0].get(Element::Orientation).unwrap().len(),
        7 * 4
    );
    let err = back.header.motion_sample(&back.frames[0]).unwrap_err();
    assert!(
        matches!(&err, BodyError::NotFullBody { found: 7, missing } if missing.len() == 16),
        "{err}"
    );
    assert!(err.to_string().contains("full 23-segment"), "{err}");
}

#[test]
fn frame_with_22_quaternions_is_refused_with_its_offset() {
    let f = file(full_header(), 3);
    let text = String::from_utf8(write(&f)).unwrap();
    // Drop the last quaternion of frame 1's orientation.
    let at = text.find(r#"index="1" tc="#).unwrap();
    let start = at + text[at..].find("<orientation>").unwrap();
    let end = start + text[start..].find("</orientation>").unwrap();
    let values: Vec<&str> = text[start + 13..end].split(' ').collect();
    let cut = format!(
        "{}{}{}",
        &text[..start + 13],
        values[..22 * 4].join(" "),
        &text[end..]
    );
    let err = read(cut.as_bytes()).unwrap_err();
    match &err.kind {
        MvnxErrorKind::Count {
            frame,
            element,
            found,
            expected,
            ..
        } => {
            assert_eq!(
                (*frame, element.as_str(), *found, *expected),
                (1, "orientation", 88, 92)
            );
        }
        other => panic!("{other}"),
    }
    assert_eq!(err.offset, start as u64);
    assert_eq!(
        err.to_string(),
        format!(
            "mem.mvnx: byte {start}: frame 1: <orientation> holds 88 values, expected 92 (23 segments x 4)"
        )
    );
}

#[test]
fn non_numeric_value_is_named() {
    let f = file(full_header(), 1);
    let text = String::from_utf8(write(&f)).unwrap().replacen(
        "<centerOfMass>0.1 ",
        "<centerOfMass>0.1x ",
        1,
    );
    let err = read(text.as_bytes()).unwrap_err();
    assert!(
        matches!(&err.kind, MvnxErrorKind::NotNumber { element, token } if element == "centerOfMass" && token == "0.1x"),
        "{err}"
    );
}

#[test]
fn truncated_file_says_so() {
    let bytes = write(&file(full_header(), 3));
    let cut = &bytes[..bytes.len() * 2 / 3];
    let err = read(cut).unwrap_err();
    assert!(
        err.to_string().contains("truncated") || matches!(err.kind, MvnxErrorKind::Xml(_)),
        "{err}"
    );
    // Cut right after a complete frame: every frame before the cut is still delivered.
    let text = String::from_utf8(bytes.clone()).unwrap();
    let end_of_frame_1 = text.match_indices("</frame>").nth(4).unwrap().0 + "</frame>".len();
    let mut r = MvnxReader::new(&bytes[..end_of_frame_1], "cut.mvnx").unwrap();
    assert_eq!(r.next().unwrap().unwrap().index, 0);
    assert_eq!(r.next().unwrap().unwrap().index, 1);
    let e = r.next().unwrap().unwrap_err();
    assert!(
        matches!(&e.kind, MvnxErrorKind::Truncated(el) if el == "frames"),
        "{e}"
    );
    assert!(r.next().is_none());
}

#[test]
fn not_mvnx_is_refused() {
    let err = read(b"<?xml version=\"1.0\"?><svg></svg>").unwrap_err();
    assert!(
        matches!(&err.kind, MvnxErrorKind::NotMvnx(n) if n == "svg"),
        "{err}"
    );
    let err = read(b"<mvnx version=\"four\"></mvnx>").unwrap_err();
    assert!(
        matches!(
            &err.kind,
            MvnxErrorKind::Attribute {
                attribute: "version",
                ..
            }
        ),
        "{err}"
    );
}

#[test]
fn written_file_is_plain_mvnx_v4() {
    let text = String::from_utf8(write(&file(full_header(), 1))).unwrap();
    assert!(text.contains(r#"xmlns="http://www.xsens.com/mvn/mvnx""#));
    assert!(text.contains(r#"version="4">"#));
    assert!(text.contains("<pos_b>0.1 -0.2 0</pos_b>"));
    assert!(text.contains("a &lt;quoted&gt; &amp; escaped comment"));
    assert!(text.contains(r#"<frames segmentCount="23" sensorCount="17" jointCount="22">"#));
    let types: Vec<&str> = text
        .match_indices(r#"type=""#)
        .map(|(i, _)| &text[i + 6..i + 6 + text[i + 6..].find('"').unwrap()])
        .collect();
    assert_eq!(types, ["identity", "tpose", "tpose-isb", "normal"]);
}

#[test]
fn writer_refuses_a_short_element() {
    let h = full_header();
    let mut f = frame(&h, FrameType::Normal, 0, 0.0);
    f.set(Element::Position, vec![0.0; 3 * (SEGMENT_COUNT - 1)]);
    let mut w = MvnxWriter::new(Vec::new(), &h).unwrap();
    let err = w.write_frame(&f).unwrap_err();
    assert!(
        err.to_string()
            .contains("<position> holds 66 values, expected 69"),
        "{err}"
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(64))]

    #[test]
    fn any_values_round_trip(values in prop::collection::vec(any::<f32>().prop_filter("finite", |v| v.is_finite()), 23 * 3),
                             time_ms in 0u32..10_000_000, index in -5i64..1_000_000) {
        let h = full_header();
        let mut f = frame(&h, FrameType::Normal, 0, 0.0);
        f.time_ms = time_ms as f64;
        f.index = index;
        f.set(Element::Acceleration, values);
        let file = MvnxFile { header: h, calibration: vec![], frames: vec![f] };
        prop_assert_eq!(read(&write(&file)).unwrap(), file);
    }

    #[test]
    fn any_truncation_is_an_error_never_a_panic(cut in 0.0f64..1.0) {
        let bytes = write(&file(full_header(), 2));
        let end = (bytes.len() as f64 * cut) as usize;
        let text = String::from_utf8_lossy(&bytes[..end]);
        // Only a cut in the trailing whitespace after </mvnx> leaves a complete file.
        if !text.contains("</mvnx>") {
            prop_assert!(read(&bytes[..end]).is_err());
        }
    }

    #[test]
    fn arbitrary_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..512)) {
        let _ = read(&bytes);
    }
}

#[test]
fn duplicate_element_is_refused_not_overwritten() {
    let text = String::from_utf8(write(&file(full_header(), 1))).unwrap();
    let com = "<centerOfMass>0.1 0.2 0.9</centerOfMass>";
    let doubled = text.replacen(com, &format!("{com}{com}"), 1);
    let err = read(doubled.as_bytes()).unwrap_err();
    assert!(
        matches!(&err.kind, MvnxErrorKind::Duplicate { frame: 0, element } if element == "centerOfMass"),
        "{err}"
    );
}

#[test]
fn tally_counts_the_normal_frames_and_their_missing_values() {
    let mut f = file(full_header(), 5);
    f.frames[3].set(Element::CenterOfMass, vec![f32::NAN, 0.2, f32::NAN]);
    let bytes = write(&f);
    let mut r = MvnxReader::new(&bytes[..], "mem.mvnx").unwrap();
    let tally = r.tally().unwrap();
    assert_eq!(tally.frames, 5);
    assert_eq!(tally.missing_values, 2);
    assert_eq!(tally.time_span_ms, Some((0.0, 4.0 * 1000.0 / 240.0)));
    let first: Vec<Element> = f.frames[0].elements.iter().map(|(e, _)| *e).collect();
    assert_eq!(tally.elements, first);
    assert_eq!(r.calibration().len(), 3);
    assert!(r.next().is_none());

    let empty = write(&file(full_header(), 0));
    let tally = MvnxReader::new(&empty[..], "mem.mvnx")
        .unwrap()
        .tally()
        .unwrap();
    assert_eq!(tally, underfoot_drivers::mvnx::FrameTally::default());
}
