//! Borrowed views of a datagram's payload (no copy, no allocation), and the
//! owned form a receiver hands on.

use std::marker::PhantomData;

use super::error::MvnStreamError;
use super::header::{HEADER_LEN, Header, MessageType};
use super::items::{
    AngularItem, CentreOfMass, EulerItem, Item, JointAngleItem, LinearItem, MarkerItem, QuatItem,
    TrackerItem,
};

/// A datagram whose header has been checked; the payload is borrowed.
#[derive(Clone, Copy, Debug)]
pub struct Datagram<'a> {
    pub header: Header,
    pub payload: &'a [u8],
}

impl<'a> Datagram<'a> {
    /// Checks the header against the bytes (magic, type, payload size).
    pub fn parse(bytes: &'a [u8]) -> Result<Datagram<'a>, MvnStreamError> {
        let header = Header::parse(bytes)?;
        Ok(Datagram {
            header,
            payload: &bytes[HEADER_LEN..],
        })
    }

    /// Decodes the payload as its message type says (a whole message, or one
    /// fragment of items).
    pub fn message(&self) -> Result<Message<'a>, MvnStreamError> {
        let h = &self.header;
        let p = self.payload;
        let n = usize::from(h.item_count);
        let kind = h.message_type.name();
        Ok(match h.message_type {
            MessageType::PoseEuler => Message::PoseEuler(Items::new(kind, p, n)?),
            MessageType::PoseQuaternion => Message::PoseQuaternion(Items::new(kind, p, n)?),
            MessageType::Markers => Message::Markers(Items::new(kind, p, n)?),
            MessageType::Unity => Message::Unity(Items::new(kind, p, n)?),
            MessageType::JointAngles => Message::JointAngles(Items::new(kind, p, n)?),
            MessageType::LinearKinematics => Message::LinearKinematics(Items::new(kind, p, n)?),
            MessageType::AngularKinematics => Message::AngularKinematics(Items::new(kind, p, n)?),
            MessageType::Trackers => Message::Trackers(Items::new(kind, p, n)?),
            MessageType::CentreOfMass => {
                if !CentreOfMass::SIZES.contains(&p.len()) {
                    return Err(MvnStreamError::ItemSize {
                        kind,
                        payload: p.len(),
                        items: 1,
                        expected: "12 or 36 bytes",
                    });
                }
                Message::CentreOfMass(CentreOfMass::read(p))
            }
            MessageType::Metadata => Message::Metadata(Metadata {
                text: text_at(kind, p, 0)?.0,
            }),
            MessageType::Scale => Message::Scale(ScaleView::parse(p)?),
            MessageType::TimeCode => Message::TimeCode(text_at(kind, p, 0)?.0),
        })
    }
}

/// A decoded message, borrowing the datagram's bytes.
#[derive(Clone, Debug)]
pub enum Message<'a> {
    PoseEuler(Items<'a, EulerItem>),
    PoseQuaternion(Items<'a, QuatItem>),
    Markers(Items<'a, MarkerItem>),
    Unity(Items<'a, QuatItem>),
    Metadata(Metadata<'a>),
    Scale(ScaleView<'a>),
    JointAngles(Items<'a, JointAngleItem>),
    LinearKinematics(Items<'a, LinearItem>),
    AngularKinematics(Items<'a, AngularItem>),
    Trackers(Items<'a, TrackerItem>),
    CentreOfMass(CentreOfMass),
    /// "HH:MM:SS.mmm".
    TimeCode(&'a str),
}

/// The items of a message, decoded on the fly from the payload.
#[derive(Clone, Debug)]
pub struct Items<'a, T> {
    bytes: &'a [u8],
    size: usize,
    _item: PhantomData<T>,
}

impl<'a, T: Item> Items<'a, T> {
    /// Checks that the payload holds `n` items of one of the item's sizes
    /// (where versions differ, the payload's size decides).
    fn new(kind: &'static str, bytes: &'a [u8], n: usize) -> Result<Items<'a, T>, MvnStreamError> {
        let size = bytes.len().checked_div(n).unwrap_or(T::SIZES[0]);
        if (n == 0 && !bytes.is_empty()) || n * size != bytes.len() || !T::SIZES.contains(&size) {
            return Err(MvnStreamError::ItemSize {
                kind,
                payload: bytes.len(),
                items: n,
                expected: match T::SIZES {
                    [28] => "28 bytes",
                    [32] => "32 bytes",
                    [16] => "16 bytes",
                    [20] => "20 bytes",
                    [40] => "40 bytes",
                    [44] => "44 bytes",
                    _ => "44 or 68 bytes",
                },
            });
        }
        Ok(Items {
            bytes,
            size,
            _item: PhantomData,
        })
    }

    /// The wire size of one item.
    pub fn item_size(&self) -> usize {
        self.size
    }
}

impl<T: Item> Iterator for Items<'_, T> {
    type Item = T;
    fn next(&mut self) -> Option<T> {
        if self.bytes.len() < self.size {
            return None;
        }
        let (head, rest) = self.bytes.split_at(self.size);
        self.bytes = rest;
        Some(T::read(head))
    }
    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.bytes.len() / self.size;
        (n, Some(n))
    }
}

impl<T: Item> ExactSizeIterator for Items<'_, T> {}

/// 12: `tag:value` lines.
#[derive(Clone, Copy, Debug)]
pub struct Metadata<'a> {
    pub text: &'a str,
}

impl<'a> Metadata<'a> {
    /// The (tag, value) pairs, in order; lines without a colon are skipped.
    pub fn fields(&self) -> impl Iterator<Item = (&'a str, &'a str)> + 'a {
        self.text
            .lines()
            .filter_map(|l| l.split_once(':'))
            .map(|(k, v)| (k.trim(), v.trim()))
    }

    pub fn get(&self, tag: &str) -> Option<&'a str> {
        self.fields().find(|(k, _)| *k == tag).map(|(_, v)| v)
    }
}

/// 13: the scaled body, checked once and read on demand.
#[derive(Clone, Copy, Debug)]
pub struct ScaleView<'a> {
    bytes: &'a [u8],
    segments: usize,
    points_at: usize,
    points: usize,
}

/// A point of the scaled body (13).
#[derive(Clone, Debug, PartialEq)]
pub struct ScalePoint {
    pub segment: i16,
    pub point: i16,
    pub name: String,
    pub flags: u32,
    pub position_m: [f32; 3],
}

/// The owned content of a scale message.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ScaleInfo {
    /// Segment names and origins (m).
    pub segments: Vec<(String, [f32; 3])>,
    pub points: Vec<ScalePoint>,
}

const SCALE: &str = "MXTP13";

fn slice<'a>(
    p: &'a [u8],
    at: usize,
    n: usize,
    what: &'static str,
) -> Result<&'a [u8], MvnStreamError> {
    p.get(at..at.saturating_add(n))
        .ok_or(MvnStreamError::Truncated {
            kind: SCALE,
            offset: HEADER_LEN + at,
            what,
        })
}

fn be_i32(
    p: &[u8],
    at: usize,
    kind: &'static str,
    what: &'static str,
) -> Result<i32, MvnStreamError> {
    p.get(at..at + 4)
        .map(|b| i32::from_be_bytes([b[0], b[1], b[2], b[3]]))
        .ok_or(MvnStreamError::Truncated {
            kind,
            offset: HEADER_LEN + at,
            what,
        })
}

/// Reads an i32-length-prefixed UTF-8 string at `at`; returns it and the offset after it.
fn text_at<'a>(
    kind: &'static str,
    p: &'a [u8],
    at: usize,
) -> Result<(&'a str, usize), MvnStreamError> {
    let len = be_i32(p, at, kind, "string length")?;
    let n = usize::try_from(len).map_err(|_| MvnStreamError::NegativeLength {
        kind,
        offset: HEADER_LEN + at,
        len,
    })?;
    let b = p
        .get(at + 4..(at + 4).saturating_add(n))
        .ok_or(MvnStreamError::Truncated {
            kind,
            offset: HEADER_LEN + at + 4,
            what: "string",
        })?;
    let s = std::str::from_utf8(b).map_err(|_| MvnStreamError::Utf8 {
        kind,
        offset: HEADER_LEN + at + 4,
    })?;
    Ok((s, at + 4 + n))
}

fn floats3(b: &[u8]) -> [f32; 3] {
    let f = |o: usize| f32::from_be_bytes([b[o], b[o + 1], b[o + 2], b[o + 3]]);
    [f(0), f(4), f(8)]
}

impl<'a> ScaleView<'a> {
    fn parse(p: &'a [u8]) -> Result<ScaleView<'a>, MvnStreamError> {
        let count = |v: i32, at: usize| {
            usize::try_from(v).map_err(|_| MvnStreamError::NegativeLength {
                kind: SCALE,
                offset: HEADER_LEN + at,
                len: v,
            })
        };
        let segments = count(be_i32(p, 0, SCALE, "segment count")?, 0)?;
        let mut at = 4;
        for _ in 0..segments {
            at = text_at(SCALE, p, at)?.1;
            slice(p, at, 12, "segment origin")?;
            at += 12;
        }
        let points_at = at;
        let points = count(be_i32(p, at, SCALE, "point count")?, at)?;
        at += 4;
        for _ in 0..points {
            slice(p, at, 4, "point segment and ID")?;
            at = text_at(SCALE, p, at + 4)?.1;
            slice(p, at, 16, "point flags and position")?;
            at += 16;
        }
        Ok(ScaleView {
            bytes: p,
            segments,
            points_at,
            points,
        })
    }

    pub fn segment_count(&self) -> usize {
        self.segments
    }

    pub fn point_count(&self) -> usize {
        self.points
    }

    /// Copies the names out (scale messages are rare: a copy is cheap).
    pub fn to_owned(&self) -> ScaleInfo {
        // Offsets were checked by `parse`.
        let p = self.bytes;
        let mut info = ScaleInfo::default();
        let mut at = 4;
        for _ in 0..self.segments {
            let Ok((name, next)) = text_at(SCALE, p, at) else {
                break;
            };
            info.segments
                .push((name.to_string(), floats3(&p[next..next + 12])));
            at = next + 12;
        }
        at = self.points_at + 4;
        for _ in 0..self.points {
            let segment = i16::from_be_bytes([p[at], p[at + 1]]);
            let point = i16::from_be_bytes([p[at + 2], p[at + 3]]);
            let Ok((name, next)) = text_at(SCALE, p, at + 4) else {
                break;
            };
            let flags = u32::from_be_bytes([p[next], p[next + 1], p[next + 2], p[next + 3]]);
            info.points.push(ScalePoint {
                segment,
                point,
                name: name.to_string(),
                flags,
                position_m: floats3(&p[next + 4..next + 16]),
            });
            at = next + 16;
        }
        info
    }
}

/// A whole message, owned: what a receiver yields.
#[derive(Clone, Debug, PartialEq)]
pub struct MvnPacket {
    pub header: Header,
    pub body: Body,
}

/// The owned payload of each message type.
#[derive(Clone, Debug, PartialEq)]
pub enum Body {
    PoseEuler(Vec<EulerItem>),
    PoseQuaternion(Vec<QuatItem>),
    Markers(Vec<MarkerItem>),
    Unity(Vec<QuatItem>),
    Metadata(Vec<(String, String)>),
    Scale(ScaleInfo),
    JointAngles(Vec<JointAngleItem>),
    LinearKinematics(Vec<LinearItem>),
    AngularKinematics(Vec<AngularItem>),
    Trackers(Vec<TrackerItem>),
    CentreOfMass(CentreOfMass),
    TimeCode(String),
}

impl Message<'_> {
    pub fn to_body(&self) -> Body {
        match self {
            Message::PoseEuler(i) => Body::PoseEuler(i.clone().collect()),
            Message::PoseQuaternion(i) => Body::PoseQuaternion(i.clone().collect()),
            Message::Markers(i) => Body::Markers(i.clone().collect()),
            Message::Unity(i) => Body::Unity(i.clone().collect()),
            Message::Metadata(m) => Body::Metadata(
                m.fields()
                    .map(|(k, v)| (k.to_string(), v.to_string()))
                    .collect(),
            ),
            Message::Scale(s) => Body::Scale(s.to_owned()),
            Message::JointAngles(i) => Body::JointAngles(i.clone().collect()),
            Message::LinearKinematics(i) => Body::LinearKinematics(i.clone().collect()),
            Message::AngularKinematics(i) => Body::AngularKinematics(i.clone().collect()),
            Message::Trackers(i) => Body::Trackers(i.clone().collect()),
            Message::CentreOfMass(c) => Body::CentreOfMass(*c),
            Message::TimeCode(t) => Body::TimeCode(t.to_string()),
        }
    }
}

impl Body {
    pub fn message_type(&self) -> MessageType {
        match self {
            Body::PoseEuler(_) => MessageType::PoseEuler,
            Body::PoseQuaternion(_) => MessageType::PoseQuaternion,
            Body::Markers(_) => MessageType::Markers,
            Body::Unity(_) => MessageType::Unity,
            Body::Metadata(_) => MessageType::Metadata,
            Body::Scale(_) => MessageType::Scale,
            Body::JointAngles(_) => MessageType::JointAngles,
            Body::LinearKinematics(_) => MessageType::LinearKinematics,
            Body::AngularKinematics(_) => MessageType::AngularKinematics,
            Body::Trackers(_) => MessageType::Trackers,
            Body::CentreOfMass(_) => MessageType::CentreOfMass,
            Body::TimeCode(_) => MessageType::TimeCode,
        }
    }
}

/// One line, as `listen mvn` prints a message: its type, character, sample
/// and time code, then what it carries (`MXTP02 character 0 sample 7 at 29
/// ms: 23 segments, pelvis at [0.100, -0.200, 0.950] m`).
impl std::fmt::Display for MvnPacket {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let h = &self.header;
        write!(
            f,
            "{} character {} sample {} at {} ms: ",
            h.message_type.name(),
            h.character,
            h.sample_counter,
            h.time_code_ms
        )?;
        match &self.body {
            Body::PoseQuaternion(v) | Body::Unity(v) => write!(
                f,
                "{} segments, pelvis at {:.3?} m",
                v.len(),
                v.first().map(|s| s.position_m).unwrap_or_default()
            ),
            Body::PoseEuler(v) => write!(f, "{} segments (Euler)", v.len()),
            Body::Markers(v) => write!(f, "{} markers", v.len()),
            Body::Metadata(fields) => {
                for (k, (tag, value)) in fields.iter().enumerate() {
                    let sep = if k == 0 { "" } else { " " };
                    write!(f, "{sep}{tag}={value}")?;
                }
                Ok(())
            }
            Body::Scale(s) => write!(
                f,
                "{} segments, {} points",
                s.segments.len(),
                s.points.len()
            ),
            Body::JointAngles(v) => write!(f, "{} joints", v.len()),
            Body::LinearKinematics(v) => write!(f, "{} segments", v.len()),
            Body::AngularKinematics(v) => write!(f, "{} segments", v.len()),
            Body::Trackers(v) => write!(f, "{} trackers", v.len()),
            Body::CentreOfMass(c) => write!(f, "at {:.3?} m", c.position_m),
            Body::TimeCode(t) => f.write_str(t),
        }
    }
}

/// A received pose sample (type 02) as `listen mvn --json` prints it
/// (serialised with feature `serde`): `sample_counter`, `time_code_ms`,
/// `character`, `host_time_s` (the host's monotonic receive time), and
/// `segments`, each `{"id", "kind", "position" (m, x y z), "orientation"
/// (w x y z)}`, each f32 as its shortest decimal.
#[derive(Clone, Copy, Debug)]
pub struct PoseRecord<'a> {
    pub packet: &'a crate::Stamped<MvnPacket>,
    pub segments: &'a [QuatItem],
}

impl crate::Stamped<MvnPacket> {
    /// The pose record of a type-02 message; `None` for every other type.
    pub fn pose_record(&self) -> Option<PoseRecord<'_>> {
        match &self.sample.body {
            Body::PoseQuaternion(items) => Some(PoseRecord {
                packet: self,
                segments: items,
            }),
            _ => None,
        }
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for PoseRecord<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        #[derive(serde::Serialize)]
        struct Segment {
            id: i32,
            kind: &'static str,
            position: [f32; 3],
            orientation: [f32; 4],
        }
        let h = &self.packet.sample.header;
        let segments: Vec<Segment> = self
            .segments
            .iter()
            .enumerate()
            .map(|(k, it)| Segment {
                id: it.segment_id,
                kind: h.segment_kind(k).name(),
                position: it.position_m,
                orientation: it.orientation_wxyz,
            })
            .collect();
        let mut m = s.serialize_struct("PoseRecord", 5)?;
        m.serialize_field("sample_counter", &h.sample_counter)?;
        m.serialize_field("time_code_ms", &h.time_code_ms)?;
        m.serialize_field("character", &h.character)?;
        m.serialize_field("host_time_s", &self.packet.stamp.host_time_s)?;
        m.serialize_field("segments", &segments)?;
        m.end()
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;
    use crate::{Stamp, Stamped};

    fn stamped(body: Body) -> Stamped<MvnPacket> {
        let mut header = Header::new(MessageType::PoseQuaternion, 42, 1_250);
        header.character = 1;
        header.body_segments = 1;
        header.finger_segments = 2;
        Stamped {
            stamp: Stamp {
                device_time_s: Some(1.25),
                host_time_s: 2.5,
                utc_ns: 0,
            },
            sample: MvnPacket { header, body },
        }
    }

    #[test]
    fn a_pose_serialises_as_the_listener_prints_it() {
        let item = |id, x| QuatItem {
            segment_id: id,
            position_m: [x, 0.1, 0.95],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        };
        let p = stamped(Body::PoseQuaternion(vec![
            item(1, 0.3),
            item(24, -0.2),
            item(44, 0.0),
        ]));
        let record = p.pose_record().expect("a type-02 message has a pose");
        assert_eq!(
            serde_json::to_string(&record).unwrap(),
            concat!(
                r#"{"sample_counter":42,"time_code_ms":1250,"character":1,"host_time_s":2.5,"segments":["#,
                r#"{"id":1,"kind":"body","position":[0.3,0.1,0.95],"orientation":[1.0,0.0,0.0,0.0]},"#,
                r#"{"id":24,"kind":"left_finger","position":[-0.2,0.1,0.95],"orientation":[1.0,0.0,0.0,0.0]},"#,
                r#"{"id":44,"kind":"right_finger","position":[0.0,0.1,0.95],"orientation":[1.0,0.0,0.0,0.0]}]}"#
            )
        );
    }

    #[test]
    fn only_a_type_02_message_has_a_pose() {
        assert!(
            stamped(Body::TimeCode("00:00:01.250".into()))
                .pose_record()
                .is_none()
        );
    }
}

#[cfg(test)]
mod display_tests {
    use super::*;

    fn packet(message_type: MessageType, body: Body) -> String {
        let mut header = Header::new(message_type, 7, 29);
        header.character = 2;
        MvnPacket { header, body }.to_string()
    }

    #[test]
    fn a_pose_names_its_segments_and_the_pelvis_position() {
        let item = |x| QuatItem {
            segment_id: 1,
            position_m: [x, -0.2, 0.95],
            orientation_wxyz: [1.0, 0.0, 0.0, 0.0],
        };
        assert_eq!(
            packet(
                MessageType::PoseQuaternion,
                Body::PoseQuaternion(vec![item(0.1), item(0.5)])
            ),
            "MXTP02 character 2 sample 7 at 29 ms: 2 segments, pelvis at [0.100, -0.200, 0.950] m"
        );
        assert_eq!(
            packet(MessageType::Unity, Body::Unity(Vec::new())),
            "MXTP05 character 2 sample 7 at 29 ms: 0 segments, pelvis at [0.000, 0.000, 0.000] m"
        );
    }

    #[test]
    fn every_other_message_says_what_it_carries() {
        let euler = EulerItem {
            segment_id: 1,
            position: [0.0; 3],
            rotation_deg: [0.0; 3],
        };
        let marker = MarkerItem {
            point_id: 3,
            position_m: [0.0; 3],
        };
        let com = CentreOfMass {
            position_m: [0.01, 0.0234, 1.0],
            velocity_m_s: None,
            acceleration_m_s2: None,
        };
        let scale = ScaleInfo {
            segments: vec![("Pelvis".into(), [0.0; 3]), ("L5".into(), [0.0; 3])],
            points: Vec::new(),
        };
        let cases = [
            (
                MessageType::PoseEuler,
                Body::PoseEuler(vec![euler; 3]),
                "3 segments (Euler)",
            ),
            (
                MessageType::Markers,
                Body::Markers(vec![marker; 4]),
                "4 markers",
            ),
            (
                MessageType::Metadata,
                Body::Metadata(vec![
                    ("name".into(), "S1".into()),
                    ("xmid".into(), "00000001".into()),
                ]),
                "name=S1 xmid=00000001",
            ),
            (MessageType::Metadata, Body::Metadata(Vec::new()), ""),
            (
                MessageType::Scale,
                Body::Scale(scale),
                "2 segments, 0 points",
            ),
            (
                MessageType::JointAngles,
                Body::JointAngles(Vec::new()),
                "0 joints",
            ),
            (
                MessageType::CentreOfMass,
                Body::CentreOfMass(com),
                "at [0.010, 0.023, 1.000] m",
            ),
            (
                MessageType::TimeCode,
                Body::TimeCode("00:00:01.250".into()),
                "00:00:01.250",
            ),
        ];
        for (t, body, what) in cases {
            assert_eq!(
                packet(t, body),
                format!("{} character 2 sample 7 at 29 ms: {what}", t.name())
            );
        }
    }
}
