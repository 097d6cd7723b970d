//! What the suit's software writes: the MVNX header of a subject, the calibration
//! frames, and normal frames from sampled poses with MVN's derived elements.

use glam::{Quat, Vec3};
use underfoot_drivers::mvnx::{Element, FrameType, MvnxFrame, MvnxHeader, full_body_header};
use underfoot_drivers::{SEGMENT_COUNT, Segment, Skeleton};

use crate::insole::angular_velocity;
use crate::pose::Pose;

/// The suit's frame rate under the fixed sensor model, Hz.
pub const SUIT_RATE_HZ: f64 = 240.0;

/// MVN writes six decimals; so do we, so that file sizes and parse costs are MVN's.
pub fn six(v: f32) -> f32 {
    (v * 1e6).round() / 1e6
}

/// The MVNX 4 header of a subject's take: segments with their joint points,
/// sensors, joints and foot-contact definitions as an MVN full-body export has
/// (the drivers' [`full_body_header`], which the recorder's export shares),
/// written by the simulator at the fixed sensor model's rate.
pub fn mvnx_header(skeleton: &Skeleton, subject_label: &str, comment: &str) -> MvnxHeader {
    let sensors: Vec<String> = Segment::ALL
        .into_iter()
        .filter(|s| s.has_sensor())
        .map(|s| s.label().to_string())
        .collect();
    MvnxHeader {
        mvn_version: Some(format!("underfoot-sim {}", env!("CARGO_PKG_VERSION"))),
        frame_rate_hz: SUIT_RATE_HZ,
        ..full_body_header(skeleton, subject_label, comment, &sensors)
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

/// The three calibration frames MVNX 4 writes before the normal frames.
pub const CALIBRATION: [FrameType; 3] =
    [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb];

/// Frame `index` of a take from the poses at frames `index - 2 ..= index + 2`
/// (the derivatives are central differences at `rate_hz`). `epoch_ms` is the
/// recording's start as Unix milliseconds.
pub fn normal_frame(
    window: &[Pose; 5],
    index: usize,
    epoch_ms: f64,
    derivatives: bool,
    rate_hz: f64,
    centre_of_mass: bool,
) -> MvnxFrame {
    let h = 1.0 / rate_hz;
    let time_ms = (index as f64 * 1000.0 / rate_hz).floor();
    let mut f = MvnxFrame::new(FrameType::Normal, time_ms, index as i64);
    let frames = index % rate_hz as usize;
    let secs = index / rate_hz as usize;
    f.tc = Some(format!(
        "{:02}:{:02}:{:02}:{:03}",
        secs / 3600,
        (secs / 60) % 60,
        secs % 60,
        frames
    ));
    f.ms = Some(epoch_ms + time_ms);
    let c = &window[2];
    f.set(
        Element::Orientation,
        c.orientations
            .iter()
            .flat_map(|q| {
                // MVN writes the hemisphere with w >= 0.
                let q = if q.w < 0.0 { -*q } else { *q };
                [q.w, q.x, q.y, q.z]
            })
            .map(six)
            .collect(),
    );
    f.set(Element::Position, flat(&c.positions_m));
    if derivatives {
        let vel = |a: &Pose, b: &Pose| -> [Vec3; SEGMENT_COUNT] {
            std::array::from_fn(|s| (b.positions_m[s] - a.positions_m[s]) / (2.0 * h) as f32)
        };
        let acc: [Vec3; SEGMENT_COUNT] = std::array::from_fn(|s| {
            (window[3].positions_m[s] - 2.0 * c.positions_m[s] + window[1].positions_m[s])
                / (h * h) as f32
        });
        let omega = |a: &Pose, b: &Pose| -> [Vec3; SEGMENT_COUNT] {
            std::array::from_fn(|s| angular_velocity(a.orientations[s], b.orientations[s], 2.0 * h))
        };
        let w_prev = omega(&window[0], &window[2]);
        let w_here = omega(&window[1], &window[3]);
        let w_next = omega(&window[2], &window[4]);
        let alpha: [Vec3; SEGMENT_COUNT] =
            std::array::from_fn(|s| (w_next[s] - w_prev[s]) / (2.0 * h) as f32);
        f.set(Element::Velocity, flat(&vel(&window[1], &window[3])));
        f.set(Element::Acceleration, flat(&acc));
        f.set(Element::AngularVelocity, flat(&w_here));
        f.set(Element::AngularAcceleration, flat(&alpha));
    }
    let contacts = [
        c.feet[0].heel_down,
        c.feet[0].ball_down,
        c.feet[1].heel_down,
        c.feet[1].ball_down,
    ];
    f.set(
        Element::FootContacts,
        contacts
            .iter()
            .map(|&b| if b { 1.0 } else { 0.0 })
            .collect(),
    );
    if !centre_of_mass {
        return f;
    }
    let com_v = (window[3].com_m - window[1].com_m) / (2.0 * h) as f32;
    let com_a = (window[3].com_m - 2.0 * c.com_m + window[1].com_m) / (h * h) as f32;
    f.set(
        Element::CenterOfMass,
        [c.com_m, com_v, com_a]
            .iter()
            .flat_map(|v| v.to_array())
            .map(six)
            .collect(),
    );
    f
}

fn flat(v: &[Vec3; SEGMENT_COUNT]) -> Vec<f32> {
    v.iter().flat_map(|p| p.to_array()).map(six).collect()
}
