use glam::{Quat, Vec3};
use thiserror::Error;

use super::error::Counted;
use crate::body::{SEGMENT_COUNT, Segment};
use crate::motion::{MotionSample, quat_wxyz};
use crate::skeleton::{Skeleton, SkeletonError};

/// Everything before the first frame of an MVNX file.
#[derive(Clone, Debug, PartialEq, Default)]
pub struct MvnxHeader {
    /// The `mvnx[version]` attribute (3 or 4).
    pub version: u32,
    /// `mvn[version]` and `mvn[build]`: the MVN software that wrote the file.
    pub mvn_version: Option<String>,
    pub mvn_build: Option<String>,
    /// The file-level `<comment>`.
    pub comment: Option<String>,
    /// `subject[label]`.
    pub subject_label: Option<String>,
    /// `subject[frameRate]`, frames per second.
    pub frame_rate_hz: f64,
    /// `subject[recDate]` as written (its format depends on the locale of MVN).
    pub rec_date: Option<String>,
    /// `subject[recDateMSecsSinceEpoch]` (v4), Unix epoch milliseconds.
    pub rec_date_ms: Option<i64>,
    /// `subject[originalFilename]`.
    pub original_filename: Option<String>,
    /// The `subject > comment`.
    pub subject_comment: Option<String>,
    /// `subject[configuration]`, e.g. `FullBody`.
    pub configuration: Option<String>,
    /// `subject[userScenario]`, e.g. `noLevel`.
    pub user_scenario: Option<String>,
    /// `securityCode[code]`, after `</subject>`: known once every frame is read.
    pub security_code: Option<String>,
    pub segments: Vec<SegmentInfo>,
    /// Sensor labels, in the order of the per-frame sensor elements.
    pub sensors: Vec<String>,
    pub joints: Vec<JointInfo>,
    /// Labels of `ergonomicJointAngles/ergonomicJointAngle`, in per-frame order.
    pub ergonomic_joints: Vec<String>,
    /// `footContactDefinition/contactDefinition[label]`, in per-frame order.
    pub foot_contacts: Vec<String>,
    /// The counts declared on `<frames>`.
    pub frame_counts: FrameCounts,
}

/// The `<frames segmentCount sensorCount jointCount>` attributes.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub struct FrameCounts {
    pub segments: usize,
    pub sensors: usize,
    pub joints: usize,
}

#[derive(Clone, Debug, PartialEq)]
pub struct SegmentInfo {
    pub label: String,
    pub id: u32,
    pub points: Vec<PointInfo>,
}

/// An anatomical landmark or joint centre fixed to a segment (`pos_s` in v3,
/// `pos_b` in v4), metres in the segment frame.
#[derive(Clone, Debug, PartialEq)]
pub struct PointInfo {
    pub label: String,
    pub position_m: Vec3,
}

#[derive(Clone, Debug, PartialEq)]
pub struct JointInfo {
    pub label: String,
    /// `Segment/point` of the parent side.
    pub connector1: String,
    /// `Segment/point` of the child side.
    pub connector2: String,
}

/// The `frame[type]` attribute.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub enum FrameType {
    Normal,
    Identity,
    TPose,
    TPoseIsb,
    NPose,
    Other(String),
}

/// As its [`FrameType::as_str`], the `type` attribute MVN writes.
#[cfg(feature = "serde")]
impl serde::Serialize for FrameType {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.as_str())
    }
}

impl FrameType {
    pub fn parse(s: &str) -> FrameType {
        match s {
            "normal" => FrameType::Normal,
            "identity" => FrameType::Identity,
            "tpose" => FrameType::TPose,
            "tpose-isb" => FrameType::TPoseIsb,
            "npose" => FrameType::NPose,
            other => FrameType::Other(other.to_string()),
        }
    }

    pub fn as_str(&self) -> &str {
        match self {
            FrameType::Normal => "normal",
            FrameType::Identity => "identity",
            FrameType::TPose => "tpose",
            FrameType::TPoseIsb => "tpose-isb",
            FrameType::NPose => "npose",
            FrameType::Other(s) => s,
        }
    }

    pub fn is_calibration(&self) -> bool {
        *self != FrameType::Normal
    }
}

/// Per-frame elements MVN writes; units are those of MVNX.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Element {
    /// Segment orientation, unit quaternion w, x, y, z.
    Orientation,
    /// Segment origin, metres, Z up.
    Position,
    /// m/s.
    Velocity,
    /// m/s².
    Acceleration,
    /// rad/s.
    AngularVelocity,
    /// rad/s².
    AngularAcceleration,
    /// 0/1 per contact of `footContactDefinition` (LHeel, LToe, RHeel, RToe).
    FootContacts,
    /// Sensor free acceleration (gravity removed), m/s² (v4).
    SensorFreeAcceleration,
    /// Sensor acceleration, m/s² (v3).
    SensorAcceleration,
    /// rad/s.
    SensorAngularVelocity,
    /// Arbitrary units normalised to the calibration field.
    SensorMagneticField,
    /// Unit quaternion w, x, y, z.
    SensorOrientation,
    /// Degrees, ZXY Euler.
    JointAngle,
    /// Degrees, XZY Euler.
    JointAngleXzy,
    /// Degrees.
    JointAngleErgo,
    /// Degrees.
    JointAngleErgoXzy,
    /// Centre of mass: position (m), optionally velocity (m/s) and acceleration (m/s²).
    CenterOfMass,
}

/// Which header list an element's values are grouped by.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ElementGroup {
    Segments,
    Sensors,
    Joints,
    ErgonomicJoints,
    FootContacts,
    CenterOfMass,
}

/// As its [`Element::tag`], the element's MVNX name.
#[cfg(feature = "serde")]
impl serde::Serialize for Element {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        s.serialize_str(self.tag())
    }
}

impl Element {
    /// Every element, in the order MVN writes them within a frame.
    pub const ALL: [Element; 17] = [
        Element::Orientation,
        Element::Position,
        Element::Velocity,
        Element::Acceleration,
        Element::AngularVelocity,
        Element::AngularAcceleration,
        Element::FootContacts,
        Element::SensorFreeAcceleration,
        Element::SensorAcceleration,
        Element::SensorAngularVelocity,
        Element::SensorMagneticField,
        Element::SensorOrientation,
        Element::JointAngle,
        Element::JointAngleXzy,
        Element::JointAngleErgo,
        Element::JointAngleErgoXzy,
        Element::CenterOfMass,
    ];

    pub fn tag(self) -> &'static str {
        match self {
            Element::Orientation => "orientation",
            Element::Position => "position",
            Element::Velocity => "velocity",
            Element::Acceleration => "acceleration",
            Element::AngularVelocity => "angularVelocity",
            Element::AngularAcceleration => "angularAcceleration",
            Element::FootContacts => "footContacts",
            Element::SensorFreeAcceleration => "sensorFreeAcceleration",
            Element::SensorAcceleration => "sensorAcceleration",
            Element::SensorAngularVelocity => "sensorAngularVelocity",
            Element::SensorMagneticField => "sensorMagneticField",
            Element::SensorOrientation => "sensorOrientation",
            Element::JointAngle => "jointAngle",
            Element::JointAngleXzy => "jointAngleXZY",
            Element::JointAngleErgo => "jointAngleErgo",
            Element::JointAngleErgoXzy => "jointAngleErgoXZY",
            Element::CenterOfMass => "centerOfMass",
        }
    }

    pub fn from_tag(tag: &str) -> Option<Element> {
        Self::ALL.iter().copied().find(|e| e.tag() == tag)
    }

    pub fn group(self) -> ElementGroup {
        use Element::*;
        match self {
            Orientation | Position | Velocity | Acceleration | AngularVelocity
            | AngularAcceleration => ElementGroup::Segments,
            SensorFreeAcceleration
            | SensorAcceleration
            | SensorAngularVelocity
            | SensorMagneticField
            | SensorOrientation => ElementGroup::Sensors,
            JointAngle | JointAngleXzy => ElementGroup::Joints,
            JointAngleErgo | JointAngleErgoXzy => ElementGroup::ErgonomicJoints,
            FootContacts => ElementGroup::FootContacts,
            CenterOfMass => ElementGroup::CenterOfMass,
        }
    }

    /// Values per segment, sensor or joint.
    pub fn width(self) -> usize {
        match self {
            Element::Orientation | Element::SensorOrientation => 4,
            Element::FootContacts => 1,
            _ => 3,
        }
    }
}

/// One `<frame>`: its attributes and every element it holds, as written.
#[derive(Clone, Debug, PartialEq)]
pub struct MvnxFrame {
    pub frame_type: FrameType,
    /// `time`: milliseconds since the start of the recording (the suit's clock).
    pub time_ms: f64,
    /// `index`: negative for v3 calibration frames.
    pub index: i64,
    /// `tc`: time code HH:MM:SS:FF as written.
    pub tc: Option<String>,
    /// `ms`: Unix epoch milliseconds.
    pub ms: Option<f64>,
    /// Elements in MVN's order ([`Element::ALL`]), values flattened (e.g. 23 x 4
    /// for orientation). Parsers that index elements by position (as some
    /// published Python ones do) rely on that order.
    pub elements: Vec<(Element, Vec<f32>)>,
    /// Elements this reader does not know, kept by tag with their raw text.
    pub unknown: Vec<(String, String)>,
}

impl MvnxFrame {
    pub fn new(frame_type: FrameType, time_ms: f64, index: i64) -> MvnxFrame {
        MvnxFrame {
            frame_type,
            time_ms,
            index,
            tc: None,
            ms: None,
            elements: Vec::new(),
            unknown: Vec::new(),
        }
    }

    pub fn get(&self, element: Element) -> Option<&[f32]> {
        self.elements
            .iter()
            .find(|(e, _)| *e == element)
            .map(|(_, v)| v.as_slice())
    }

    /// Sets an element, replacing a previous value of the same element and
    /// keeping MVN's element order.
    pub fn set(&mut self, element: Element, values: Vec<f32>) {
        let rank = |e: Element| Element::ALL.iter().position(|x| *x == e);
        match self
            .elements
            .binary_search_by_key(&rank(element), |(e, _)| rank(*e))
        {
            Ok(i) => self.elements[i].1 = values,
            Err(i) => self.elements.insert(i, (element, values)),
        }
    }

    /// Quaternions of an orientation element (w, x, y, z in the file).
    pub fn quats(&self, element: Element) -> Option<Vec<Quat>> {
        let v = self.get(element)?;
        Some(
            v.chunks_exact(4)
                .map(|c| quat_wxyz(c[0], c[1], c[2], c[3]))
                .collect(),
        )
    }

    /// Vectors of a 3-wide element.
    pub fn vec3s(&self, element: Element) -> Option<Vec<Vec3>> {
        let v = self.get(element)?;
        Some(v.chunks_exact(3).map(Vec3::from_slice).collect())
    }

    /// Foot contacts as booleans, in the order of the header's `foot_contacts`.
    pub fn foot_contacts(&self) -> Option<Vec<bool>> {
        Some(
            self.get(Element::FootContacts)?
                .iter()
                .map(|v| *v >= 0.5)
                .collect(),
        )
    }
}

/// A whole MVNX file in memory (for small files and tests; large files stream
/// through [`super::MvnxReader`]).
#[derive(Clone, Debug, PartialEq)]
pub struct MvnxFile {
    pub header: MvnxHeader,
    pub calibration: Vec<MvnxFrame>,
    pub frames: Vec<MvnxFrame>,
}

/// Errors of code that needs the full 23-segment body.
#[derive(Debug, Error, PartialEq)]
pub enum BodyError {
    #[error(
        "this needs the full 23-segment MVN body; the file has {found} segments and lacks {missing:?}"
    )]
    NotFullBody {
        found: usize,
        missing: Vec<&'static str>,
    },
    #[error("frame {frame}: no <{element}> element")]
    MissingElement { frame: i64, element: &'static str },
    #[error("no frame with orientations and positions to take the skeleton from")]
    NoPose,
    #[error("a body motion is written as the 23 segments of the full body; the header has {found}")]
    SegmentCount { found: usize },
    #[error("{what}: {found} values, expected {expected} ({frames} frames)")]
    Length {
        what: &'static str,
        found: usize,
        expected: usize,
        frames: usize,
    },
    #[error("frame rate {0} Hz")]
    Rate(f64),
    #[error(transparent)]
    Skeleton(#[from] SkeletonError),
}

impl MvnxHeader {
    /// For each body segment (in [`Segment::ALL`] order), its column in this file's
    /// per-frame segment elements, matched by label.
    pub fn body_columns(&self) -> Result<[usize; SEGMENT_COUNT], BodyError> {
        let mut columns = [0; SEGMENT_COUNT];
        let mut missing = Vec::new();
        for s in Segment::ALL {
            match self.segments.iter().position(|seg| seg.label == s.label()) {
                Some(c) => columns[s.index()] = c,
                None => missing.push(s.label()),
            }
        }
        if missing.is_empty() {
            Ok(columns)
        } else {
            Err(BodyError::NotFullBody {
                found: self.segments.len(),
                missing,
            })
        }
    }

    /// Checks the value count of a frame element against the header; on a
    /// mismatch returns the expected count and what it counts.
    pub(crate) fn check_count(
        &self,
        element: Element,
        found: usize,
    ) -> Result<(), (usize, Counted)> {
        match self.expected_count(element) {
            Some((expected, what)) if found != expected => Err((expected, what)),
            None if element == Element::CenterOfMass && !found.is_multiple_of(3) => {
                Err((3, Counted::MultipleOf(3)))
            }
            _ => Ok(()),
        }
    }

    /// How many values a frame element must hold, if the header says.
    fn expected_count(&self, element: Element) -> Option<(usize, Counted)> {
        let w = element.width();
        let n = |count: usize| count * w;
        Some(match element.group() {
            ElementGroup::Segments => (
                n(self.frame_counts.segments),
                Counted::Segments {
                    count: self.frame_counts.segments,
                    width: w,
                },
            ),
            ElementGroup::Sensors => (
                n(self.frame_counts.sensors),
                Counted::Sensors {
                    count: self.frame_counts.sensors,
                    width: w,
                },
            ),
            ElementGroup::Joints => (
                n(self.frame_counts.joints),
                Counted::Joints {
                    count: self.frame_counts.joints,
                    width: w,
                },
            ),
            ElementGroup::ErgonomicJoints => {
                if self.ergonomic_joints.is_empty() {
                    return None;
                }
                (
                    n(self.ergonomic_joints.len()),
                    Counted::ErgonomicJoints {
                        count: self.ergonomic_joints.len(),
                        width: w,
                    },
                )
            }
            ElementGroup::FootContacts => {
                let count = if self.foot_contacts.is_empty() {
                    4
                } else {
                    self.foot_contacts.len()
                };
                (count, Counted::Fixed)
            }
            ElementGroup::CenterOfMass => return None,
        })
    }

    /// A frame's motion as a [`MotionSample`] of the 23-segment body.
    pub fn motion_sample(&self, frame: &MvnxFrame) -> Result<MotionSample, BodyError> {
        let columns = self.body_columns()?;
        let missing = |element: Element| BodyError::MissingElement {
            frame: frame.index,
            element: element.tag(),
        };
        let q = frame
            .get(Element::Orientation)
            .ok_or_else(|| missing(Element::Orientation))?;
        let p = frame
            .get(Element::Position)
            .ok_or_else(|| missing(Element::Position))?;
        let mut sample = MotionSample {
            device_time_s: frame.time_ms / 1000.0,
            orientations: [Quat::IDENTITY; SEGMENT_COUNT],
            positions_m: [Vec3::ZERO; SEGMENT_COUNT],
        };
        for (i, &c) in columns.iter().enumerate() {
            let (qc, pc) = (&q[4 * c..4 * c + 4], &p[3 * c..3 * c + 3]);
            sample.orientations[i] = quat_wxyz(qc[0], qc[1], qc[2], qc[3]);
            sample.positions_m[i] = Vec3::from_slice(pc);
        }
        Ok(sample)
    }

    /// The skeleton's rest offsets: from the `identity` calibration frame when
    /// there is one (v4), otherwise computed from the first frame that has
    /// orientations and positions by rotating back with each parent's orientation.
    pub fn skeleton<'a>(
        &self,
        frames: impl IntoIterator<Item = &'a MvnxFrame>,
    ) -> Result<Skeleton, BodyError> {
        let mut first = None;
        for frame in frames {
            if frame.get(Element::Orientation).is_none() || frame.get(Element::Position).is_none() {
                continue;
            }
            if frame.frame_type == FrameType::Identity {
                first = Some(frame);
                break;
            }
            first.get_or_insert(frame);
        }
        let frame = first.ok_or(BodyError::NoPose)?;
        let sample = self.motion_sample(frame)?;
        Ok(Skeleton::from_pose(
            &sample.orientations,
            &sample.positions_m,
        )?)
    }
}

impl MvnxFile {
    pub fn skeleton(&self) -> Result<Skeleton, BodyError> {
        self.header
            .skeleton(self.calibration.iter().chain(self.frames.iter()))
    }
}
