//! Motion samples: one instant of the full body as a mocap system reports it.

use glam::{Quat, Vec3};

use crate::body::{SEGMENT_COUNT, Segment};

/// One mocap sample of the 23-segment body: global orientation (unit quaternion,
/// w, x, y, z; glam stores it as x, y, z, w) and global position of each segment's
/// origin in metres, Z up, in segment order, stamped with the device's own clock.
#[derive(Clone, Debug, PartialEq)]
pub struct MotionSample {
    /// Seconds on the suit's clock (MVNX frame `time` / 1000).
    pub device_time_s: f64,
    pub orientations: [Quat; SEGMENT_COUNT],
    pub positions_m: [Vec3; SEGMENT_COUNT],
}

impl MotionSample {
    pub fn position(&self, segment: Segment) -> Vec3 {
        self.positions_m[segment.index()]
    }

    pub fn orientation(&self, segment: Segment) -> Quat {
        self.orientations[segment.index()]
    }
}

/// Quaternion from MVN's w, x, y, z order.
pub fn quat_wxyz(w: f32, x: f32, y: f32, z: f32) -> Quat {
    Quat::from_xyzw(x, y, z, w)
}

/// A quaternion's components in MVN's w, x, y, z order.
pub fn wxyz(q: Quat) -> [f32; 4] {
    [q.w, q.x, q.y, q.z]
}
