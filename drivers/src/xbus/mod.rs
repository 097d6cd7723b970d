//! The Xbus serial protocol of Xsens MTi and MTw trackers.
//!
//! Layers, lowest first:
//! - [`frame`]: the frame (`FA`, bus ID, message ID, length, data, checksum), an
//!   encoder into a caller's buffer and a streaming [`FrameDecoder`] that takes
//!   bytes as a serial port delivers them and resynchronises after garbage;
//! - [`message_id`]: the message IDs and device error codes the drivers use;
//! - [`data_id`]: MTData2 data identifiers, their names, number formats and
//!   coordinate frames;
//! - [`mtdata2`]: MTData2 payloads decoded into an [`XbusSample`] (and encoded,
//!   for emitters and tests);
//! - [`output_config`]: the SetOutputConfiguration payload and its text form;
//! - [`capture`]: a raw capture listed message by message, bad bytes at their offsets;
//! - `device` (feature `live`): an MTi on a serial port, configured and read as an
//!   async stream of stamped samples.
//!
//! Multi-byte fields are big-endian on the wire. Units: m/s², rad/s, degrees for
//! Euler angles, quaternions w, x, y, z, SampleTimeFine in 10 kHz ticks.

pub mod capture;
pub mod data_id;
#[cfg(feature = "live")]
pub mod device;
pub mod frame;
pub mod message_id;
pub mod mtdata2;
pub mod output_config;

pub use capture::{CaptureEntry, CaptureView, CaptureWarning, list_capture};
pub use data_id::{CoordinateFrame, NumberFormat};
#[cfg(feature = "live")]
pub use device::{DeviceStats, XbusDevice, XbusRecord};
pub use frame::{DecodeEvent, DecoderStats, Frame, FrameDecoder, FrameRef, encode_frame};
pub use mtdata2::{RawItem, UtcTime, XbusSample, decode_mtdata2, encode_mtdata2};
pub use output_config::{
    OutputSetting, decode_output_config, encode_output_config, format_output_config,
};

use thiserror::Error;

/// What went wrong with Xbus bytes or with a device. Offsets are byte offsets:
/// into the stream for frames, into the payload for MTData2 items.
#[derive(Debug, Error)]
pub enum XbusError {
    #[error("message data is {len} bytes, more than the 65535 an Xbus frame can carry")]
    FrameTooLong { len: usize },
    #[error("bad checksum in the message starting at byte {offset}")]
    BadChecksum { offset: u64 },
    #[error("message truncated at byte {offset}: {needed} more bytes expected")]
    Truncated { offset: u64, needed: usize },
    #[error("MTData2 item header truncated at payload byte {offset} ({left} bytes left, 3 needed)")]
    ItemHeaderTruncated { offset: usize, left: usize },
    #[error(
        "MTData2 item 0x{data_id:04x} at payload byte {offset} claims {size} bytes, only {left} left"
    )]
    ItemTruncated {
        offset: usize,
        data_id: u16,
        size: usize,
        left: usize,
    },
    #[error(
        "MTData2 item {name} (0x{data_id:04x}) at payload byte {offset} is {size} bytes, expected {expected}"
    )]
    ItemSize {
        offset: usize,
        data_id: u16,
        name: String,
        size: usize,
        expected: usize,
    },
    #[error(
        "MTData2 item 0x{data_id:04x} would be {size} bytes, more than the 255 an item can hold"
    )]
    ItemTooLong { data_id: u16, size: usize },
    #[error(
        "output configuration payload is {len} bytes, not a multiple of 4 (a partial setting at byte {offset})"
    )]
    OutputConfigLength { len: usize, offset: usize },
    #[error("message 0x{message_id:02x} ({name}) has {len} data bytes, expected {expected}")]
    Payload {
        message_id: u8,
        name: &'static str,
        len: usize,
        expected: &'static str,
    },
    #[error("device error 0x{code:02x} ({name}) at stream byte {offset}")]
    Device {
        code: u8,
        name: &'static str,
        offset: u64,
    },
    #[error("no reply 0x{expected:02x} to {request} after {tries} tries of {timeout_ms} ms")]
    NoReply {
        request: &'static str,
        expected: u8,
        tries: u32,
        timeout_ms: u64,
    },
    #[error("MTData2 message at stream byte {offset}: {source}")]
    Sample {
        offset: u64,
        #[source]
        source: Box<XbusError>,
    },
    #[cfg(feature = "live")]
    #[error("serial port {path}: {source}")]
    Serial {
        path: String,
        #[source]
        source: serialport::Error,
    },
    #[error("serial I/O: {0}")]
    Io(#[from] std::io::Error),
}
