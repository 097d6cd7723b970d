//! Xbus framing: `FA` preamble, bus ID, message ID, length (0–254, or `FF`
//! then a big-endian u16), data, checksum. The checksum makes the sum of every
//! byte after the preamble, itself included, 0 mod 256.
//!
//! [`FrameDecoder`] takes bytes in whatever chunks a serial port delivers and
//! reports frames that borrow its buffer, so that a warm decoder allocates
//! nothing per frame. A false preamble (garbage that happens to hold `FA`) is
//! found out by its checksum or its implausible length; the decoder then
//! resumes one byte after it, so a real frame inside the false one's span is
//! still found.

use std::fmt::Write as _;

use super::XbusError;

pub const PREAMBLE: u8 = 0xFA;
/// The bus ID of an MTi's own messages and of requests to it.
pub const MASTER_BUS_ID: u8 = 0xFF;
/// A length byte of `FF` announces a two-byte extended length.
pub const EXTENDED_LENGTH: u8 = 0xFF;
/// The most data a frame can carry (extended length).
pub const MAX_DATA_LEN: usize = 0xFFFF;
/// The decoder's default bound on plausible data lengths: MTi data messages
/// stay far below it, and a false preamble announcing more is given up at once
/// instead of stalling the stream while 64 KiB arrive.
pub const DEFAULT_MAX_DATA_LEN: usize = 2048;

/// An owned frame.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Frame {
    pub bus_id: u8,
    pub message_id: u8,
    pub data: Vec<u8>,
}

impl Frame {
    /// A frame on the master bus ID.
    pub fn new(message_id: u8, data: impl Into<Vec<u8>>) -> Frame {
        Frame {
            bus_id: MASTER_BUS_ID,
            message_id,
            data: data.into(),
        }
    }

    /// Appends the encoded frame to `out`.
    pub fn encode(&self, out: &mut Vec<u8>) -> Result<usize, XbusError> {
        encode_frame(self.bus_id, self.message_id, &self.data, out)
    }
}

/// The checksum byte for the bytes between the preamble and the checksum.
pub fn checksum(header_and_data: &[u8]) -> u8 {
    0u8.wrapping_sub(header_and_data.iter().fold(0u8, |s, &b| s.wrapping_add(b)))
}

/// Appends one frame to `out` and returns its length in bytes. The extended
/// length is used only where the data needs it (255 bytes or more).
pub fn encode_frame(
    bus_id: u8,
    message_id: u8,
    data: &[u8],
    out: &mut Vec<u8>,
) -> Result<usize, XbusError> {
    if data.len() > MAX_DATA_LEN {
        return Err(XbusError::FrameTooLong { len: data.len() });
    }
    let start = out.len();
    out.push(PREAMBLE);
    out.push(bus_id);
    out.push(message_id);
    if data.len() < usize::from(EXTENDED_LENGTH) {
        out.push(data.len() as u8);
    } else {
        out.push(EXTENDED_LENGTH);
        out.extend_from_slice(&(data.len() as u16).to_be_bytes());
    }
    out.extend_from_slice(data);
    let sum = checksum(&out[start + 1..]);
    out.push(sum);
    Ok(out.len() - start)
}

/// A decoded frame borrowing the decoder's buffer.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FrameRef<'a> {
    /// Stream offset of the preamble.
    pub offset: u64,
    pub bus_id: u8,
    pub message_id: u8,
    pub data: &'a [u8],
    /// The whole frame, preamble through checksum.
    pub raw: &'a [u8],
}

impl FrameRef<'_> {
    pub fn to_frame(&self) -> Frame {
        Frame {
            bus_id: self.bus_id,
            message_id: self.message_id,
            data: self.data.to_vec(),
        }
    }

    /// The whole frame as one lowercase hex string (a `messages.golden` line).
    pub fn hex(&self) -> String {
        hex(self.raw)
    }
}

/// Lowercase hex, two digits a byte, no separators.
pub fn hex(bytes: &[u8]) -> String {
    let mut s = String::with_capacity(bytes.len() * 2);
    for b in bytes {
        let _ = write!(s, "{b:02x}");
    }
    s
}

/// What the decoder found.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DecodeEvent<'a> {
    Frame(FrameRef<'a>),
    /// A preamble whose frame failed its checksum; decoding resumed one byte after it.
    BadChecksum {
        offset: u64,
    },
    /// A preamble announcing more data than the decoder's bound.
    Oversized {
        offset: u64,
        len: usize,
    },
    /// A run of bytes that belonged to no frame (reported when the run ends).
    Skipped {
        offset: u64,
        len: u64,
    },
}

/// Counts since the decoder was made.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct DecoderStats {
    pub frames: u64,
    /// Bytes that belonged to no frame: garbage, false preambles and a
    /// truncated tail given up at [`FrameDecoder::finish`].
    pub skipped_bytes: u64,
    pub bad_checksums: u64,
    pub oversized: u64,
    /// Of the skipped bytes, those given up at the end of input (a frame cut off).
    pub truncated_bytes: u64,
}

/// A streaming Xbus frame decoder with a bounded buffer.
#[derive(Clone, Debug)]
pub struct FrameDecoder {
    buf: Vec<u8>,
    /// Index in `buf` of the first byte not yet consumed.
    start: usize,
    /// Stream offset of `buf[0]`.
    base: u64,
    max_data_len: usize,
    master_only: bool,
    stats: DecoderStats,
    /// The current run of skipped bytes: stream offset and length.
    run: Option<(u64, u64)>,
}

impl Default for FrameDecoder {
    fn default() -> Self {
        FrameDecoder::new()
    }
}

impl FrameDecoder {
    /// Accepts any bus ID and data up to [`DEFAULT_MAX_DATA_LEN`] bytes.
    pub fn new() -> FrameDecoder {
        FrameDecoder::with_limits(DEFAULT_MAX_DATA_LEN, false)
    }

    /// `max_data_len` is clamped to [`MAX_DATA_LEN`]; `master_only` treats a
    /// preamble followed by any bus ID but `FF` as garbage (an MTi speaks only
    /// on `FF`, and the check rejects most false preambles at once).
    pub fn with_limits(max_data_len: usize, master_only: bool) -> FrameDecoder {
        let max_data_len = max_data_len.min(MAX_DATA_LEN);
        FrameDecoder {
            buf: Vec::with_capacity(2 * (max_data_len + 7)),
            start: 0,
            base: 0,
            max_data_len,
            master_only,
            stats: DecoderStats::default(),
            run: None,
        }
    }

    pub fn stats(&self) -> DecoderStats {
        self.stats
    }

    /// Bytes held for a frame not yet complete.
    pub fn buffered(&self) -> usize {
        self.buf.len() - self.start
    }

    /// Stream offset of the next byte to be fed.
    pub fn position(&self) -> u64 {
        self.base + self.buf.len() as u64
    }

    /// The buffer never holds more than this: two of the longest frames.
    fn capacity(&self) -> usize {
        2 * (self.max_data_len + 7)
    }

    /// Feeds bytes; `on` sees every event, in stream order.
    pub fn feed(&mut self, mut chunk: &[u8], mut on: impl FnMut(DecodeEvent<'_>)) {
        while !chunk.is_empty() {
            self.compact();
            // After a parse at most one incomplete frame is held, so there is room.
            let room = self.capacity().saturating_sub(self.buf.len()).max(1);
            let n = room.min(chunk.len());
            self.buf.extend_from_slice(&chunk[..n]);
            chunk = &chunk[n..];
            self.parse(false, &mut on);
        }
    }

    /// Ends the input: an incomplete frame is given up (its bytes skipped and
    /// counted truncated), and any complete frame behind its false preamble is
    /// still reported.
    pub fn finish(&mut self, mut on: impl FnMut(DecodeEvent<'_>)) {
        let before = self.stats.skipped_bytes;
        self.parse(true, &mut on);
        self.stats.truncated_bytes += self.stats.skipped_bytes - before;
        self.flush_run(&mut on);
        self.compact();
    }

    fn compact(&mut self) {
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.base += self.start as u64;
            self.start = 0;
        }
    }

    fn skip(&mut self, n: usize) {
        if n == 0 {
            return;
        }
        let offset = self.base + self.start as u64;
        self.stats.skipped_bytes += n as u64;
        self.run = match self.run {
            Some((o, len)) => Some((o, len + n as u64)),
            None => Some((offset, n as u64)),
        };
        self.start += n;
    }

    fn flush_run(&mut self, on: &mut impl FnMut(DecodeEvent<'_>)) {
        if let Some((offset, len)) = self.run.take() {
            on(DecodeEvent::Skipped { offset, len });
        }
    }

    fn parse(&mut self, last: bool, on: &mut impl FnMut(DecodeEvent<'_>)) {
        loop {
            let avail = &self.buf[self.start..];
            let Some(p) = avail.iter().position(|&b| b == PREAMBLE) else {
                self.skip(avail.len());
                return;
            };
            self.skip(p);
            let avail = &self.buf[self.start..];
            let offset = self.base + self.start as u64;
            // The length of the frame at `avail`, or None while incomplete.
            let header = if avail.len() < 2 {
                None
            } else if self.master_only && avail[1] != MASTER_BUS_ID {
                self.skip(1);
                continue;
            } else if avail.len() < 4 {
                None
            } else if avail[3] == EXTENDED_LENGTH {
                (avail.len() >= 6)
                    .then(|| (usize::from(u16::from_be_bytes([avail[4], avail[5]])), 6))
            } else {
                Some((usize::from(avail[3]), 4))
            };
            let Some((len, header_len)) = header else {
                if last {
                    let n = avail.len().min(1);
                    self.skip(n);
                    if self.buffered() == 0 {
                        return;
                    }
                    continue;
                }
                return;
            };
            if len > self.max_data_len {
                self.stats.oversized += 1;
                on(DecodeEvent::Oversized { offset, len });
                self.skip(1);
                continue;
            }
            let total = header_len + len + 1;
            if avail.len() < total {
                if last {
                    self.skip(1);
                    continue;
                }
                return;
            }
            let sum = avail[1..total].iter().fold(0u8, |s, &b| s.wrapping_add(b));
            if sum != 0 {
                self.stats.bad_checksums += 1;
                on(DecodeEvent::BadChecksum { offset });
                self.skip(1);
                continue;
            }
            self.flush_run(on);
            self.stats.frames += 1;
            let s = self.start;
            self.start += total;
            let raw = &self.buf[s..s + total];
            on(DecodeEvent::Frame(FrameRef {
                offset,
                bus_id: raw[1],
                message_id: raw[2],
                data: &raw[header_len..header_len + len],
                raw,
            }));
        }
    }
}

/// Decodes a whole byte slice: every frame, owned, with the decoder's counts.
pub fn decode_all(bytes: &[u8]) -> (Vec<Frame>, DecoderStats) {
    let mut d = FrameDecoder::with_limits(MAX_DATA_LEN, false);
    let mut frames = Vec::new();
    let mut take = |e: DecodeEvent<'_>| {
        if let DecodeEvent::Frame(f) = e {
            frames.push(f.to_frame());
        }
    };
    d.feed(bytes, &mut take);
    d.finish(&mut take);
    (frames, d.stats())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn enc(id: u8, data: &[u8]) -> Vec<u8> {
        let mut v = Vec::new();
        encode_frame(MASTER_BUS_ID, id, data, &mut v).unwrap();
        v
    }

    #[test]
    fn reference_frames_encode_byte_for_byte() {
        assert_eq!(enc(0x30, &[]), [0xFA, 0xFF, 0x30, 0x00, 0xD1]);
        assert_eq!(enc(0x10, &[]), [0xFA, 0xFF, 0x10, 0x00, 0xF1]);
        assert_eq!(enc(0x36, &[]), [0xFA, 0xFF, 0x36, 0x00, 0xCB]);
        assert_eq!(enc(0x42, &[0x04]), [0xFA, 0xFF, 0x42, 0x01, 0x04, 0xBA]);
    }

    #[test]
    fn extended_length_from_255_bytes() {
        let f = enc(0x36, &[7; 254]);
        assert_eq!(f[3], 254);
        let f = enc(0x36, &[7; 300]);
        assert_eq!(&f[3..6], &[0xFF, 0x01, 0x2C]);
        assert_eq!(f.len(), 6 + 300 + 1);
        let (frames, stats) = decode_all(&f);
        assert_eq!(frames, vec![Frame::new(0x36, vec![7; 300])]);
        assert_eq!(stats.skipped_bytes, 0);
        assert!(matches!(
            encode_frame(0xFF, 0x36, &vec![0; 70_000], &mut Vec::new()),
            Err(XbusError::FrameTooLong { len: 70_000 })
        ));
    }

    #[test]
    fn garbage_and_split_chunks_are_handled() {
        let mut stream = vec![1, 2, 0xFA, 0xFF, 0x36, 0x05, 9];
        stream.extend(enc(0x30, &[]));
        stream.extend([0xFA]);
        stream.extend(enc(0x36, &[1, 2, 3]));
        for chunk in 1..stream.len() {
            let mut d = FrameDecoder::new();
            let mut got = Vec::new();
            let mut bad = 0;
            let mut on = |e: DecodeEvent<'_>| match e {
                DecodeEvent::Frame(f) => got.push((f.offset, f.message_id, f.data.to_vec())),
                DecodeEvent::BadChecksum { .. } => bad += 1,
                _ => {}
            };
            for c in stream.chunks(chunk) {
                d.feed(c, &mut on);
            }
            d.finish(&mut on);
            assert_eq!(
                got,
                vec![(7, 0x30, vec![]), (13, 0x36, vec![1, 2, 3])],
                "chunk {chunk}"
            );
            assert_eq!(d.stats().skipped_bytes, 8, "chunk {chunk}");
            assert!(bad >= 1);
        }
    }

    #[test]
    fn a_truncated_tail_is_counted_at_finish() {
        let f = enc(0x36, &[1, 2, 3, 4]);
        let mut d = FrameDecoder::new();
        d.feed(&f[..6], |_| panic!("no event yet"));
        assert_eq!(d.buffered(), 6);
        let mut skipped = 0;
        d.finish(|e| {
            if let DecodeEvent::Skipped { len, .. } = e {
                skipped += len
            }
        });
        assert_eq!(skipped, 6);
        assert_eq!(d.stats().truncated_bytes, 6);
        assert_eq!(d.buffered(), 0);
    }

    #[test]
    fn master_only_rejects_other_bus_ids_at_once() {
        let mut d = FrameDecoder::with_limits(DEFAULT_MAX_DATA_LEN, true);
        let mut stream = vec![0xFA, 0x01, 0x36, 0xF0];
        stream.extend(enc(0x10, &[]));
        let mut n = 0;
        d.feed(&stream, |e| n += matches!(e, DecodeEvent::Frame(_)) as u32);
        assert_eq!(n, 1);
        assert_eq!(d.stats().skipped_bytes, 4);
    }

    #[test]
    fn oversized_lengths_are_given_up_without_waiting() {
        let mut d = FrameDecoder::new();
        let mut stream = vec![0xFA, 0xFF, 0x36, 0xFF, 0xFF, 0x00];
        stream.extend(enc(0x10, &[]));
        let mut frames = 0;
        d.feed(&stream, |e| {
            frames += matches!(e, DecodeEvent::Frame(_)) as u32
        });
        assert_eq!(frames, 1);
        assert_eq!(d.stats().oversized, 1);
    }
}
