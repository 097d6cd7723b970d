//! Writes messages as datagrams, fragmenting those larger than a payload
//! limit (at item boundaries where the message has items). Used by the
//! simulator's emitters and by the tests; reuses its buffers.

use super::error::MvnStreamError;
use super::header::{HEADER_LEN, Header};
use super::items::Item;
use super::message::Body;

/// The most payload one datagram can declare in its u16 size field.
pub const MAX_PAYLOAD: usize = u16::MAX as usize;

#[derive(Default)]
pub struct Encoder {
    payload: Vec<u8>,
    /// Item boundaries: (end offset in `payload`, items up to there).
    cuts: Vec<(usize, usize)>,
    datagram: Vec<u8>,
    bounds: Vec<(usize, usize)>,
}

fn push_items<T: Item>(items: &[T], payload: &mut Vec<u8>, cuts: &mut Vec<(usize, usize)>) {
    for (k, it) in items.iter().enumerate() {
        it.write(payload);
        cuts.push((payload.len(), k + 1));
    }
}

fn push_text(s: &str, payload: &mut Vec<u8>) {
    payload.extend_from_slice(&(s.len() as i32).to_be_bytes());
    payload.extend_from_slice(s.as_bytes());
}

fn push_f32s(v: &[f32], payload: &mut Vec<u8>) {
    for x in v {
        payload.extend_from_slice(&x.to_be_bytes());
    }
}

impl Encoder {
    pub fn new() -> Encoder {
        Encoder::default()
    }

    /// Encodes `body` with the header fields of `header` (type, item count,
    /// fragment counter and payload size are filled in), calling `emit` once
    /// per datagram. Returns the number of datagrams.
    pub fn encode(
        &mut self,
        header: &Header,
        body: &Body,
        max_payload: usize,
        mut emit: impl FnMut(&[u8]),
    ) -> Result<usize, MvnStreamError> {
        let max_payload = max_payload.clamp(1, MAX_PAYLOAD);
        self.payload.clear();
        self.cuts.clear();
        let (p, c) = (&mut self.payload, &mut self.cuts);
        let itemised = match body {
            Body::PoseEuler(v) => {
                push_items(v, p, c);
                true
            }
            Body::PoseQuaternion(v) | Body::Unity(v) => {
                push_items(v, p, c);
                true
            }
            Body::Markers(v) => {
                push_items(v, p, c);
                true
            }
            Body::JointAngles(v) => {
                push_items(v, p, c);
                true
            }
            Body::LinearKinematics(v) => {
                push_items(v, p, c);
                true
            }
            Body::AngularKinematics(v) => {
                push_items(v, p, c);
                true
            }
            Body::Trackers(v) => {
                push_items(v, p, c);
                true
            }
            Body::CentreOfMass(com) => {
                push_items(std::slice::from_ref(com), p, c);
                true
            }
            Body::Metadata(fields) => {
                let text: String = fields.iter().map(|(k, v)| format!("{k}:{v}\n")).collect();
                push_text(&text, p);
                false
            }
            Body::Scale(info) => {
                p.extend_from_slice(&(info.segments.len() as i32).to_be_bytes());
                for (name, origin) in &info.segments {
                    push_text(name, p);
                    push_f32s(origin, p);
                }
                p.extend_from_slice(&(info.points.len() as i32).to_be_bytes());
                for pt in &info.points {
                    p.extend_from_slice(&pt.segment.to_be_bytes());
                    p.extend_from_slice(&pt.point.to_be_bytes());
                    push_text(&pt.name, p);
                    p.extend_from_slice(&pt.flags.to_be_bytes());
                    push_f32s(&pt.position_m, p);
                }
                false
            }
            Body::TimeCode(t) => {
                push_text(t, p);
                false
            }
        };
        // Fragment boundaries: (payload end, items so far).
        let bounds = &mut self.bounds;
        bounds.clear();
        if itemised {
            // A fragment holds at most 255 items: the count is one byte.
            let (mut start, mut start_items) = (0, 0);
            let mut prev = (0usize, 0usize);
            for &(end, k) in &self.cuts {
                if (end - start > max_payload || k - start_items > 255) && prev.0 > start {
                    bounds.push(prev);
                    (start, start_items) = prev;
                }
                prev = (end, k);
            }
            bounds.push(prev);
        } else {
            let n = self.payload.len();
            let mut end = 0;
            loop {
                end = (end + max_payload).min(n);
                bounds.push((end, 1));
                if end >= n {
                    break;
                }
            }
        }
        if bounds.len() > 128 {
            return Err(MvnStreamError::TooManyFragments {
                kind: body.message_type().name(),
                fragments: bounds.len(),
            });
        }
        let last = bounds.len() - 1;
        let (mut start, mut items_before) = (0, 0);
        for (k, &(end, items)) in self.bounds.iter().enumerate() {
            let mut h = *header;
            h.message_type = body.message_type();
            h.datagram_counter = k as u8 | if k == last { 0x80 } else { 0 };
            h.item_count = if itemised {
                (items - items_before) as u16
            } else {
                1
            };
            h.payload_len = (end - start) as u16;
            self.datagram.clear();
            self.datagram.reserve(HEADER_LEN + end - start);
            h.write(&mut self.datagram);
            self.datagram.extend_from_slice(&self.payload[start..end]);
            emit(&self.datagram);
            start = end;
            items_before = items;
        }
        Ok(self.bounds.len())
    }
}
