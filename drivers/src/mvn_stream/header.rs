//! The 24-byte header every MVN datagram starts with.

use super::error::MvnStreamError;

pub const HEADER_LEN: usize = 24;
const MAGIC: &[u8; 4] = b"MXTP";

/// The message types of the MVN network stream (the two digits after "MXTP").
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum MessageType {
    /// 01: positions and Euler angles (degrees), Y up.
    PoseEuler,
    /// 02: positions (m) and quaternions (w, x, y, z), Z up.
    PoseQuaternion,
    /// 03: virtual marker positions.
    Markers,
    /// 05: Unity3D pose (pelvis and props global, Y up, left-handed).
    Unity,
    /// 12: `tag:value` lines (name, xmid, color).
    Metadata,
    /// 13: segment origins and points of the scaled body.
    Scale,
    /// 20: joint angles (degrees).
    JointAngles,
    /// 21: position, velocity and acceleration per segment.
    LinearKinematics,
    /// 22: orientation, angular velocity and acceleration per segment.
    AngularKinematics,
    /// 23: the trackers' (sensors') kinematics.
    Trackers,
    /// 24: the centre of mass.
    CentreOfMass,
    /// 25: the time code as text.
    TimeCode,
}

impl MessageType {
    pub const ALL: [MessageType; 12] = [
        MessageType::PoseEuler,
        MessageType::PoseQuaternion,
        MessageType::Markers,
        MessageType::Unity,
        MessageType::Metadata,
        MessageType::Scale,
        MessageType::JointAngles,
        MessageType::LinearKinematics,
        MessageType::AngularKinematics,
        MessageType::Trackers,
        MessageType::CentreOfMass,
        MessageType::TimeCode,
    ];

    pub fn code(self) -> u8 {
        match self {
            MessageType::PoseEuler => 1,
            MessageType::PoseQuaternion => 2,
            MessageType::Markers => 3,
            MessageType::Unity => 5,
            MessageType::Metadata => 12,
            MessageType::Scale => 13,
            MessageType::JointAngles => 20,
            MessageType::LinearKinematics => 21,
            MessageType::AngularKinematics => 22,
            MessageType::Trackers => 23,
            MessageType::CentreOfMass => 24,
            MessageType::TimeCode => 25,
        }
    }

    pub fn from_code(code: u8) -> Option<MessageType> {
        MessageType::ALL.into_iter().find(|t| t.code() == code)
    }

    /// "MXTP02" and so on.
    pub fn name(self) -> &'static str {
        match self {
            MessageType::PoseEuler => "MXTP01",
            MessageType::PoseQuaternion => "MXTP02",
            MessageType::Markers => "MXTP03",
            MessageType::Unity => "MXTP05",
            MessageType::Metadata => "MXTP12",
            MessageType::Scale => "MXTP13",
            MessageType::JointAngles => "MXTP20",
            MessageType::LinearKinematics => "MXTP21",
            MessageType::AngularKinematics => "MXTP22",
            MessageType::Trackers => "MXTP23",
            MessageType::CentreOfMass => "MXTP24",
            MessageType::TimeCode => "MXTP25",
        }
    }

    /// Whether the message belongs to one sample (and so counts in the loss
    /// statistics); metadata and scale messages are sent now and then.
    pub fn is_per_sample(self) -> bool {
        !matches!(self, MessageType::Metadata | MessageType::Scale)
    }
}

/// What an item of a pose-like message is, from its index and the header's counts.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SegmentKind {
    Body,
    Prop,
    LeftFinger,
    RightFinger,
}

impl SegmentKind {
    pub fn name(self) -> &'static str {
        match self {
            SegmentKind::Body => "body",
            SegmentKind::Prop => "prop",
            SegmentKind::LeftFinger => "left_finger",
            SegmentKind::RightFinger => "right_finger",
        }
    }
}

/// The datagram header, decoded.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Header {
    pub message_type: MessageType,
    /// +1 per sample; samples may be skipped by the sender.
    pub sample_counter: u32,
    /// Bits 0–6: fragment index; bit 7: last fragment (0x80: a whole message).
    pub datagram_counter: u8,
    /// Items in this datagram (after reassembly: in the whole message).
    pub item_count: u16,
    /// Milliseconds since the start of the recording.
    pub time_code_ms: u32,
    /// Character (avatar) ID, from 0.
    pub character: u8,
    /// Body segments (23; 0 in MVN versions before 2019).
    pub body_segments: u8,
    pub props: u8,
    /// Finger segments, both hands (0 or 40).
    pub finger_segments: u8,
    /// Bytes after the header.
    pub payload_len: u16,
}

impl Header {
    /// A whole-message header with no items yet.
    pub fn new(message_type: MessageType, sample_counter: u32, time_code_ms: u32) -> Header {
        Header {
            message_type,
            sample_counter,
            datagram_counter: 0x80,
            item_count: 0,
            time_code_ms,
            character: 0,
            body_segments: 0,
            props: 0,
            finger_segments: 0,
            payload_len: 0,
        }
    }

    pub fn fragment_index(&self) -> u8 {
        self.datagram_counter & 0x7f
    }

    pub fn is_last_fragment(&self) -> bool {
        self.datagram_counter & 0x80 != 0
    }

    pub fn is_whole(&self) -> bool {
        self.datagram_counter == 0x80
    }

    /// The kind of item `index` of a pose-like message: body segments, then
    /// props, then the left hand's fingers, then the right hand's. Senders
    /// older than MVN 2019 leave the segment count 0: every item is a body segment.
    pub fn segment_kind(&self, index: usize) -> SegmentKind {
        let body = usize::from(self.body_segments);
        if body == 0 {
            return SegmentKind::Body;
        }
        let props = usize::from(self.props);
        let half = usize::from(self.finger_segments) / 2;
        if index < body {
            SegmentKind::Body
        } else if index < body + props {
            SegmentKind::Prop
        } else if index < body + props + half {
            SegmentKind::LeftFinger
        } else {
            SegmentKind::RightFinger
        }
    }

    /// Reads the header of `bytes` and checks it against the datagram's length.
    pub fn parse(bytes: &[u8]) -> Result<Header, MvnStreamError> {
        if bytes.len() < HEADER_LEN {
            return Err(MvnStreamError::Short { len: bytes.len() });
        }
        if &bytes[0..4] != MAGIC {
            return Err(MvnStreamError::BadMagic {
                found: [bytes[0], bytes[1], bytes[2], bytes[3]],
            });
        }
        let digits = [bytes[4], bytes[5]];
        let message_type = (digits[0].is_ascii_digit() && digits[1].is_ascii_digit())
            .then(|| (digits[0] - b'0') * 10 + (digits[1] - b'0'))
            .and_then(MessageType::from_code)
            .ok_or(MvnStreamError::UnknownType { found: digits })?;
        let u32_at =
            |o: usize| u32::from_be_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        let payload_len = u16::from_be_bytes([bytes[22], bytes[23]]);
        let actual = bytes.len() - HEADER_LEN;
        if usize::from(payload_len) != actual {
            return Err(MvnStreamError::PayloadSize {
                declared: usize::from(payload_len),
                actual,
            });
        }
        Ok(Header {
            message_type,
            sample_counter: u32_at(6),
            datagram_counter: bytes[10],
            item_count: u16::from(bytes[11]),
            time_code_ms: u32_at(12),
            character: bytes[16],
            body_segments: bytes[17],
            props: bytes[18],
            finger_segments: bytes[19],
            payload_len,
        })
    }

    /// Appends the 24 header bytes. The item count is written modulo 256 and
    /// the payload size as given: the encoder keeps both in range.
    pub fn write(&self, out: &mut Vec<u8>) {
        out.extend_from_slice(self.message_type.name().as_bytes());
        out.extend_from_slice(&self.sample_counter.to_be_bytes());
        out.push(self.datagram_counter);
        out.push(self.item_count as u8);
        out.extend_from_slice(&self.time_code_ms.to_be_bytes());
        out.push(self.character);
        out.push(self.body_segments);
        out.push(self.props);
        out.push(self.finger_segments);
        out.extend_from_slice(&[0, 0]);
        out.extend_from_slice(&self.payload_len.to_be_bytes());
    }
}
