//! The fixed-size items of the MVN stream's per-sample messages. Every number
//! is big-endian; floats are IEEE-754 float32.

/// An item read from (and written to) a fixed number of bytes.
pub trait Item: Sized + Copy {
    /// The sizes this item may have on the wire (two where versions differ).
    const SIZES: &'static [usize];
    /// Reads from exactly one of [`Item::SIZES`] bytes.
    fn read(b: &[u8]) -> Self;
    fn write(&self, out: &mut Vec<u8>);
    /// The bytes [`Item::write`] appends.
    fn wire_len(&self) -> usize {
        Self::SIZES[0]
    }
}

fn f32_at(b: &[u8], o: usize) -> f32 {
    f32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn i32_at(b: &[u8], o: usize) -> i32 {
    i32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]])
}

fn vec3_at(b: &[u8], o: usize) -> [f32; 3] {
    [f32_at(b, o), f32_at(b, o + 4), f32_at(b, o + 8)]
}

fn quat_at(b: &[u8], o: usize) -> [f32; 4] {
    [
        f32_at(b, o),
        f32_at(b, o + 4),
        f32_at(b, o + 8),
        f32_at(b, o + 12),
    ]
}

fn put(out: &mut Vec<u8>, values: &[f32]) {
    for v in values {
        out.extend_from_slice(&v.to_be_bytes());
    }
}

/// 01: a segment's position and Euler rotation, in the Y-up frame of type 01
/// (positions in cm according to Xsens's SDK; rotations in degrees).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EulerItem {
    pub segment_id: i32,
    pub position: [f32; 3],
    pub rotation_deg: [f32; 3],
}

impl Item for EulerItem {
    const SIZES: &'static [usize] = &[28];
    fn read(b: &[u8]) -> Self {
        EulerItem {
            segment_id: i32_at(b, 0),
            position: vec3_at(b, 4),
            rotation_deg: vec3_at(b, 16),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.segment_id.to_be_bytes());
        put(out, &self.position);
        put(out, &self.rotation_deg);
    }
}

/// 02 and 05: a segment's position (m) and orientation (w, x, y, z); Z up,
/// right-handed for 02.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct QuatItem {
    pub segment_id: i32,
    pub position_m: [f32; 3],
    pub orientation_wxyz: [f32; 4],
}

impl Item for QuatItem {
    const SIZES: &'static [usize] = &[32];
    fn read(b: &[u8]) -> Self {
        QuatItem {
            segment_id: i32_at(b, 0),
            position_m: vec3_at(b, 4),
            orientation_wxyz: quat_at(b, 16),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.segment_id.to_be_bytes());
        put(out, &self.position_m);
        put(out, &self.orientation_wxyz);
    }
}

/// 03: a virtual marker's position (m).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct MarkerItem {
    pub point_id: i32,
    pub position_m: [f32; 3],
}

impl Item for MarkerItem {
    const SIZES: &'static [usize] = &[16];
    fn read(b: &[u8]) -> Self {
        MarkerItem {
            point_id: i32_at(b, 0),
            position_m: vec3_at(b, 4),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.point_id.to_be_bytes());
        put(out, &self.position_m);
    }
}

/// 20: a joint's rotation (degrees) between two points (ID = 256 × segment +
/// local point).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct JointAngleItem {
    pub parent_point: i32,
    pub child_point: i32,
    pub rotation_deg: [f32; 3],
}

impl Item for JointAngleItem {
    const SIZES: &'static [usize] = &[20];
    fn read(b: &[u8]) -> Self {
        JointAngleItem {
            parent_point: i32_at(b, 0),
            child_point: i32_at(b, 4),
            rotation_deg: vec3_at(b, 8),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.parent_point.to_be_bytes());
        out.extend_from_slice(&self.child_point.to_be_bytes());
        put(out, &self.rotation_deg);
    }
}

/// 21: a segment's position (m), velocity (m/s) and acceleration (m/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LinearItem {
    pub segment_id: i32,
    pub position_m: [f32; 3],
    pub velocity_m_s: [f32; 3],
    pub acceleration_m_s2: [f32; 3],
}

impl Item for LinearItem {
    const SIZES: &'static [usize] = &[40];
    fn read(b: &[u8]) -> Self {
        LinearItem {
            segment_id: i32_at(b, 0),
            position_m: vec3_at(b, 4),
            velocity_m_s: vec3_at(b, 16),
            acceleration_m_s2: vec3_at(b, 28),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.segment_id.to_be_bytes());
        put(out, &self.position_m);
        put(out, &self.velocity_m_s);
        put(out, &self.acceleration_m_s2);
    }
}

/// 22: a segment's orientation (w, x, y, z), angular velocity (rad/s) and
/// angular acceleration (rad/s²).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AngularItem {
    pub segment_id: i32,
    pub orientation_wxyz: [f32; 4],
    pub angular_velocity_rad_s: [f32; 3],
    pub angular_acceleration_rad_s2: [f32; 3],
}

impl Item for AngularItem {
    const SIZES: &'static [usize] = &[44];
    fn read(b: &[u8]) -> Self {
        AngularItem {
            segment_id: i32_at(b, 0),
            orientation_wxyz: quat_at(b, 4),
            angular_velocity_rad_s: vec3_at(b, 20),
            angular_acceleration_rad_s2: vec3_at(b, 32),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.segment_id.to_be_bytes());
        put(out, &self.orientation_wxyz);
        put(out, &self.angular_velocity_rad_s);
        put(out, &self.angular_acceleration_rad_s2);
    }
}

/// 23: a tracker's orientation, free acceleration (m/s², gravity removed),
/// magnetic field, and in Xsens's SDK layout (68 bytes) also its acceleration
/// (m/s²) and angular velocity (rad/s); the specification's layout is 44 bytes.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TrackerItem {
    pub segment_id: i32,
    pub orientation_wxyz: [f32; 4],
    pub free_acceleration_m_s2: [f32; 3],
    pub acceleration_m_s2: Option<[f32; 3]>,
    pub angular_velocity_rad_s: Option<[f32; 3]>,
    /// Normalised to the field at calibration (a.u.).
    pub magnetic_field: [f32; 3],
}

impl Item for TrackerItem {
    const SIZES: &'static [usize] = &[44, 68];
    fn read(b: &[u8]) -> Self {
        let long = b.len() >= 68;
        TrackerItem {
            segment_id: i32_at(b, 0),
            orientation_wxyz: quat_at(b, 4),
            free_acceleration_m_s2: vec3_at(b, 20),
            acceleration_m_s2: long.then(|| vec3_at(b, 32)),
            angular_velocity_rad_s: long.then(|| vec3_at(b, 44)),
            magnetic_field: vec3_at(b, if long { 56 } else { 32 }),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(&self.segment_id.to_be_bytes());
        put(out, &self.orientation_wxyz);
        put(out, &self.free_acceleration_m_s2);
        if let (Some(a), Some(w)) = (self.acceleration_m_s2, self.angular_velocity_rad_s) {
            put(out, &a);
            put(out, &w);
        }
        put(out, &self.magnetic_field);
    }
    fn wire_len(&self) -> usize {
        if self.acceleration_m_s2.is_some() && self.angular_velocity_rad_s.is_some() {
            68
        } else {
            44
        }
    }
}

/// 24: the centre of mass's position (m), and in some versions its velocity
/// (m/s) and acceleration (m/s²). No segment ID.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CentreOfMass {
    pub position_m: [f32; 3],
    pub velocity_m_s: Option<[f32; 3]>,
    pub acceleration_m_s2: Option<[f32; 3]>,
}

impl Item for CentreOfMass {
    const SIZES: &'static [usize] = &[12, 36];
    fn read(b: &[u8]) -> Self {
        let long = b.len() >= 36;
        CentreOfMass {
            position_m: vec3_at(b, 0),
            velocity_m_s: long.then(|| vec3_at(b, 12)),
            acceleration_m_s2: long.then(|| vec3_at(b, 24)),
        }
    }
    fn write(&self, out: &mut Vec<u8>) {
        put(out, &self.position_m);
        if let (Some(v), Some(a)) = (self.velocity_m_s, self.acceleration_m_s2) {
            put(out, &v);
            put(out, &a);
        }
    }
    fn wire_len(&self) -> usize {
        if self.velocity_m_s.is_some() && self.acceleration_m_s2.is_some() {
            36
        } else {
            12
        }
    }
}
