//! The underfoot insole profile, version 1: our own GATT service for a 16-cell
//! pressure insole, since Moticon publishes no BLE description of theirs.
//!
//! The UUIDs are random 128-bit (version 4) UUIDs drawn for this project; they
//! belong to no vendor and no Bluetooth SIG assignment. One notification of the
//! insole characteristic carries one sample as a [`FRAME_LEN`]-byte frame,
//! little-endian (the BLE convention):
//!
//! | offset | type | field |
//! |---|---|---|
//! | 0 | u8 | format version, [`FRAME_VERSION`] |
//! | 1 | u8 | side: 0 left, 1 right |
//! | 2 | u32 | sequence number, +1 per sample, wraps from 2³²−1 to 0 |
//! | 6 | u32 | device time in 100 µs ticks, wraps after 2³² ticks (about 4.97 days) |
//! | 10 | 16 × u16 | pressure of cells 1..16 in 0.25 N/cm² |
//! | 42 | 3 × i16 | acceleration X, Y, Z in 1/2048 g |
//! | 48 | 3 × i16 | angular rate X, Y, Z in 0.07 dps |
//! | 54 | u16 | total force in N |
//! | 56 | 2 × i16 | centre of pressure X, Y in 1/10000 of the normalised frame |
//! | 60 | u16 | CRC-16/CCITT-FALSE of bytes 0..60 |
//!
//! 62 bytes do not fit the 20-byte payload of the default ATT MTU of 23: a
//! central must negotiate an ATT MTU of at least [`MIN_ATT_MTU`] (65); 247 with
//! Data Length Extension puts each frame in one link-layer packet. A truncated
//! notification fails the length check and is counted malformed. The full
//! description is `docs/ble-profile.md`.
//!
//! This module is pure (no Bluetooth stack): the simulator, the decoder and
//! the tests share it without any feature.

use glam::{Vec2, Vec3};

use crate::body::Side;
use crate::insole::{CELL_COUNT, InsoleSample};

/// Primary service of the underfoot insole profile (random UUID of our own).
pub const SERVICE_UUID: u128 = 0x999f5262_d6cd_4149_b298_3bacdc290bbd;
/// Notify characteristic carrying one [`InsoleFrame`] per notification.
pub const SAMPLE_CHARACTERISTIC_UUID: u128 = 0x71aec57d_dfc1_474e_9767_fe770dab6d16;
/// Prefix of the advertised local name: `underfoot-insole-L-<serial>` or `-R-`.
pub const NAME_PREFIX: &str = "underfoot-insole";

/// Frame format this code writes and reads.
pub const FRAME_VERSION: u8 = 1;
/// Bytes of one notification frame, check value included.
pub const FRAME_LEN: usize = 62;
/// Smallest ATT MTU that carries a whole frame (an ATT notification takes 3 bytes).
pub const MIN_ATT_MTU: u16 = FRAME_LEN as u16 + 3;

/// Device-time tick: 100 µs.
pub const TICK_S: f64 = 1e-4;
/// Pressure step, N/cm².
pub const PRESSURE_STEP_N_CM2: f32 = 0.25;
/// Acceleration step, g.
pub const ACCELERATION_STEP_G: f32 = 1.0 / 2048.0;
/// Angular-rate step, dps.
pub const ANGULAR_RATE_STEP_DPS: f32 = 0.07;
/// Centre-of-pressure step, normalised frame.
pub const COP_STEP: f32 = 1e-4;

const CHECKED_LEN: usize = FRAME_LEN - 2;

/// Why a notification is not a valid frame.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    #[error("frame of {len} bytes, expected {expected} (ATT MTU below {MIN_ATT_MTU}?)")]
    WrongLength { len: usize, expected: usize },
    #[error("check value {found:#06x}, computed {computed:#06x}")]
    BadCheck { found: u16, computed: u16 },
    #[error("frame format version {0}, this reader knows {FRAME_VERSION}")]
    UnknownVersion(u8),
    #[error("side byte {0} is neither 0 (left) nor 1 (right)")]
    BadSide(u8),
    /// For other decoders (a vendor profile): anything else that is wrong.
    #[error("{0}")]
    Invalid(String),
}

/// One frame in the profile's integer units, exactly as on the air, so that
/// `decode(encode(f)) == f` for every value.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct InsoleFrame {
    pub side: Side,
    pub sequence: u32,
    /// Device time in 100 µs ticks (wrapping).
    pub device_ticks: u32,
    /// Cells 1..16 in 0.25 N/cm².
    pub pressure_quarter_n_cm2: [u16; CELL_COUNT],
    /// 1/2048 g.
    pub acceleration: [i16; 3],
    /// 0.07 dps.
    pub angular_rate: [i16; 3],
    pub total_force_n: u16,
    /// 1/10000 of the normalised insole frame.
    pub cop: [i16; 2],
}

/// CRC-16/CCITT-FALSE (poly 0x1021, init 0xFFFF, no reflection, no final xor),
/// written out here because no CRC crate is in the tree; check("123456789") = 0x29B1.
pub fn crc16_ccitt_false(bytes: &[u8]) -> u16 {
    let mut crc: u16 = 0xFFFF;
    for &b in bytes {
        crc ^= u16::from(b) << 8;
        for _ in 0..8 {
            crc = if crc & 0x8000 != 0 {
                (crc << 1) ^ 0x1021
            } else {
                crc << 1
            };
        }
    }
    crc
}

fn side_byte(side: Side) -> u8 {
    match side {
        Side::Left => 0,
        Side::Right => 1,
    }
}

/// Float to a step count, rounded; `as` saturates out-of-range values and maps
/// NaN to 0, which is what a sensor at its range limit reports.
fn steps_u16(v: f32, step: f32) -> u16 {
    (v / step).round() as u16
}

fn steps_i16(v: f32, step: f32) -> i16 {
    (v / step).round() as i16
}

impl InsoleFrame {
    /// Quantises a sample to the profile's units (saturating at each field's
    /// range; NaN becomes 0). Device time wraps modulo 2³² ticks.
    pub fn from_sample(sample: &InsoleSample, sequence: u32) -> InsoleFrame {
        let ticks = (sample.device_time_s / TICK_S).round() as i64;
        let a = sample.acceleration_g;
        let w = sample.angular_rate_dps;
        InsoleFrame {
            side: sample.side,
            sequence,
            device_ticks: ticks.rem_euclid(1 << 32) as u32,
            pressure_quarter_n_cm2: sample
                .pressure_n_cm2
                .map(|p| steps_u16(p, PRESSURE_STEP_N_CM2)),
            acceleration: [a.x, a.y, a.z].map(|v| steps_i16(v, ACCELERATION_STEP_G)),
            angular_rate: [w.x, w.y, w.z].map(|v| steps_i16(v, ANGULAR_RATE_STEP_DPS)),
            total_force_n: sample.total_force_n.round() as u16,
            cop: [sample.cop.x, sample.cop.y].map(|v| steps_i16(v, COP_STEP)),
        }
    }

    /// Device time in seconds within the current wrap (0..429496.7296 s).
    pub fn device_time_s(&self) -> f64 {
        f64::from(self.device_ticks) * TICK_S
    }

    /// The sample in physical units, at `device_time_s` (the caller's unwrapped
    /// device time; [`InsoleFrame::device_time_s`] if it does not unwrap).
    pub fn to_sample(&self, device_time_s: f64) -> InsoleSample {
        let v3 = |r: [i16; 3], step: f32| {
            Vec3::new(
                f32::from(r[0]) * step,
                f32::from(r[1]) * step,
                f32::from(r[2]) * step,
            )
        };
        InsoleSample {
            side: self.side,
            device_time_s,
            pressure_n_cm2: self
                .pressure_quarter_n_cm2
                .map(|p| f32::from(p) * PRESSURE_STEP_N_CM2),
            acceleration_g: v3(self.acceleration, ACCELERATION_STEP_G),
            angular_rate_dps: v3(self.angular_rate, ANGULAR_RATE_STEP_DPS),
            total_force_n: f32::from(self.total_force_n),
            cop: Vec2::new(
                f32::from(self.cop[0]) * COP_STEP,
                f32::from(self.cop[1]) * COP_STEP,
            ),
        }
    }

    /// The notification bytes, check value included.
    pub fn encode(&self) -> [u8; FRAME_LEN] {
        let mut out = [0u8; FRAME_LEN];
        let mut w = Writer {
            buf: &mut out,
            at: 0,
        };
        w.put(&[FRAME_VERSION, side_byte(self.side)]);
        w.put(&self.sequence.to_le_bytes());
        w.put(&self.device_ticks.to_le_bytes());
        for p in self.pressure_quarter_n_cm2 {
            w.put(&p.to_le_bytes());
        }
        for v in self.acceleration.iter().chain(&self.angular_rate) {
            w.put(&v.to_le_bytes());
        }
        w.put(&self.total_force_n.to_le_bytes());
        for v in self.cop {
            w.put(&v.to_le_bytes());
        }
        let crc = crc16_ccitt_false(&out[..CHECKED_LEN]);
        out[CHECKED_LEN..].copy_from_slice(&crc.to_le_bytes());
        out
    }

    /// Reads one notification. Checks, in order: length, check value, version,
    /// side; any failure is an error, never a panic.
    pub fn decode(bytes: &[u8]) -> Result<InsoleFrame, FrameError> {
        let Ok(bytes) = <&[u8; FRAME_LEN]>::try_from(bytes) else {
            return Err(FrameError::WrongLength {
                len: bytes.len(),
                expected: FRAME_LEN,
            });
        };
        let found = u16::from_le_bytes([bytes[CHECKED_LEN], bytes[CHECKED_LEN + 1]]);
        let computed = crc16_ccitt_false(&bytes[..CHECKED_LEN]);
        if found != computed {
            return Err(FrameError::BadCheck { found, computed });
        }
        if bytes[0] != FRAME_VERSION {
            return Err(FrameError::UnknownVersion(bytes[0]));
        }
        let side = match bytes[1] {
            0 => Side::Left,
            1 => Side::Right,
            b => return Err(FrameError::BadSide(b)),
        };
        let u16_at = |o: usize| u16::from_le_bytes([bytes[o], bytes[o + 1]]);
        let i16_at = |o: usize| i16::from_le_bytes([bytes[o], bytes[o + 1]]);
        let u32_at =
            |o: usize| u32::from_le_bytes([bytes[o], bytes[o + 1], bytes[o + 2], bytes[o + 3]]);
        Ok(InsoleFrame {
            side,
            sequence: u32_at(2),
            device_ticks: u32_at(6),
            pressure_quarter_n_cm2: std::array::from_fn(|i| u16_at(10 + 2 * i)),
            acceleration: std::array::from_fn(|i| i16_at(42 + 2 * i)),
            angular_rate: std::array::from_fn(|i| i16_at(48 + 2 * i)),
            total_force_n: u16_at(54),
            cop: std::array::from_fn(|i| i16_at(56 + 2 * i)),
        })
    }
}

/// Sequential little-endian writer into the fixed-size frame; its offsets are
/// fixed by the layout, so it never runs past the end.
struct Writer<'a> {
    buf: &'a mut [u8; FRAME_LEN],
    at: usize,
}

impl Writer<'_> {
    fn put(&mut self, b: &[u8]) {
        self.buf[self.at..self.at + b.len()].copy_from_slice(b);
        self.at += b.len();
    }
}

/// The advertised local name of an insole: `underfoot-insole-L-<serial>`.
pub fn advertised_name(side: Side, serial: &str) -> String {
    let s = match side {
        Side::Left => 'L',
        Side::Right => 'R',
    };
    format!("{NAME_PREFIX}-{s}-{serial}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn crc_check_value() {
        assert_eq!(crc16_ccitt_false(b"123456789"), 0x29B1);
        assert_eq!(crc16_ccitt_false(b""), 0xFFFF);
    }

    #[test]
    fn uuids_are_random_version_4() {
        for u in [SERVICE_UUID, SAMPLE_CHARACTERISTIC_UUID] {
            assert_eq!((u >> 76) & 0xF, 4, "version nibble");
            assert_eq!((u >> 62) & 0b11, 0b10, "RFC 4122 variant");
        }
        assert_eq!(MIN_ATT_MTU, 65);
    }
}
