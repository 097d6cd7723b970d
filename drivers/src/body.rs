//! The 23-segment Xsens MVN body model: segment names, parents, wire IDs and the
//! left/right mirror map.

use std::fmt;

/// Number of segments in the full MVN body (no fingers, no props).
pub const SEGMENT_COUNT: usize = 23;

/// Left or right, for insoles and for lateral body segments.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Side {
    Left,
    Right,
}

impl Side {
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];

    pub fn other(self) -> Side {
        match self {
            Side::Left => Side::Right,
            Side::Right => Side::Left,
        }
    }

    /// Lower-case name as used in the OpenGo column prefixes ("left", "right").
    pub fn name(self) -> &'static str {
        match self {
            Side::Left => "left",
            Side::Right => "right",
        }
    }
}

impl fmt::Display for Side {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// As its [`Side::name`].
#[cfg(feature = "serde")]
impl serde::Serialize for Side {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.name())
    }
}

/// Declares [`Segment`], [`Segment::ALL`] and the MVN labels from one list, so
/// the order (the wire IDs) and the labels cannot drift apart.
macro_rules! segments {
    ($($segment:ident),+ $(,)?) => {
        /// A segment of the MVN body. The discriminant is the segment's index in MVN's
        /// order; the wire ID used by MVN's network stream and MVNX files is index + 1.
        #[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
        #[repr(u8)]
        pub enum Segment {
            $($segment),+
        }

        impl Segment {
            /// All segments in MVN order (index order).
            pub const ALL: [Segment; SEGMENT_COUNT] = [$(Segment::$segment),+];
        }

        /// The label MVN uses for each segment: its variant's name.
        const LABELS: [&str; SEGMENT_COUNT] = [$(stringify!($segment)),+];
    };
}

segments!(
    Pelvis,
    L5,
    L3,
    T12,
    T8,
    Neck,
    Head,
    RightShoulder,
    RightUpperArm,
    RightForeArm,
    RightHand,
    LeftShoulder,
    LeftUpperArm,
    LeftForeArm,
    LeftHand,
    RightUpperLeg,
    RightLowerLeg,
    RightFoot,
    RightToe,
    LeftUpperLeg,
    LeftLowerLeg,
    LeftFoot,
    LeftToe,
);

use Segment::*;

impl Segment {
    pub fn index(self) -> usize {
        self as usize
    }

    pub fn from_index(index: usize) -> Option<Segment> {
        Self::ALL.get(index).copied()
    }

    /// The segment ID of MVN's network stream and of MVNX `segment[id]`.
    pub fn wire_id(self) -> u32 {
        self as u32 + 1
    }

    pub fn from_wire_id(id: u32) -> Option<Segment> {
        usize::try_from(id)
            .ok()?
            .checked_sub(1)
            .and_then(Self::from_index)
    }

    /// The label MVN uses in MVNX files and in the network stream's metadata.
    pub fn label(self) -> &'static str {
        LABELS[self.index()]
    }

    pub fn from_label(label: &str) -> Option<Segment> {
        LABELS
            .iter()
            .position(|l| *l == label)
            .map(|i| Self::ALL[i])
    }

    /// The joint name the UnderPressure code base uses for this segment's origin.
    pub fn underpressure_name(self) -> &'static str {
        UNDERPRESSURE_NAMES[self.index()]
    }

    /// The parent in the kinematic tree; the pelvis is the root.
    pub fn parent(self) -> Option<Segment> {
        Some(match self {
            Pelvis => return None,
            L5 => Pelvis,
            L3 => L5,
            T12 => L3,
            T8 => T12,
            Neck => T8,
            Head => Neck,
            RightShoulder | LeftShoulder => T8,
            RightUpperArm => RightShoulder,
            RightForeArm => RightUpperArm,
            RightHand => RightForeArm,
            LeftUpperArm => LeftShoulder,
            LeftForeArm => LeftUpperArm,
            LeftHand => LeftForeArm,
            RightUpperLeg | LeftUpperLeg => Pelvis,
            RightLowerLeg => RightUpperLeg,
            RightFoot => RightLowerLeg,
            RightToe => RightFoot,
            LeftLowerLeg => LeftUpperLeg,
            LeftFoot => LeftLowerLeg,
            LeftToe => LeftFoot,
        })
    }

    /// The segment on the other side of the body (itself for midline segments).
    pub fn mirror(self) -> Segment {
        match self {
            RightShoulder => LeftShoulder,
            RightUpperArm => LeftUpperArm,
            RightForeArm => LeftForeArm,
            RightHand => LeftHand,
            LeftShoulder => RightShoulder,
            LeftUpperArm => RightUpperArm,
            LeftForeArm => RightForeArm,
            LeftHand => RightHand,
            RightUpperLeg => LeftUpperLeg,
            RightLowerLeg => LeftLowerLeg,
            RightFoot => LeftFoot,
            RightToe => LeftToe,
            LeftUpperLeg => RightUpperLeg,
            LeftLowerLeg => RightLowerLeg,
            LeftFoot => RightFoot,
            LeftToe => RightToe,
            midline => midline,
        }
    }

    /// Which side of the body the segment is on; `None` on the midline.
    pub fn side(self) -> Option<Side> {
        let label = self.label();
        if label.starts_with("Left") {
            Some(Side::Left)
        } else if label.starts_with("Right") {
            Some(Side::Right)
        } else {
            None
        }
    }

    /// Whether the segment carries a sensor in a full-body MVN Link/Awinda suit
    /// (17 do; MVN infers the lower spine, the neck and the toes).
    pub fn has_sensor(self) -> bool {
        !matches!(self, L5 | L3 | T12 | Neck | RightToe | LeftToe)
    }

    /// The foot segment of a side (the insole sits under it).
    pub fn foot(side: Side) -> Segment {
        match side {
            Side::Left => LeftFoot,
            Side::Right => RightFoot,
        }
    }

    /// The toe segment of a side.
    pub fn toe(side: Side) -> Segment {
        match side {
            Side::Left => LeftToe,
            Side::Right => RightToe,
        }
    }
}

impl fmt::Display for Segment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.label())
    }
}

const UNDERPRESSURE_NAMES: [&str; SEGMENT_COUNT] = [
    "pelvis",
    "spine_1",
    "spine_2",
    "spine_3",
    "spine_4",
    "neck",
    "head",
    "right_clavicle",
    "right_shoulder",
    "right_elbow",
    "right_wrist",
    "left_clavicle",
    "left_shoulder",
    "left_elbow",
    "left_wrist",
    "right_hip",
    "right_knee",
    "right_ankle",
    "right_foot",
    "left_hip",
    "left_knee",
    "left_ankle",
    "left_foot",
];

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_full_body_suit_has_seventeen_sensors_in_mvn_order() {
        let sensors: Vec<&str> = Segment::ALL
            .into_iter()
            .filter(|s| s.has_sensor())
            .map(Segment::label)
            .collect();
        assert_eq!(
            sensors,
            [
                "Pelvis",
                "T8",
                "Head",
                "RightShoulder",
                "RightUpperArm",
                "RightForeArm",
                "RightHand",
                "LeftShoulder",
                "LeftUpperArm",
                "LeftForeArm",
                "LeftHand",
                "RightUpperLeg",
                "RightLowerLeg",
                "RightFoot",
                "LeftUpperLeg",
                "LeftLowerLeg",
                "LeftFoot",
            ]
        );
    }

    #[test]
    fn wire_ids_follow_index() {
        assert_eq!(Pelvis.wire_id(), 1);
        assert_eq!(RightFoot.wire_id(), 18);
        assert_eq!(LeftToe.wire_id(), 23);
        assert_eq!(Segment::from_wire_id(22), Some(LeftFoot));
        assert_eq!(Segment::from_wire_id(0), None);
        assert_eq!(Segment::from_wire_id(24), None);
        for s in Segment::ALL {
            assert_eq!(Segment::from_wire_id(s.wire_id()), Some(s));
            assert_eq!(Segment::from_label(s.label()), Some(s));
        }
    }

    #[test]
    fn parents_precede_children() {
        for s in Segment::ALL {
            if let Some(p) = s.parent() {
                assert!(p.index() < s.index(), "{s} before its parent {p}");
            }
        }
        assert_eq!(
            Segment::ALL.iter().filter(|s| s.parent().is_none()).count(),
            1
        );
        assert_eq!(RightShoulder.parent(), Some(T8));
        assert_eq!(LeftUpperLeg.parent(), Some(Pelvis));
        assert_eq!(LeftToe.parent(), Some(LeftFoot));
    }

    #[test]
    fn mirror_is_an_involution_that_swaps_sides() {
        for s in Segment::ALL {
            assert_eq!(s.mirror().mirror(), s);
            assert_eq!(s.mirror().side(), s.side().map(Side::other));
            assert_eq!(s.mirror().parent(), s.parent().map(Segment::mirror));
        }
        assert_eq!(RightHand.mirror(), LeftHand);
        assert_eq!(Head.mirror(), Head);
    }

    #[test]
    fn underpressure_names() {
        assert_eq!(L5.underpressure_name(), "spine_1");
        assert_eq!(RightUpperArm.underpressure_name(), "right_shoulder");
        assert_eq!(LeftFoot.underpressure_name(), "left_ankle");
        assert_eq!(LeftToe.underpressure_name(), "left_foot");
    }
}
