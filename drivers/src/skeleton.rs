//! The skeleton: each segment's rest offset (its origin in its parent's frame, metres),
//! and forward kinematics from global orientations.

use glam::{Quat, Vec3};
use thiserror::Error;

use crate::body::{SEGMENT_COUNT, Segment};

/// Rest offsets of the 23-segment body, in metres, Z up.
///
/// `offsets_m[s]` is segment `s`'s origin expressed in its parent's frame with the
/// body in the identity pose (every orientation the identity quaternion). For the
/// root (pelvis) it is the pelvis origin's global position in that pose, so that its
/// Z is the rest height of the hips.
#[derive(Clone, Debug, PartialEq)]
pub struct Skeleton {
    pub offsets_m: [Vec3; SEGMENT_COUNT],
}

#[derive(Debug, Error, PartialEq)]
pub enum SkeletonError {
    #[error("a skeleton needs the full 23-segment body; got {0} segments")]
    NotFullBody(usize),
    #[error("orientation of segment {segment} is not a unit quaternion (norm {norm})")]
    NotUnit { segment: Segment, norm: f32 },
}

impl Skeleton {
    /// Rest offsets from one pose given as global orientations (w, x, y, z unit
    /// quaternions) and global positions, both in segment order: each segment's
    /// offset is its position relative to its parent, rotated back into the parent's
    /// frame. In the identity pose this is just the position difference.
    pub fn from_pose(
        orientations: &[Quat],
        positions_m: &[Vec3],
    ) -> Result<Skeleton, SkeletonError> {
        if orientations.len() != SEGMENT_COUNT || positions_m.len() != SEGMENT_COUNT {
            return Err(SkeletonError::NotFullBody(
                orientations.len().min(positions_m.len()),
            ));
        }
        let mut offsets_m = [Vec3::ZERO; SEGMENT_COUNT];
        for s in Segment::ALL {
            let i = s.index();
            offsets_m[i] = match s.parent() {
                None => positions_m[i],
                Some(p) => {
                    let q = orientations[p.index()];
                    let norm = q.length();
                    if (norm - 1.0).abs() > 1e-3 {
                        return Err(SkeletonError::NotUnit { segment: p, norm });
                    }
                    q.normalize().inverse() * (positions_m[i] - positions_m[p.index()])
                }
            };
        }
        Ok(Skeleton { offsets_m })
    }

    /// Length of the bone from a segment's parent origin to its own origin, metres.
    pub fn bone_length_m(&self, segment: Segment) -> f32 {
        match segment.parent() {
            None => 0.0,
            Some(_) => self.offsets_m[segment.index()].length(),
        }
    }

    /// Global segment origins from global orientations and the root's position.
    pub fn forward_kinematics(
        &self,
        root_position_m: Vec3,
        orientations: &[Quat; SEGMENT_COUNT],
    ) -> [Vec3; SEGMENT_COUNT] {
        let mut out = [Vec3::ZERO; SEGMENT_COUNT];
        // Segment order lists every parent before its children.
        for s in Segment::ALL {
            let i = s.index();
            out[i] = match s.parent() {
                None => root_position_m,
                Some(p) => out[p.index()] + orientations[p.index()] * self.offsets_m[i],
            };
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn identity_pose_offsets_are_position_differences() {
        let positions: Vec<Vec3> = (0..SEGMENT_COUNT)
            .map(|i| Vec3::new(i as f32, 0.5 * i as f32, 1.0))
            .collect();
        let sk = Skeleton::from_pose(&[Quat::IDENTITY; SEGMENT_COUNT], &positions).unwrap();
        assert_eq!(sk.offsets_m[0], Vec3::new(0.0, 0.0, 1.0));
        // LeftToe (22) hangs from LeftFoot (21).
        assert_eq!(sk.offsets_m[22], Vec3::new(1.0, 0.5, 0.0));
        assert_eq!(sk.bone_length_m(Segment::Pelvis), 0.0);
    }

    #[test]
    fn forward_kinematics_inverts_from_pose() {
        let positions: Vec<Vec3> = (0..SEGMENT_COUNT)
            .map(|i| Vec3::new((i as f32).sin(), (i as f32).cos(), 0.1 * i as f32))
            .collect();
        let orientations: Vec<Quat> = (0..SEGMENT_COUNT)
            .map(|i| Quat::from_axis_angle(Vec3::new(1.0, 2.0, 3.0).normalize(), 0.3 * i as f32))
            .collect();
        let sk = Skeleton::from_pose(&orientations, &positions).unwrap();
        let q: [Quat; SEGMENT_COUNT] = orientations.clone().try_into().unwrap();
        let back = sk.forward_kinematics(positions[0], &q);
        for (a, b) in back.iter().zip(&positions) {
            assert!((*a - *b).length() < 1e-5, "{a} vs {b}");
        }
    }

    #[test]
    fn partial_body_is_refused() {
        let err = Skeleton::from_pose(&[Quat::IDENTITY; 15], &[Vec3::ZERO; 15]).unwrap_err();
        assert_eq!(err, SkeletonError::NotFullBody(15));
        assert!(err.to_string().contains("23-segment"));
    }
}
