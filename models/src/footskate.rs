//! Footskate: the four contact points under the feet (heel under the ankle,
//! toe under the ball of the foot, as in the published cleanup), their heights,
//! and the footskate measure of the thesis's section 5.5.4: the mean horizontal
//! speed of the contact points while they are in contact (m/s).
//!
//! Motions here are 23-segment MVN bodies at 100 Hz: positions frames x 69
//! (metres, Z up), orientations frames x 92 (global, w, x, y, z). Contact
//! labels are ordered left heel, left toe, right heel, right toe, as
//! everywhere in underfoot.

use std::fmt;
use std::path::Path;

use glam::Vec3;
use underfoot_drivers::body::Segment;
use underfoot_drivers::motion::quat_wxyz;
use underfoot_drivers::skeleton::Skeleton;

/// The published regression of the contact points' heights from the foot's
/// length (ankle to ball of the foot, metres): toe height, heel height, in
/// foot lengths (`footskate.py`'s `fh_coeffs`, in its order foot, ankle).
pub const FOOT_HEIGHT_PER_LENGTH: [f64; 2] = [0.096244677901268, 0.5001924633979797];

/// The segment each contact point hangs from, in label order (left heel,
/// left toe, right heel, right toe): the heel under the ankle (the foot
/// segment's origin), the toe under the ball of the foot (the toe segment's).
pub const CONTACT_PARENTS: [Segment; 4] = [
    Segment::LeftFoot,
    Segment::LeftToe,
    Segment::RightFoot,
    Segment::RightToe,
];

/// Names of the four contact labels, in order.
pub const LOCATIONS: [&str; 4] = ["left_heel", "left_toe", "right_heel", "right_toe"];

/// Where the heights of the contact points came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum HeightSource {
    /// The rest pose stands on the floor (an MVNX identity frame): each
    /// point is at the floor in that pose.
    RestPose,
    /// The published regression from the foot's length (what a motion
    /// without an identity pose gets).
    Regression,
}

/// How far below its parent's origin each contact point hangs, metres, along
/// the parent's rest-pose vertical (the published contact joints: identity
/// orientation relative to their parent, offset (0, 0, -height)). No
/// default: heights are measured (a rest pose) or regressed, never assumed.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct FootHeights {
    pub heel_m: f32,
    pub toe_m: f32,
    pub source: HeightSource,
}

impl FootHeights {
    /// The published regression from a foot length (ankle to ball, metres).
    pub fn regressed(foot_length_m: f32) -> FootHeights {
        let l = f64::from(foot_length_m);
        FootHeights {
            toe_m: (l * FOOT_HEIGHT_PER_LENGTH[0]) as f32,
            heel_m: (l * FOOT_HEIGHT_PER_LENGTH[1]) as f32,
            source: HeightSource::Regression,
        }
    }

    /// The regression from a skeleton's feet: the mean of the two feet's
    /// ankle-to-ball lengths, as the published code averages them.
    pub fn regressed_from_skeleton(skeleton: &Skeleton) -> FootHeights {
        let l = 0.5
            * (skeleton.bone_length_m(Segment::LeftToe)
                + skeleton.bone_length_m(Segment::RightToe));
        FootHeights::regressed(l)
    }

    /// The regression from the first frame of positions (frames x 69): the
    /// ankle-to-ball distance is a bone, the same in every frame.
    pub fn regressed_from_positions(positions: &[f32]) -> FootHeights {
        let p = |s: Segment| Vec3::from_slice(&positions[3 * s.index()..3 * s.index() + 3]);
        let l = 0.5
            * ((p(Segment::LeftToe) - p(Segment::LeftFoot)).length()
                + (p(Segment::RightToe) - p(Segment::RightFoot)).length());
        FootHeights::regressed(l)
    }

    /// The heights at which the points touch the floor in a rest pose that
    /// stands on it (`skeleton`'s root offset is then the pelvis's rest
    /// position above the floor, as in an MVNX identity frame): the mean of
    /// both feet's ankle and ball heights. None when that pose does not stand
    /// on a floor at z = 0 (ankles 2-25 cm up, balls 0-15 cm up (within 1 cm
    /// of rounding below), both feet
    /// within 2 cm of each other).
    pub fn from_rest_pose(skeleton: &Skeleton) -> Option<FootHeights> {
        let rest = skeleton.forward_kinematics(
            skeleton.offsets_m[0],
            &[glam::Quat::IDENTITY; underfoot_drivers::body::SEGMENT_COUNT],
        );
        let z = |s: Segment| rest[s.index()].z;
        let (la, ra) = (z(Segment::LeftFoot), z(Segment::RightFoot));
        let (lt, rt) = (z(Segment::LeftToe), z(Segment::RightToe));
        let plausible = (0.02..0.25).contains(&la)
            && (0.02..0.25).contains(&ra)
            && (-0.01..0.15).contains(&lt)
            && (-0.01..0.15).contains(&rt)
            && (la - ra).abs() < 0.02
            && (lt - rt).abs() < 0.02;
        plausible.then_some(FootHeights {
            heel_m: 0.5 * (la + ra),
            toe_m: 0.5 * (lt + rt),
            source: HeightSource::RestPose,
        })
    }

    /// Height of contact point `l` (label order) below its parent, metres.
    pub fn of(&self, l: usize) -> f32 {
        if l.is_multiple_of(2) {
            self.heel_m
        } else {
            self.toe_m
        }
    }
}

/// The four contact points of every frame, metres, label order: each parent's
/// position plus its orientation applied to (0, 0, -height).
pub fn contact_points(
    positions: &[f32],
    orientations: &[f32],
    frames: usize,
    heights: &FootHeights,
) -> Vec<[Vec3; 4]> {
    (0..frames)
        .map(|f| {
            std::array::from_fn(|l| {
                let s = CONTACT_PARENTS[l].index();
                let p = &positions[f * 69 + 3 * s..f * 69 + 3 * s + 3];
                let q = &orientations[f * 92 + 4 * s..f * 92 + 4 * s + 4];
                let q = quat_wxyz(q[0], q[1], q[2], q[3]).normalize();
                Vec3::from_slice(p) + q * Vec3::new(0.0, 0.0, -heights.of(l))
            })
        })
        .collect()
}

/// The footskate of a motion: mean horizontal speed of each contact point
/// over the frame steps (t, t + 1) in which it is in contact at both ends.
/// The default is the measure of a motion never in contact (no step).
#[derive(Clone, Debug, Default, PartialEq, serde::Serialize)]
pub struct Footskate {
    /// Per location (label order), m/s; None without any step in contact.
    pub per_location_m_s: [Option<f64>; 4],
    /// Over every location's steps together, m/s; None without any.
    pub overall_m_s: Option<f64>,
    /// Steps in contact per location.
    pub steps: [usize; 4],
}

/// The footskate measure of contact points (frames x 4, metres) under
/// `contacts` (frames x 4 labels) at `rate_hz`.
pub fn footskate(points: &[[Vec3; 4]], contacts: &[[bool; 4]], rate_hz: f64) -> Footskate {
    let mut sum = [0.0f64; 4];
    let mut steps = [0usize; 4];
    let n = points.len().min(contacts.len());
    for t in 1..n {
        for l in 0..4 {
            if contacts[t - 1][l] && contacts[t][l] {
                let d = points[t][l] - points[t - 1][l];
                sum[l] += f64::from(d.x.hypot(d.y)) * rate_hz;
                steps[l] += 1;
            }
        }
    }
    let all: usize = steps.iter().sum();
    Footskate {
        per_location_m_s: std::array::from_fn(|l| (steps[l] > 0).then(|| sum[l] / steps[l] as f64)),
        overall_m_s: (all > 0).then(|| sum.iter().sum::<f64>() / all as f64),
        steps,
    }
}

/// A footskate (m/s) to four decimals, `-` when there is none (no step in
/// contact).
pub(crate) fn speed_text(m_s: Option<f64>) -> String {
    m_s.map_or("-".to_string(), |x| format!("{x:.4}"))
}

/// A motion's footskate as `underfoot footskate` reports it: the file, its
/// frames at 100 Hz, the measure and the contact points' heights; as text
/// (a line, then one per location) or [`FootskateSummary::json`].
pub struct FootskateSummary<'a> {
    pub input: &'a Path,
    pub frames: usize,
    pub footskate: &'a Footskate,
    pub heights: &'a FootHeights,
}

impl FootskateSummary<'_> {
    /// One JSON object; the heights' f32 values as written.
    pub fn json(&self) -> serde_json::Value {
        let fs = self.footskate;
        let per: serde_json::Map<String, serde_json::Value> = LOCATIONS
            .iter()
            .zip(fs.per_location_m_s)
            .map(|(n, v)| (format!("{n}_m_s"), serde_json::json!(v)))
            .collect();
        serde_json::json!({
            "footskate_m_s": fs.overall_m_s,
            "per_location": per,
            "steps_in_contact": fs.steps,
            "frames": self.frames,
            "heights": crate::written::json(self.heights),
        })
    }
}

impl fmt::Display for FootskateSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let fs = self.footskate;
        write!(
            f,
            "{}: {} frames at 100 Hz; footskate {} m/s (mean horizontal speed of the contact points in contact)",
            self.input.display(),
            self.frames,
            speed_text(fs.overall_m_s)
        )?;
        for (l, n) in LOCATIONS.iter().enumerate() {
            write!(
                f,
                "\n  {n:<10} {} m/s over {} steps",
                speed_text(fs.per_location_m_s[l]),
                fs.steps[l]
            )?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use underfoot_drivers::body::SEGMENT_COUNT;

    fn still_body(frames: usize) -> (Vec<f32>, Vec<f32>) {
        let positions: Vec<f32> = (0..frames)
            .flat_map(|_| (0..SEGMENT_COUNT).flat_map(|s| [s as f32 * 0.1, 0.0, 1.0]))
            .collect();
        let orientations: Vec<f32> = (0..frames * SEGMENT_COUNT)
            .flat_map(|_| [1.0, 0.0, 0.0, 0.0])
            .collect();
        (positions, orientations)
    }

    #[test]
    fn the_regression_is_the_published_one() {
        // 0.2 m foot: toe 0.2 x 0.0962447 = 0.0192489 m, heel 0.2 x 0.5001925 = 0.1000385 m.
        let h = FootHeights::regressed(0.2);
        assert!((h.toe_m - 0.019_248_935).abs() < 1e-7, "{}", h.toe_m);
        assert!((h.heel_m - 0.100_038_49).abs() < 1e-7, "{}", h.heel_m);
        assert_eq!(h.source, HeightSource::Regression);
    }

    #[test]
    fn contact_points_hang_under_their_parents_along_the_parents_vertical() {
        let (p, mut q) = still_body(1);
        // Left foot pitched 90° about +Y: its -Z becomes -X.
        let s = Segment::LeftFoot.index();
        let h = std::f32::consts::FRAC_1_SQRT_2;
        q[4 * s..4 * s + 4].copy_from_slice(&[h, 0.0, h, 0.0]);
        let heights = FootHeights {
            heel_m: 0.08,
            toe_m: 0.02,
            source: HeightSource::Regression,
        };
        let c = contact_points(&p, &q, 1, &heights);
        let ankle = Vec3::new(s as f32 * 0.1, 0.0, 1.0);
        assert!((c[0][0] - (ankle + Vec3::new(-0.08, 0.0, 0.0))).length() < 1e-6);
        let toe = Segment::RightToe.index() as f32 * 0.1;
        assert!((c[0][3] - Vec3::new(toe, 0.0, 0.98)).length() < 1e-6);
    }

    #[test]
    fn footskate_is_the_mean_horizontal_speed_over_steps_in_contact() {
        // Left heel slides 1 cm a frame in x and rises (ignored); left toe
        // still; right heel in contact for one frame only (no step).
        let points: Vec<[Vec3; 4]> = (0..5)
            .map(|t| {
                [
                    Vec3::new(0.01 * t as f32, 0.0, 0.001 * t as f32),
                    Vec3::ZERO,
                    Vec3::new(t as f32, 0.0, 0.0),
                    Vec3::ZERO,
                ]
            })
            .collect();
        let contacts = vec![
            [true, true, false, false],
            [true, true, false, false],
            [true, true, true, false],
            [false, true, false, false],
            [false, true, false, false],
        ];
        let f = footskate(&points, &contacts, 100.0);
        assert_eq!(f.steps, [2, 4, 0, 0]);
        assert!((f.per_location_m_s[0].unwrap() - 1.0).abs() < 1e-5);
        assert_eq!(f.per_location_m_s[1], Some(0.0));
        assert_eq!(f.per_location_m_s[2], None);
        // Pooled: 2 steps at 1 m/s and 4 at 0 m/s.
        assert!((f.overall_m_s.unwrap() - 2.0 / 6.0).abs() < 1e-5);
    }

    #[test]
    fn the_summary_reads_per_location_with_absent_speeds_as_a_dash() {
        let fs = Footskate {
            per_location_m_s: [Some(0.0125), None, Some(0.2), Some(0.03)],
            overall_m_s: Some(0.05),
            steps: [10, 0, 4, 6],
        };
        let heights = FootHeights {
            heel_m: 0.1,
            toe_m: 0.019,
            source: HeightSource::RestPose,
        };
        let s = FootskateSummary {
            input: Path::new("walk.mvnx"),
            frames: 321,
            footskate: &fs,
            heights: &heights,
        };
        assert_eq!(
            s.to_string(),
            "walk.mvnx: 321 frames at 100 Hz; footskate 0.0500 m/s (mean horizontal speed of the contact points in contact)\n  left_heel  0.0125 m/s over 10 steps\n  left_toe   - m/s over 0 steps\n  right_heel 0.2000 m/s over 4 steps\n  right_toe  0.0300 m/s over 6 steps"
        );
        assert_eq!(
            s.json().to_string(),
            r#"{"footskate_m_s":0.05,"per_location":{"left_heel_m_s":0.0125,"left_toe_m_s":null,"right_heel_m_s":0.2,"right_toe_m_s":0.03},"steps_in_contact":[10,0,4,6],"frames":321,"heights":{"heel_m":0.1,"toe_m":0.019,"source":"rest-pose"}}"#
        );
    }

    #[test]
    fn the_default_measure_is_that_of_a_motion_never_in_contact() {
        let (positions, orientations) = still_body(5);
        let heights = FootHeights::regressed(0.2);
        let points = contact_points(&positions, &orientations, 5, &heights);
        assert_eq!(
            footskate(&points, &[[false; 4]; 5], 100.0),
            Footskate::default()
        );
    }
}
