//! The suit's motion alone on the 100 Hz timeline, for what reads a take's
//! motion without its insoles (inference, footskate and its cleanup): an
//! MVNX file at any frame rate becomes the dataset's 100 Hz poses by the
//! same slerp and forward kinematics as a synced take's ([`motion_at`]).

use underfoot_drivers::SEGMENT_COUNT;
use underfoot_drivers::skeleton::Skeleton;

use crate::ALIGNED_RATE_HZ;
use crate::error::SyncError;
use crate::resample::motion_at;
use crate::track::MotionTrack;

/// A motion at [`ALIGNED_RATE_HZ`], flat as the dataset's columns hold it.
#[derive(Clone, Debug, PartialEq)]
pub struct ResampledMotion {
    /// Suit-clock time of each frame, seconds: the track's first frame's time
    /// plus `k / 100`.
    pub time_s: Vec<f64>,
    /// Per frame, per segment ([`underfoot_drivers::Segment::ALL`] order) the
    /// global orientation as w, x, y, z: frames x 92.
    pub orientations_wxyz: Vec<f32>,
    /// Per frame, per segment the global position, metres (MVN's frame, z
    /// up): frames x 69. Forward kinematics of the orientations on
    /// `skeleton` from the interpolated pelvis; interpolated linearly where
    /// the file has no calibration pose.
    pub positions_m: Vec<f32>,
    /// The track's skeleton (from the MVNX calibration), if it had one.
    pub skeleton: Option<Skeleton>,
}

impl ResampledMotion {
    pub fn frames(&self) -> usize {
        self.time_s.len()
    }

    /// Pelvis positions, metres: frames x 3.
    pub fn pelvis_m(&self) -> Vec<f32> {
        self.positions_m
            .chunks_exact(SEGMENT_COUNT * 3)
            .flat_map(|p| [p[0], p[1], p[2]])
            .collect()
    }
}

/// The track on the 100 Hz timeline from its first frame to its last (a
/// frame at every 10 ms that the track spans; none past its end).
pub fn resample_motion(track: &MotionTrack) -> Result<ResampledMotion, SyncError> {
    if track.is_empty() {
        return Err(SyncError::Input {
            file: track.source.clone(),
            what: "no frames".into(),
        });
    }
    let t0 = track.time_s(0);
    let frames = ((track.end_s() - t0) * ALIGNED_RATE_HZ).floor() as usize + 1;
    let mut motion = ResampledMotion {
        time_s: Vec::with_capacity(frames),
        orientations_wxyz: Vec::with_capacity(frames * SEGMENT_COUNT * 4),
        positions_m: Vec::with_capacity(frames * SEGMENT_COUNT * 3),
        skeleton: track.skeleton.clone(),
    };
    for k in 0..frames {
        let after_s = k as f64 / ALIGNED_RATE_HZ;
        let (q, p, _, _) = motion_at(track, after_s * track.rate_hz);
        motion.time_s.push(t0 + after_s);
        motion
            .orientations_wxyz
            .extend(q.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
        motion
            .positions_m
            .extend(p.iter().flat_map(|v| v.to_array()));
    }
    Ok(motion)
}

#[cfg(test)]
mod tests {
    use glam::{Quat, Vec3};
    use underfoot_drivers::mvnx::{Element, FrameType, MvnxFrame, full_body_header};

    use super::*;

    const RATE_HZ: f64 = 240.0;
    /// The whole body turns about z at this rate, rad per 240 Hz frame.
    const TURN_RAD: f32 = 0.05;
    /// The pelvis walks along x at this speed, m/s.
    const SPEED_M_S: f32 = 1.2;

    /// A rest pose: the segments spread along y and z from a pelvis at 0.95 m.
    fn rest_m() -> Vec<Vec3> {
        (0..SEGMENT_COUNT)
            .map(|s| Vec3::new(0.0, 0.03 * s as f32, 0.95 - 0.02 * s as f32))
            .collect()
    }

    /// The pose of 240 Hz frame `k`: every segment turned by `k * TURN_RAD`
    /// about z, so that each sits at pelvis + R_z (rest - rest pelvis).
    fn pose(k: f32) -> (Quat, Vec<Vec3>) {
        let r = Quat::from_rotation_z(k * TURN_RAD);
        let rest = rest_m();
        let pelvis = rest[0] + Vec3::X * SPEED_M_S * k / RATE_HZ as f32;
        (
            r,
            rest.iter().map(|p| pelvis + r * (*p - rest[0])).collect(),
        )
    }

    /// One second at 240 Hz (241 frames) from suit time 1.5 s, with the
    /// identity calibration frame of the rest pose.
    fn track() -> MotionTrack {
        let rest = rest_m();
        let skeleton = Skeleton::from_pose(&[Quat::IDENTITY; SEGMENT_COUNT], &rest).unwrap();
        let mut header = full_body_header(&skeleton, "S1", "a turn", &[]);
        header.frame_rate_hz = RATE_HZ;
        let frame = |kind, time_ms, index, q: Quat, p: &[Vec3]| {
            let mut f = MvnxFrame::new(kind, time_ms, index);
            let qs = [q.w, q.x, q.y, q.z];
            f.set(Element::Orientation, qs.repeat(SEGMENT_COUNT));
            f.set(
                Element::Position,
                p.iter().flat_map(|v| v.to_array()).collect(),
            );
            f
        };
        let calibration = [frame(FrameType::Identity, 0.0, -1, Quat::IDENTITY, &rest)];
        let frames: Vec<MvnxFrame> = (0..=240)
            .map(|k| {
                let (q, p) = pose(k as f32);
                let time_ms = 1500.0 + (k as f64 * 1000.0 / RATE_HZ).floor();
                frame(FrameType::Normal, time_ms, k, q, &p)
            })
            .collect();
        MotionTrack::from_mvnx("turn.mvnx", &header, &calibration, &frames).unwrap()
    }

    #[test]
    fn a_240_hz_take_becomes_100_hz_frames_by_slerp_and_forward_kinematics() {
        let m = resample_motion(&track()).unwrap();
        // 1 s from 1.5 s: frames at 1.50, 1.51, ..., 2.50 s.
        assert_eq!(m.frames(), 101);
        assert_eq!(m.orientations_wxyz.len(), 101 * 92);
        assert_eq!(m.positions_m.len(), 101 * 69);
        assert!((m.time_s[0] - 1.5).abs() < 1e-12);
        assert!((m.time_s[1] - 1.51).abs() < 1e-12);
        assert!((m.time_s[100] - 2.5).abs() < 1e-12);
        assert!(m.skeleton.is_some());

        // 100 Hz frame 1 is 240 Hz frame 2.4: between frames 2 and 3, 0.4 of
        // the way, a turn of 0.12 rad about z: q = (cos 0.06, 0, 0, sin 0.06).
        let q = &m.orientations_wxyz[92..96];
        let want = [0.06f32.cos(), 0.0, 0.0, 0.06f32.sin()];
        for (got, want) in q.iter().zip(want) {
            assert!((got - want).abs() < 1e-6, "{q:?} against {want:?}");
        }
        // Every segment has the pelvis's orientation here.
        assert_eq!(&m.orientations_wxyz[92 + 4 * 22..96 + 4 * 22], q);

        // Positions against the file's own: where a 100 Hz frame falls on a
        // 240 Hz frame (every 5th: 240 Hz frame 12k) they are the MVNX's
        // positions to within f32 rounding (1e-5 m); in between, the pose the
        // take had at that instant (the turn and the walk are uniform), so
        // forward kinematics does not cut the arc that linear interpolation
        // of the positions would (0.2 mm on the farthest segment, 0.8 m from
        // the pelvis turning 0.05 rad a frame).
        for k in 0..m.frames() {
            let (_, want) = pose(2.4 * k as f32);
            let got = &m.positions_m[k * 69..(k + 1) * 69];
            for (s, w) in want.iter().enumerate() {
                let g = Vec3::from_slice(&got[3 * s..3 * s + 3]);
                assert!(
                    g.distance(*w) < 1e-5,
                    "frame {k}, segment {s}: {g} against {w}"
                );
            }
        }
        let pelvis = m.pelvis_m();
        assert_eq!(pelvis.len(), 101 * 3);
        // 0.5 s in: 0.6 m along x from the rest pelvis.
        assert!((pelvis[50 * 3] - 0.6).abs() < 1e-5, "{}", pelvis[150]);
    }

    #[test]
    fn an_empty_track_is_an_error_naming_its_file() {
        let mut t = track();
        t.orientations.clear();
        t.positions_m.clear();
        let e = resample_motion(&t).unwrap_err().to_string();
        assert_eq!(e, "turn.mvnx: no frames");
    }
}
