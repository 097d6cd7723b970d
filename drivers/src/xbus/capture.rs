//! A raw capture of a tracker's serial bytes, listed message by message (what
//! `underfoot inspect --format xbus FILE --messages` prints): every message,
//! or the decoded MTData2 samples, with the bytes that are no usable message
//! reported at their byte offsets rather than hidden.

use thiserror::Error;

use super::XbusError;
use super::frame::{DecodeEvent, FrameDecoder, FrameRef, MAX_DATA_LEN};
use super::message_id;
use super::mtdata2::{XbusSample, decode_mtdata2};

/// What a listing holds besides its warnings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum CaptureView {
    /// Every message, whatever its ID.
    Messages,
    /// The MTData2 messages, decoded; other messages are left out.
    Samples,
}

/// One entry of a listing, in byte order.
#[derive(Debug)]
pub enum CaptureEntry<'a> {
    /// A whole message (its `raw` bytes run from preamble through checksum).
    Message(FrameRef<'a>),
    /// An MTData2 message's sample; `offset` is its preamble's byte.
    Sample { offset: u64, sample: &'a XbusSample },
    /// Bytes that are no usable message.
    Warning(CaptureWarning),
}

/// Bytes of a capture that are no usable message; the text names the byte
/// offset into the capture.
#[derive(Debug, Error)]
pub enum CaptureWarning {
    #[error("{len} bytes at byte {offset} belong to no message")]
    Skipped { offset: u64, len: u64 },
    #[error("bad checksum in the message at byte {offset}")]
    BadChecksum { offset: u64 },
    #[error("implausible length {len} at byte {offset}")]
    Oversized { offset: u64, len: usize },
    /// One bad message does not hide the rest of the capture.
    #[error("MTData2 message at byte {offset}: {error}")]
    Undecodable { offset: u64, error: XbusError },
}

/// Lists `capture` as `view` says, handing each entry to `on` in byte order.
/// The first error `on` returns ends the listing and is returned (a closed
/// output, say); bad bytes in the capture are entries, never errors.
pub fn list_capture<E>(
    capture: &[u8],
    view: CaptureView,
    mut on: impl FnMut(CaptureEntry<'_>) -> Result<(), E>,
) -> Result<(), E> {
    // Any bus ID and the longest length a frame can announce: a capture may
    // come from a bus master or be cut anywhere.
    let mut decoder = FrameDecoder::with_limits(MAX_DATA_LEN, false);
    let mut failure = None;
    let mut each = |event: DecodeEvent<'_>| {
        if failure.is_some() {
            return;
        }
        let sample;
        let entry = match event {
            DecodeEvent::Frame(f) if view == CaptureView::Messages => CaptureEntry::Message(f),
            DecodeEvent::Frame(f) if f.message_id == message_id::MTDATA2 => {
                match decode_mtdata2(f.data) {
                    Ok(decoded) => {
                        sample = decoded;
                        CaptureEntry::Sample {
                            offset: f.offset,
                            sample: &sample,
                        }
                    }
                    Err(error) => CaptureEntry::Warning(CaptureWarning::Undecodable {
                        offset: f.offset,
                        error,
                    }),
                }
            }
            DecodeEvent::Frame(_) => return,
            DecodeEvent::Skipped { offset, len } => {
                CaptureEntry::Warning(CaptureWarning::Skipped { offset, len })
            }
            DecodeEvent::BadChecksum { offset } => {
                CaptureEntry::Warning(CaptureWarning::BadChecksum { offset })
            }
            DecodeEvent::Oversized { offset, len } => {
                CaptureEntry::Warning(CaptureWarning::Oversized { offset, len })
            }
        };
        failure = on(entry).err();
    };
    decoder.feed(capture, &mut each);
    decoder.finish(&mut each);
    failure.map_or(Ok(()), Err)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::xbus::frame::{MASTER_BUS_ID, encode_frame};
    use crate::xbus::mtdata2::encode_mtdata2;

    fn frame(id: u8, data: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode_frame(MASTER_BUS_ID, id, data, &mut v).unwrap();
        v
    }

    /// Every entry as one line: hex, the packet counter, or the warning.
    fn listing(capture: &[u8], view: CaptureView) -> Vec<String> {
        let mut lines = Vec::new();
        list_capture(capture, view, |e| {
            lines.push(match e {
                CaptureEntry::Message(f) => format!("{} {}", f.offset, f.hex()),
                CaptureEntry::Sample { offset, sample } => {
                    format!("{offset} #{:?}", sample.packet_counter)
                }
                CaptureEntry::Warning(w) => w.to_string(),
            });
            Ok::<(), ()>(())
        })
        .unwrap();
        lines
    }

    fn sample(counter: u16) -> Vec<u8> {
        let s = XbusSample {
            packet_counter: Some(counter),
            ..XbusSample::default()
        };
        let mut data = Vec::new();
        encode_mtdata2(&s, crate::xbus::NumberFormat::Float32, &mut data).unwrap();
        frame(message_id::MTDATA2, &data)
    }

    /// Garbage, a WakeUp, two samples, an MTData2 whose item overruns its
    /// message, a corrupted checksum and a cut-off tail.
    fn capture() -> Vec<u8> {
        let mut c = vec![1, 2, 3];
        c.extend(frame(message_id::WAKE_UP, &[]));
        c.extend(sample(7));
        c.extend(frame(message_id::MTDATA2, &[0x10, 0x20, 0x05, 0x00]));
        let mut bad = sample(8);
        *bad.last_mut().unwrap() ^= 1;
        c.extend(bad);
        c.extend(sample(9));
        c.extend([0xFA, 0xFF]);
        c
    }

    #[test]
    fn every_message_is_listed_with_the_bad_bytes_at_their_offsets() {
        let c = capture();
        let lines = listing(&c, CaptureView::Messages);
        let len = sample(7).len() as u64;
        let (wake, s7, overrun) = (3, 8, 8 + len);
        let bad = overrun + 9;
        let s9 = bad + len;
        assert_eq!(
            lines,
            vec![
                "3 bytes at byte 0 belong to no message".to_string(),
                format!("{wake} faff3e00c3"),
                format!("{s7} {}", crate::xbus::frame::hex(&sample(7))),
                format!("{overrun} faff36041020050092"),
                format!("bad checksum in the message at byte {bad}"),
                format!("{len} bytes at byte {bad} belong to no message"),
                format!("{s9} {}", crate::xbus::frame::hex(&sample(9))),
                format!("2 bytes at byte {} belong to no message", s9 + len),
            ]
        );
    }

    #[test]
    fn samples_are_decoded_and_an_undecodable_one_is_a_warning() {
        let c = capture();
        let lines = listing(&c, CaptureView::Samples);
        let len = sample(7).len() as u64;
        let bad = 8 + len + 9;
        assert_eq!(
            lines,
            vec![
                "3 bytes at byte 0 belong to no message".to_string(),
                "8 #Some(7)".to_string(),
                format!(
                    "MTData2 message at byte {}: MTData2 item 0x1020 at payload byte 0 claims 5 bytes, only 1 left",
                    8 + len
                ),
                format!("bad checksum in the message at byte {bad}"),
                format!("{len} bytes at byte {bad} belong to no message"),
                format!("{} #Some(9)", bad + len),
                format!("2 bytes at byte {} belong to no message", bad + 2 * len),
            ]
        );
    }

    #[test]
    fn the_first_error_of_the_caller_ends_the_listing() {
        let c = capture();
        let mut seen = 0;
        let r = list_capture(&c, CaptureView::Messages, |_| {
            seen += 1;
            if seen == 2 { Err("closed") } else { Ok(()) }
        });
        assert_eq!(r, Err("closed"));
        assert_eq!(seen, 2);
    }
}
