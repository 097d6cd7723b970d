//! Conformance on real vendor files from `../shared/fixtures` (next to the
//! workspace; `UNDERFOOT_FIXTURES` elsewhere). Each test skips, saying why,
//! where its file is absent, and fails instead under `UNDERFOOT_REQUIRE_EXTERNAL=1`.

use std::path::PathBuf;

use glam::Vec3;
use underfoot_drivers::mvnx::{Element, FrameType, MvnxReader, read_mvnx};
use underfoot_drivers::opengo::{GapFill, Quantity, gaps, read_opengo};
use underfoot_drivers::{Segment, Side};

/// The fixture `rel` of the running test, or None where it skips (see
/// `underfoot_external`).
pub fn fixture(rel: &str) -> Option<PathBuf> {
    underfoot_external::needs!()
        .fixture(rel)
        .check()
        .map(|ext| ext.fixture(rel))
}

#[test]
fn meri_020_mvnx_v3() {
    let Some(path) = fixture("mvnx/Meri-020.mvnx") else {
        return;
    };
    let file = read_mvnx(&path).unwrap();
    let h = &file.header;
    assert_eq!(h.version, 3);
    assert_eq!(h.mvn_version.as_deref(), Some("4.2.4"));
    assert_eq!(h.comment.as_deref(), Some("Bowing arm"));
    assert_eq!(h.frame_rate_hz, 240.0);
    assert_eq!(h.segments.len(), 23);
    assert_eq!(h.sensors.len(), 17);
    assert_eq!(h.joints.len(), 22);
    assert_eq!(
        (
            h.frame_counts.segments,
            h.frame_counts.sensors,
            h.frame_counts.joints
        ),
        (23, 17, 22)
    );
    for (i, s) in h.segments.iter().enumerate() {
        assert_eq!(s.label, Segment::ALL[i].label());
        assert_eq!(s.id, Segment::ALL[i].wire_id());
    }
    assert_eq!(h.sensors[0], "Pelvis");
    assert_eq!(h.sensors[16], "LeftFoot");
    let j = &h.joints[16];
    assert_eq!(
        (
            j.label.as_str(),
            j.connector1.as_str(),
            j.connector2.as_str()
        ),
        (
            "jRightAnkle",
            "RightLowerLeg/jRightAnkle",
            "RightFoot/jRightAnkle"
        )
    );
    let pelvis = &h.segments[0];
    assert_eq!(pelvis.points.len(), 14);
    assert_eq!(pelvis.points[1].label, "jL5S1");
    assert_eq!(
        pelvis.points[1].position_m,
        Vec3::new(-0.000075, 0.0, 0.096810)
    );

    let types: Vec<&FrameType> = file.calibration.iter().map(|f| &f.frame_type).collect();
    assert_eq!(types, [&FrameType::NPose, &FrameType::TPose]);
    assert_eq!(file.calibration[0].index, -3);
    assert_eq!(file.frames.len(), 4);
    let f0 = &file.frames[0];
    assert_eq!(
        (f0.time_ms, f0.index, f0.tc.as_deref(), f0.ms),
        (0.0, 0, Some("15:59:46:065"), Some(1478188786272.0))
    );
    assert_eq!(
        &f0.get(Element::Orientation).unwrap()[..4],
        &[0.997286, 0.000878, -0.073481, 0.004489]
    );
    assert_eq!(
        &f0.get(Element::Position).unwrap()[..3],
        &[0.212895, 0.092919, 0.930272]
    );
    assert_eq!(
        f0.get(Element::CenterOfMass).unwrap(),
        &[0.216386, 0.092067, 0.967297]
    );
    assert_eq!(f0.get(Element::SensorAcceleration).unwrap().len(), 17 * 3);
    assert_eq!(f0.get(Element::JointAngle).unwrap().len(), 22 * 3);
    assert_eq!(f0.get(Element::JointAngle).unwrap()[2], 4.863311);
    let present: Vec<&str> = f0.elements.iter().map(|(e, _)| e.tag()).collect();
    assert_eq!(
        present,
        [
            "orientation",
            "position",
            "velocity",
            "acceleration",
            "angularVelocity",
            "angularAcceleration",
            "sensorAcceleration",
            "sensorAngularVelocity",
            "sensorMagneticField",
            "sensorOrientation",
            "jointAngle",
            "jointAngleXZY",
            "centerOfMass"
        ]
    );
    let f3 = &file.frames[3];
    assert_eq!(
        (f3.time_ms, f3.index, f3.ms),
        (12.0, 3, Some(1478188786284.0))
    );

    // v3 has no identity frame: the skeleton comes from the N-pose, rotated back.
    let sk = file.skeleton().unwrap();
    assert_eq!(sk.offsets_m[0], Vec3::new(0.0, 0.0, 0.915696));
    let l5 = sk.offsets_m[Segment::L5.index()];
    assert!(
        (l5 - Vec3::new(-0.000075, 0.0, 0.096810)).length() < 2e-6,
        "{l5}"
    );

    let sample = h.motion_sample(f0).unwrap();
    assert_eq!(sample.device_time_s, 0.0);
    assert_eq!(
        sample.position(Segment::Pelvis),
        Vec3::new(0.212895, 0.092919, 0.930272)
    );
}

#[test]
fn meri_020_streams_frame_by_frame() {
    let Some(path) = fixture("mvnx/Meri-020.mvnx") else {
        return;
    };
    let mut reader = MvnxReader::open(&path).unwrap();
    assert_eq!(reader.calibration().len(), 2);
    assert_eq!(reader.peek().map(|f| f.index), Some(0));
    let indices: Vec<i64> = reader.by_ref().map(|f| f.unwrap().index).collect();
    assert_eq!(indices, [0, 1, 2, 3]);
    assert!(reader.next().is_none());
}

#[test]
fn opengo_230927_current_format() {
    let Some(path) = fixture("moticon/opengo_230927_102114.txt") else {
        return;
    };
    let e = read_opengo(&path).unwrap();
    let h = &e.header;
    assert_eq!(h.insole_size, Some(7));
    assert_eq!(
        (h.left_serial.as_deref(), h.right_serial.as_deref()),
        (Some("SN5968"), Some("SN9171"))
    );
    assert_eq!(h.start_time.unwrap().to_string(), "2023-09-27 10:21:14.922");
    assert_eq!(h.duration_s, Some(17.496));
    assert_eq!(h.notes.as_deref(), Some("Some walking steps"));
    assert_eq!(h.recording_type.as_deref(), Some("normal"));
    assert_eq!(e.rows(), 1750);
    assert_eq!(e.frame_rate_hz(), Some(100.0));
    assert_eq!(e.sides(), [Side::Left, Side::Right]);
    assert_eq!(e.channels.len(), 50);
    let names: Vec<&str> = e.extras.iter().map(|x| x.name.as_str()).collect();
    assert_eq!(names, ["right steps[]", "left steps[]"]);

    // The left insole starts 50 rows late, then drops out for short gaps.
    let left_p1 = e.channel(Side::Left, Quantity::Pressure(1)).unwrap();
    let missing: Vec<usize> = (0..e.rows()).filter(|&i| !left_p1.present[i]).collect();
    assert_eq!(
        &missing[..51],
        &(0..50).chain([108]).collect::<Vec<_>>()[..]
    );
    assert_eq!(e.missing_rows(Side::Left), 63);
    assert_eq!(e.missing_rows(Side::Right), 13);
    assert!(e.sample(Side::Left, 0).is_none());

    let first = e.sample(Side::Right, 0).unwrap();
    assert_eq!(first.device_time_s, 0.0);
    assert_eq!(first.pressure_n_cm2[0], 6.5);
    assert_eq!(first.pressure_n_cm2[15], 0.25);
    assert_eq!(
        first.acceleration_g,
        Vec3::new(-0.189453, 0.047852, 0.972168)
    );
    assert_eq!(first.angular_rate_dps, Vec3::new(-2.45, -3.43, 2.38));
    assert_eq!(first.total_force_n, 509.0);
    assert_eq!(first.cop, glam::Vec2::new(-0.201829, -0.076531));

    let row = e.sample(Side::Left, 990).unwrap();
    assert_eq!(
        (
            row.device_time_s,
            row.pressure_n_cm2[0],
            row.acceleration_g.x,
            row.total_force_n
        ),
        (9.90, 3.5, -0.184570, 673.0)
    );
    assert_eq!(row.cop.x, -0.097331);
    assert_eq!(e.sample(Side::Right, 990).unwrap().total_force_n, 3.0);
    let last = e.sample(Side::Left, 1749).unwrap();
    assert_eq!(
        (
            last.device_time_s,
            last.pressure_n_cm2[0],
            last.total_force_n
        ),
        (17.50, 1.0, 357.0)
    );
    assert!(e.sample(Side::Right, 1749).is_none());

    let left_steps = &e.extras[1];
    assert_eq!(left_steps.values[300].as_deref(), Some("11.00"));
    assert_eq!(e.extras[0].values[380].as_deref(), Some("21.00"));
    assert_eq!(left_steps.values[0], None);

    // Linear gap filling across the six-row gap 108..=113.
    let (filled, mask) = gaps::fill(left_p1, &e.time_s, GapFill::Linear);
    assert_eq!(mask.iter().filter(|m| **m).count(), 63);
    let (a, b) = (left_p1.values[107], left_p1.values[114]);
    for (k, i) in (108..114).enumerate() {
        let want = a + (b - a) * (k + 1) as f32 / 7.0;
        assert!(
            (filled[i] - want).abs() < 1e-4,
            "row {i}: {} vs {want}",
            filled[i]
        );
    }
    assert_eq!(filled[0], left_p1.values[50]);
}

#[test]
fn opengo_230927_rewrites_byte_for_byte() {
    let Some(path) = fixture("moticon/opengo_230927_102114.txt") else {
        return;
    };
    let original = std::fs::read(&path).unwrap();
    let e = read_opengo(&path).unwrap();
    let mut out = Vec::new();
    underfoot_drivers::opengo::write_opengo_to(
        &mut out,
        &e,
        underfoot_drivers::opengo::Decimals::Moticon,
    )
    .unwrap();
    if out != original {
        let (a, b) = (
            String::from_utf8_lossy(&out),
            String::from_utf8_lossy(&original),
        );
        let line = a.lines().zip(b.lines()).position(|(x, y)| x != y);
        panic!(
            "first differing line: {line:?}\nours:     {:?}\noriginal: {:?}",
            line.map(|l| a.lines().nth(l)),
            line.map(|l| b.lines().nth(l))
        );
    }
}
