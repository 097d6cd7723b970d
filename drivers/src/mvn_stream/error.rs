use thiserror::Error;

/// Why a datagram of the MVN network stream was rejected. Offsets are bytes
/// from the start of the datagram.
#[derive(Clone, Debug, Error, PartialEq, Eq)]
pub enum MvnStreamError {
    #[error("datagram of {len} bytes is shorter than the 24-byte MXTP header")]
    Short { len: usize },
    #[error("bytes 0..4 are {found:02x?}, expected \"MXTP\"")]
    BadMagic { found: [u8; 4] },
    #[error("bytes 4..6 ({found:?}) are not a known message type")]
    UnknownType { found: [u8; 2] },
    #[error("payload size at bytes 22..24 says {declared} bytes, the datagram carries {actual}")]
    PayloadSize { declared: usize, actual: usize },
    #[error("message {kind}: {payload} payload bytes are not {items} items of {expected}")]
    ItemSize {
        kind: &'static str,
        payload: usize,
        items: usize,
        expected: &'static str,
    },
    #[error("message {kind}: {what} at byte {offset} runs past the end of the datagram")]
    Truncated {
        kind: &'static str,
        offset: usize,
        what: &'static str,
    },
    #[error("message {kind}: text at byte {offset} is not UTF-8")]
    Utf8 { kind: &'static str, offset: usize },
    #[error("message {kind}: string length {len} at byte {offset} is negative")]
    NegativeLength {
        kind: &'static str,
        offset: usize,
        len: i32,
    },
    #[error("message {kind} needs {fragments} fragments; the datagram counter allows 128")]
    TooManyFragments {
        kind: &'static str,
        fragments: usize,
    },
}
