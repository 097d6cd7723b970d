//! A quiet-standing recording on a default adult skeleton, written through the
//! real MVNX and OpenGo writers: the demo's input and the parse benchmark's
//! corpus until the simulator crate generates real activities.

use std::io::{self, Write};

use glam::{Quat, Vec3};
use underfoot_drivers::mvnx::{
    Element, FrameCounts, FrameType, JointInfo, MvnxFrame, MvnxHeader, MvnxWriter, PointInfo,
    SegmentInfo,
};
use underfoot_drivers::opengo::{
    Channel, ExtraColumn, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity,
};
use underfoot_drivers::{SEGMENT_COUNT, Segment, Side, Skeleton, body::SENSOR_SEGMENTS};

/// Rest offsets of a 1.75 m adult (metres, Z up, X forward, Y left), each in its
/// parent's frame; rough anthropometric proportions, not a measured subject.
pub fn default_skeleton() -> Skeleton {
    use Segment::*;
    let mut offsets_m = [Vec3::ZERO; SEGMENT_COUNT];
    let set = |o: &mut [Vec3; SEGMENT_COUNT], s: Segment, x: f32, y: f32, z: f32| {
        o[s.index()] = Vec3::new(x, y, z)
    };
    let o = &mut offsets_m;
    set(o, Pelvis, 0.0, 0.0, 0.95);
    set(o, L5, 0.0, 0.0, 0.10);
    set(o, L3, 0.0, 0.0, 0.10);
    set(o, T12, 0.0, 0.0, 0.09);
    set(o, T8, 0.0, 0.0, 0.09);
    set(o, Neck, 0.0, 0.0, 0.13);
    set(o, Head, 0.0, 0.0, 0.09);
    for (sign, shoulder, upper, fore, hand, hip, knee, ankle, toe) in [
        (
            -1.0,
            RightShoulder,
            RightUpperArm,
            RightForeArm,
            RightHand,
            RightUpperLeg,
            RightLowerLeg,
            RightFoot,
            RightToe,
        ),
        (
            1.0,
            LeftShoulder,
            LeftUpperArm,
            LeftForeArm,
            LeftHand,
            LeftUpperLeg,
            LeftLowerLeg,
            LeftFoot,
            LeftToe,
        ),
    ] {
        set(o, shoulder, 0.0, sign * 0.03, 0.07);
        set(o, upper, 0.0, sign * 0.15, 0.0);
        set(o, fore, 0.0, sign * 0.28, 0.0);
        set(o, hand, 0.0, sign * 0.25, 0.0);
        set(o, hip, 0.0, sign * 0.08, 0.0);
        set(o, knee, 0.0, 0.0, -0.44);
        set(o, ankle, 0.0, 0.0, -0.43);
        set(o, toe, 0.17, 0.0, -0.08);
    }
    Skeleton { offsets_m }
}

/// The ergonomic joint angles of an MVN full-body export.
const ERGONOMIC_JOINTS: [&str; 6] = [
    "T8_Head",
    "T8_LeftUpperArm",
    "T8_RightUpperArm",
    "Pelvis_T8",
    "Vertical_Pelvis",
    "Vertical_T8",
];

/// MVN writes six decimals; so do we, so that file sizes and parse costs are MVN's.
fn six(v: f32) -> f32 {
    (v * 1e6).round() / 1e6
}

pub fn mvnx_header(skeleton: &Skeleton) -> MvnxHeader {
    let segments = Segment::ALL
        .iter()
        .map(|s| SegmentInfo {
            label: s.label().to_string(),
            id: s.wire_id(),
            points: std::iter::once(PointInfo {
                label: format!("j{}", s.label()),
                position_m: Vec3::ZERO,
            })
            .chain(
                Segment::ALL
                    .iter()
                    .filter(|c| c.parent() == Some(*s))
                    .map(|c| PointInfo {
                        label: format!("j{}", c.label()),
                        position_m: skeleton.offsets_m[c.index()],
                    }),
            )
            .collect(),
        })
        .collect();
    let joints: Vec<JointInfo> = Segment::ALL
        .iter()
        .filter_map(|s| {
            let p = s.parent()?;
            let j = format!("j{}", s.label());
            Some(JointInfo {
                connector1: format!("{}/{j}", p.label()),
                connector2: format!("{}/{j}", s.label()),
                label: j,
            })
        })
        .collect();
    MvnxHeader {
        version: 4,
        mvn_version: Some(format!("underfoot {}", env!("CARGO_PKG_VERSION"))),
        comment: Some("quiet standing on a default skeleton".into()),
        subject_label: Some("demo".into()),
        frame_rate_hz: 240.0,
        segments,
        sensors: SENSOR_SEGMENTS
            .iter()
            .map(|s| s.label().to_string())
            .collect(),
        frame_counts: FrameCounts {
            segments: SEGMENT_COUNT,
            sensors: SENSOR_SEGMENTS.len(),
            joints: joints.len(),
        },
        joints,
        foot_contacts: [
            "LeftFoot_Heel",
            "LeftFoot_Toe",
            "RightFoot_Heel",
            "RightFoot_Toe",
        ]
        .map(String::from)
        .to_vec(),
        ..MvnxHeader::default()
    }
}

/// Calibration frame of the given type: identity orientations, rest positions.
pub fn calibration_frame(skeleton: &Skeleton, frame_type: FrameType) -> MvnxFrame {
    let q = [Quat::IDENTITY; SEGMENT_COUNT];
    let p = skeleton.forward_kinematics(skeleton.offsets_m[0], &q);
    let mut f = MvnxFrame::new(frame_type, 0.0, -1);
    f.set(
        Element::Orientation,
        q.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect(),
    );
    f.set(
        Element::Position,
        p.iter().flat_map(|v| v.to_array()).map(six).collect(),
    );
    f
}

/// Normal frame `i` at 240 Hz: the trunk sways a few millimetres, feet planted.
/// With `full`, every element a full MVN export holds.
pub fn standing_frame(skeleton: &Skeleton, i: usize, full: bool) -> MvnxFrame {
    let t = i as f32 / 240.0;
    let sway = 0.01 * (t * 0.7).sin();
    let mut q = [Quat::IDENTITY; SEGMENT_COUNT];
    for s in [
        Segment::L5,
        Segment::L3,
        Segment::T12,
        Segment::T8,
        Segment::Neck,
        Segment::Head,
    ] {
        q[s.index()] = Quat::from_rotation_x(sway) * Quat::from_rotation_y(0.5 * sway);
    }
    let pos = skeleton.forward_kinematics(skeleton.offsets_m[0], &q);
    let mut f = MvnxFrame::new(
        FrameType::Normal,
        (i as f64 * 1000.0 / 240.0).floor(),
        i as i64,
    );
    f.tc = Some(format!("00:00:{:02}:{:03}", (i / 240) % 60, i % 240));
    f.ms = Some(1_796_000_000_000.0 + (i as f64 * 1000.0 / 240.0).floor());
    f.set(
        Element::Orientation,
        q.iter()
            .flat_map(|q| [q.w, q.x, q.y, q.z])
            .map(six)
            .collect(),
    );
    f.set(
        Element::Position,
        pos.iter().flat_map(|v| v.to_array()).map(six).collect(),
    );
    if full {
        let wobble = |n: usize, scale: f32| -> Vec<f32> {
            (0..n)
                .map(|k| six(scale * ((k as f32) * 0.37 + t * 3.1).sin()))
                .collect()
        };
        let n = 3 * SEGMENT_COUNT;
        f.set(Element::Velocity, wobble(n, 0.004));
        f.set(Element::Acceleration, wobble(n, 0.08));
        f.set(Element::AngularVelocity, wobble(n, 0.006));
        f.set(Element::AngularAcceleration, wobble(n, 0.3));
        f.set(Element::FootContacts, vec![1.0; 4]);
        let s = 3 * SENSOR_SEGMENTS.len();
        f.set(Element::SensorFreeAcceleration, wobble(s, 0.05));
        f.set(Element::SensorMagneticField, wobble(s, 0.9));
        f.set(
            Element::SensorOrientation,
            wobble(4 * SENSOR_SEGMENTS.len(), 0.99),
        );
        f.set(Element::JointAngle, wobble(3 * (SEGMENT_COUNT - 1), 12.0));
        f.set(
            Element::JointAngleXzy,
            wobble(3 * (SEGMENT_COUNT - 1), 12.0),
        );
        f.set(
            Element::JointAngleErgo,
            wobble(3 * ERGONOMIC_JOINTS.len(), 9.0),
        );
        f.set(
            Element::CenterOfMass,
            vec![0.0, 0.0, six(0.97 + 0.001 * sway)],
        );
    }
    f
}

/// A whole MVNX 4 take: the three v4 calibration frames, then `frames` standing
/// frames with every element. Returns the sink, flushed.
pub fn write_standing_mvnx<W: Write>(out: W, skeleton: &Skeleton, frames: usize) -> io::Result<W> {
    let mut w = MvnxWriter::new(out, &mvnx_header(skeleton))?;
    for t in [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb] {
        w.write_frame(&calibration_frame(skeleton, t))?;
    }
    for i in 0..frames {
        w.write_frame(&standing_frame(skeleton, i, true))?;
    }
    let mut out = w.finish()?;
    out.flush()?;
    Ok(out)
}

/// A 100 Hz OpenGo export of quiet standing: pressures on Moticon's 0.25 N/cm²
/// grid, gravity on the accelerometers, every `gap_every`-th row of the right
/// insole missing (0 for none).
pub fn standing_export(rows: usize, insole_size: u8, gap_every: usize) -> OpenGoExport {
    let mut header = OpenGoHeader::new(OpenGoFormat::Current);
    header.start_time = chrono::NaiveDate::from_ymd_opt(2026, 12, 12)
        .and_then(|d| d.and_hms_milli_opt(10, 0, 0, 0));
    header.duration_s = Some(rows as f64 / 100.0);
    header.left_serial = Some("SN0001".into());
    header.right_serial = Some("SN0002".into());
    header.insole_size = Some(insole_size);
    header.recording_type = Some("normal".into());
    header.name = Some("standing".into());
    let time_s: Vec<f64> = (0..rows).map(|i| i as f64 / 100.0).collect();
    let mut channels = Vec::new();
    for side in Side::BOTH {
        for quantity in Quantity::all() {
            let present: Vec<bool> = (0..rows)
                .map(|i| side == Side::Left || gap_every == 0 || i % gap_every != 0)
                .collect();
            let values = (0..rows)
                .map(|i| {
                    if !present[i] {
                        return f32::NAN;
                    }
                    let t = i as f32 / 100.0;
                    let sway = (t * 0.7).sin();
                    match quantity {
                        Quantity::Pressure(c) => {
                            ((4.0 + 2.0 * sway * (c as f32 - 8.0) / 8.0) * 4.0)
                                .round()
                                .max(0.0)
                                / 4.0
                        }
                        Quantity::Acceleration(2) => 1.0 - (0.002 * sway * 2048.0).round() / 2048.0,
                        Quantity::Acceleration(_) => (0.01 * sway * 2048.0).round() / 2048.0,
                        Quantity::AngularRate(a) => {
                            (0.5 * sway * (a as f32 + 1.0) / 0.07).round() * 0.07
                        }
                        Quantity::TotalForce => (370.0 + 10.0 * sway).round(),
                        Quantity::Cop(a) => {
                            (1e6 * (0.02 * sway + if a == 0 { -0.1 } else { 0.0 })).round() / 1e6
                        }
                    }
                })
                .collect();
            channels.push(Channel {
                side,
                quantity,
                values,
                present,
            });
        }
    }
    let steps = ExtraColumn {
        name: "left steps[]".into(),
        values: vec![None; rows],
    };
    OpenGoExport {
        header,
        time_s,
        channels,
        extras: vec![steps],
    }
}
