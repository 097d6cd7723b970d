//! MTData2 payloads: a sequence of items (u16 data ID, u8 size, data), decoded
//! into an [`XbusSample`] of `f64` values whatever the number format on the
//! wire. Items of types this module does not decode are kept raw, so that a
//! capture with GNSS or pressure data still decodes.

use super::XbusError;
use super::data_id::{self as id, CoordinateFrame, NumberFormat};

/// UtcTime (0x1010): 12 bytes on the wire.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct UtcTime {
    /// Nanoseconds within the second.
    pub ns: u32,
    pub year: u16,
    pub month: u8,
    pub day: u8,
    pub hour: u8,
    pub minute: u8,
    pub second: u8,
    /// Validity flags (bit 0 date valid, bit 1 time of day valid, bit 2 fully resolved).
    pub flags: u8,
}

/// An item kept as it came.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct RawItem {
    pub data_id: u16,
    pub data: Vec<u8>,
}

/// One MTData2 message, every field `None` where the message has no such item.
/// Serialised (feature `serde`) as the JSON of `inspect --messages` and
/// `listen xbus`: the items present, under their field names, in field order;
/// `frame` and the undecoded items are left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct XbusSample {
    pub packet_counter: Option<u16>,
    /// Device time in 10 kHz ticks (wraps at 2³²).
    pub sample_time_fine: Option<u32>,
    /// Device time in whole seconds.
    pub sample_time_coarse: Option<u32>,
    pub utc_time: Option<UtcTime>,
    pub status_byte: Option<u8>,
    pub status_word: Option<u32>,
    /// Orientation of the sensor in `frame`, w, x, y, z.
    pub quaternion: Option<[f64; 4]>,
    /// Roll, pitch, yaw (x, y, z) in degrees.
    pub euler: Option<[f64; 3]>,
    /// The rotation matrix in wire order (column by column: R11, R21, R31, R12, ...).
    pub rotation_matrix: Option<[f64; 9]>,
    /// Specific force in the sensor frame, m/s² (gravity included).
    pub acceleration: Option<[f64; 3]>,
    /// Acceleration with gravity removed, in `frame`, m/s².
    pub free_acceleration: Option<[f64; 3]>,
    /// Velocity increment over the sample interval, sensor frame, m/s.
    pub delta_v: Option<[f64; 3]>,
    /// Angular rate in the sensor frame, rad/s.
    pub rate_of_turn: Option<[f64; 3]>,
    /// Normalised magnetic field in the sensor frame (arbitrary units, ~1 on Earth).
    pub magnetic_field: Option<[f64; 3]>,
    /// Orientation increment over the sample interval, w, x, y, z.
    pub delta_q: Option<[f64; 4]>,
    /// °C.
    pub temperature: Option<f64>,
    /// Coordinate frame of the orientation items (from the first one present).
    pub frame: Option<CoordinateFrame>,
    /// Items of types not decoded above, in message order.
    pub unknown: Vec<RawItem>,
}

/// One line, as `listen xbus` prints a sample: packet counter, host and
/// device time, orientation, acceleration (m/s²) and rate of turn (rad/s),
/// `-` for what the message lacks (`#7 host 1.250 s device 0.0700 s q [1.0000,
/// 0.0000, 0.0000, 0.0000] acc [0.000, 0.000, 9.810] m/s² gyr - rad/s`).
impl std::fmt::Display for crate::Stamped<XbusSample> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        fn or_dash(v: Option<String>) -> String {
            v.unwrap_or_else(|| "-".into())
        }
        let s = &self.sample;
        let vec3 = |v: Option<[f64; 3]>| {
            or_dash(v.map(|v| format!("[{:.3}, {:.3}, {:.3}]", v[0], v[1], v[2])))
        };
        let q = or_dash(
            s.quaternion
                .map(|q| format!("[{:.4}, {:.4}, {:.4}, {:.4}]", q[0], q[1], q[2], q[3])),
        );
        write!(
            f,
            "#{} host {:.3} s device {} q {q} acc {} m/s² gyr {} rad/s",
            or_dash(s.packet_counter.map(|c| c.to_string())),
            self.stamp.host_time_s,
            or_dash(self.stamp.device_time_s.map(|t| format!("{t:.4} s"))),
            vec3(s.acceleration),
            vec3(s.rate_of_turn),
        )
    }
}

/// Reads one value in `format` from the first `format.size()` bytes.
/// The caller guarantees the length.
fn read_value(b: &[u8], format: NumberFormat) -> f64 {
    match format {
        NumberFormat::Float32 => f64::from(f32::from_be_bytes([b[0], b[1], b[2], b[3]])),
        NumberFormat::Fixed1220 => {
            f64::from(i32::from_be_bytes([b[0], b[1], b[2], b[3]])) / f64::from(1u32 << 20)
        }
        NumberFormat::Fixed1632 => {
            // The fraction is unsigned; the sign lives in the integer part, so
            // -1.5 is integer -2 with fraction 0.5.
            let frac = u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
            let int = i16::from_be_bytes([b[4], b[5]]);
            let fixed = (i64::from(int) << 32) | i64::from(frac);
            fixed as f64 / (1u64 << 32) as f64
        }
        NumberFormat::Float64 => {
            f64::from_be_bytes([b[0], b[1], b[2], b[3], b[4], b[5], b[6], b[7]])
        }
    }
}

/// Decodes one value in `format`; `None` if `bytes` is not exactly one value long.
pub fn decode_value(bytes: &[u8], format: NumberFormat) -> Option<f64> {
    (bytes.len() == format.size()).then(|| read_value(bytes, format))
}

/// Appends one value in `format`. Fixed-point values are rounded to the
/// nearest step and saturate at the format's range; NaN becomes 0.
pub fn write_value(out: &mut Vec<u8>, format: NumberFormat, v: f64) {
    match format {
        NumberFormat::Float32 => out.extend_from_slice(&(v as f32).to_be_bytes()),
        NumberFormat::Fixed1220 => {
            let fixed = (v * f64::from(1u32 << 20)).round() as i32;
            out.extend_from_slice(&fixed.to_be_bytes());
        }
        NumberFormat::Fixed1632 => {
            let fixed = ((v * (1u64 << 32) as f64).round() as i64).clamp(-(1 << 47), (1 << 47) - 1);
            out.extend_from_slice(&(fixed as u32).to_be_bytes());
            out.extend_from_slice(&((fixed >> 32) as i16).to_be_bytes());
        }
        NumberFormat::Float64 => out.extend_from_slice(&v.to_be_bytes()),
    }
}

fn values<const N: usize>(data: &[u8], format: NumberFormat) -> [f64; N] {
    let s = format.size();
    std::array::from_fn(|i| read_value(&data[i * s..], format))
}

/// Decodes an MTData2 payload.
pub fn decode_mtdata2(payload: &[u8]) -> Result<XbusSample, XbusError> {
    let mut s = XbusSample::default();
    let mut at = 0usize;
    while at < payload.len() {
        let left = payload.len() - at;
        if left < 3 {
            return Err(XbusError::ItemHeaderTruncated { offset: at, left });
        }
        let data_id = u16::from_be_bytes([payload[at], payload[at + 1]]);
        let size = usize::from(payload[at + 2]);
        if left - 3 < size {
            return Err(XbusError::ItemTruncated {
                offset: at,
                data_id,
                size,
                left: left - 3,
            });
        }
        let data = &payload[at + 3..at + 3 + size];
        decode_item(&mut s, data_id, data, at)?;
        at += 3 + size;
    }
    Ok(s)
}

/// The expected size of a decoded type's data, `None` for types kept raw.
fn expected_size(kind: u16, format: NumberFormat) -> Option<usize> {
    let f = format.size();
    Some(match kind {
        id::PACKET_COUNTER => 2,
        id::SAMPLE_TIME_FINE | id::SAMPLE_TIME_COARSE | id::STATUS_WORD => 4,
        id::UTC_TIME => 12,
        id::STATUS_BYTE => 1,
        id::QUATERNION | id::DELTA_Q => 4 * f,
        id::ROTATION_MATRIX => 9 * f,
        id::EULER_ANGLES
        | id::ACCELERATION
        | id::FREE_ACCELERATION
        | id::DELTA_V
        | id::RATE_OF_TURN
        | id::MAGNETIC_FIELD => 3 * f,
        id::TEMPERATURE => f,
        _ => return None,
    })
}

fn decode_item(s: &mut XbusSample, data_id: u16, d: &[u8], offset: usize) -> Result<(), XbusError> {
    let kind = id::kind(data_id);
    let format = NumberFormat::from_id(data_id);
    let Some(expected) = expected_size(kind, format) else {
        s.unknown.push(RawItem {
            data_id,
            data: d.to_vec(),
        });
        return Ok(());
    };
    if d.len() != expected {
        return Err(XbusError::ItemSize {
            offset,
            data_id,
            name: id::describe(data_id),
            size: d.len(),
            expected,
        });
    }
    if matches!(
        kind,
        id::QUATERNION | id::ROTATION_MATRIX | id::EULER_ANGLES
    ) && s.frame.is_none()
    {
        s.frame = CoordinateFrame::from_id(data_id);
    }
    match kind {
        id::PACKET_COUNTER => s.packet_counter = Some(u16::from_be_bytes([d[0], d[1]])),
        id::SAMPLE_TIME_FINE => {
            s.sample_time_fine = Some(u32::from_be_bytes([d[0], d[1], d[2], d[3]]))
        }
        id::SAMPLE_TIME_COARSE => {
            s.sample_time_coarse = Some(u32::from_be_bytes([d[0], d[1], d[2], d[3]]))
        }
        id::STATUS_WORD => s.status_word = Some(u32::from_be_bytes([d[0], d[1], d[2], d[3]])),
        id::STATUS_BYTE => s.status_byte = Some(d[0]),
        id::UTC_TIME => {
            s.utc_time = Some(UtcTime {
                ns: u32::from_be_bytes([d[0], d[1], d[2], d[3]]),
                year: u16::from_be_bytes([d[4], d[5]]),
                month: d[6],
                day: d[7],
                hour: d[8],
                minute: d[9],
                second: d[10],
                flags: d[11],
            })
        }
        id::QUATERNION => s.quaternion = Some(values(d, format)),
        id::DELTA_Q => s.delta_q = Some(values(d, format)),
        id::ROTATION_MATRIX => s.rotation_matrix = Some(values(d, format)),
        id::EULER_ANGLES => s.euler = Some(values(d, format)),
        id::ACCELERATION => s.acceleration = Some(values(d, format)),
        id::FREE_ACCELERATION => s.free_acceleration = Some(values(d, format)),
        id::DELTA_V => s.delta_v = Some(values(d, format)),
        id::RATE_OF_TURN => s.rate_of_turn = Some(values(d, format)),
        id::MAGNETIC_FIELD => s.magnetic_field = Some(values(d, format)),
        id::TEMPERATURE => s.temperature = Some(read_value(d, format)),
        _ => unreachable!("expected_size covers the decoded types"),
    }
    Ok(())
}

/// Appends one item with raw data.
pub fn push_item(out: &mut Vec<u8>, data_id: u16, data: &[u8]) -> Result<(), XbusError> {
    let size = u8::try_from(data.len()).map_err(|_| XbusError::ItemTooLong {
        data_id,
        size: data.len(),
    })?;
    out.extend_from_slice(&data_id.to_be_bytes());
    out.push(size);
    out.extend_from_slice(data);
    Ok(())
}

/// Appends one item of real values in the number format of `data_id`.
pub fn push_values(out: &mut Vec<u8>, data_id: u16, vals: &[f64]) -> Result<(), XbusError> {
    let format = NumberFormat::from_id(data_id);
    let size = vals.len() * format.size();
    if size > 255 {
        return Err(XbusError::ItemTooLong { data_id, size });
    }
    out.extend_from_slice(&data_id.to_be_bytes());
    out.push(size as u8);
    for &v in vals {
        write_value(out, format, v);
    }
    Ok(())
}

/// Appends the MTData2 payload of `s`: every present field as one item, real
/// values in `format`, orientations in `s.frame` (ENU if unset), then the raw
/// items. Counters and times come first, as an MTi sends them.
pub fn encode_mtdata2(
    s: &XbusSample,
    format: NumberFormat,
    out: &mut Vec<u8>,
) -> Result<(), XbusError> {
    let frame = s.frame.unwrap_or_default();
    let real = |kind| id::make(kind, format, frame);
    if let Some(v) = s.packet_counter {
        push_item(out, id::PACKET_COUNTER, &v.to_be_bytes())?;
    }
    if let Some(v) = s.sample_time_fine {
        push_item(out, id::SAMPLE_TIME_FINE, &v.to_be_bytes())?;
    }
    if let Some(v) = s.sample_time_coarse {
        push_item(out, id::SAMPLE_TIME_COARSE, &v.to_be_bytes())?;
    }
    if let Some(u) = s.utc_time {
        let mut d = [0u8; 12];
        d[..4].copy_from_slice(&u.ns.to_be_bytes());
        d[4..6].copy_from_slice(&u.year.to_be_bytes());
        d[6..].copy_from_slice(&[u.month, u.day, u.hour, u.minute, u.second, u.flags]);
        push_item(out, id::UTC_TIME, &d)?;
    }
    if let Some(v) = s.status_byte {
        push_item(out, id::STATUS_BYTE, &[v])?;
    }
    if let Some(v) = s.status_word {
        push_item(out, id::STATUS_WORD, &v.to_be_bytes())?;
    }
    if let Some(v) = s.quaternion {
        push_values(out, real(id::QUATERNION), &v)?;
    }
    if let Some(v) = s.euler {
        push_values(out, real(id::EULER_ANGLES), &v)?;
    }
    if let Some(v) = s.rotation_matrix {
        push_values(out, real(id::ROTATION_MATRIX), &v)?;
    }
    if let Some(v) = s.acceleration {
        push_values(out, real(id::ACCELERATION), &v)?;
    }
    if let Some(v) = s.free_acceleration {
        push_values(out, real(id::FREE_ACCELERATION), &v)?;
    }
    if let Some(v) = s.delta_v {
        push_values(out, real(id::DELTA_V), &v)?;
    }
    if let Some(v) = s.rate_of_turn {
        push_values(out, real(id::RATE_OF_TURN), &v)?;
    }
    if let Some(v) = s.magnetic_field {
        push_values(out, real(id::MAGNETIC_FIELD), &v)?;
    }
    if let Some(v) = s.delta_q {
        push_values(out, real(id::DELTA_Q), &v)?;
    }
    if let Some(v) = s.temperature {
        push_values(out, real(id::TEMPERATURE), &[v])?;
    }
    for item in &s.unknown {
        push_item(out, item.data_id, &item.data)?;
    }
    Ok(())
}

#[cfg(feature = "serde")]
impl XbusSample {
    fn serialize_items<M: serde::ser::SerializeMap>(&self, m: &mut M) -> Result<(), M::Error> {
        fn put<M: serde::ser::SerializeMap, T: serde::Serialize>(
            m: &mut M,
            key: &str,
            value: &Option<T>,
        ) -> Result<(), M::Error> {
            match value {
                Some(v) => m.serialize_entry(key, v),
                None => Ok(()),
            }
        }
        put(m, "packet_counter", &self.packet_counter)?;
        put(m, "sample_time_fine", &self.sample_time_fine)?;
        put(m, "sample_time_coarse", &self.sample_time_coarse)?;
        put(m, "utc_time", &self.utc_time)?;
        put(m, "status_byte", &self.status_byte)?;
        put(m, "status_word", &self.status_word)?;
        put(m, "quaternion", &self.quaternion)?;
        put(m, "euler", &self.euler)?;
        put(m, "rotation_matrix", &self.rotation_matrix)?;
        put(m, "acceleration", &self.acceleration)?;
        put(m, "free_acceleration", &self.free_acceleration)?;
        put(m, "delta_v", &self.delta_v)?;
        put(m, "rate_of_turn", &self.rate_of_turn)?;
        put(m, "magnetic_field", &self.magnetic_field)?;
        put(m, "delta_q", &self.delta_q)?;
        put(m, "temperature", &self.temperature)
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for XbusSample {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(None)?;
        self.serialize_items(&mut m)?;
        m.end()
    }
}

/// A received sample: its items, then `host_time_s` (the host's monotonic
/// receive time, seconds).
#[cfg(feature = "serde")]
impl serde::Serialize for crate::Stamped<XbusSample> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let mut m = s.serialize_map(None)?;
        self.sample.serialize_items(&mut m)?;
        m.serialize_entry("host_time_s", &self.stamp.host_time_s)?;
        m.end()
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;
    use crate::{Stamp, Stamped};

    fn sample() -> XbusSample {
        XbusSample {
            packet_counter: Some(7),
            sample_time_fine: Some(123_456),
            utc_time: Some(UtcTime {
                ns: 5_000,
                year: 2019,
                month: 3,
                day: 14,
                hour: 9,
                minute: 26,
                second: 53,
                flags: 7,
            }),
            quaternion: Some([1.0, 0.0, -0.5, 0.25]),
            acceleration: Some([0.1, -9.81, 0.0]),
            temperature: Some(21.5),
            frame: Some(CoordinateFrame::default()),
            unknown: vec![RawItem {
                data_id: 0x7010,
                data: vec![1, 2],
            }],
            ..XbusSample::default()
        }
    }

    #[test]
    fn a_sample_serialises_the_items_it_has_in_field_order() {
        assert_eq!(
            serde_json::to_string(&sample()).unwrap(),
            concat!(
                r#"{"packet_counter":7,"sample_time_fine":123456,"#,
                r#""utc_time":{"ns":5000,"year":2019,"month":3,"day":14,"hour":9,"minute":26,"second":53,"flags":7},"#,
                r#""quaternion":[1.0,0.0,-0.5,0.25],"acceleration":[0.1,-9.81,0.0],"temperature":21.5}"#
            )
        );
        assert_eq!(serde_json::to_string(&XbusSample::default()).unwrap(), "{}");
    }

    #[test]
    fn a_received_sample_ends_with_its_host_time() {
        let stamped = Stamped {
            stamp: Stamp {
                device_time_s: Some(12.3456),
                host_time_s: 0.5,
                utc_ns: 1,
            },
            sample: XbusSample {
                packet_counter: Some(65535),
                rate_of_turn: Some([0.5, 0.0, -1.0]),
                ..XbusSample::default()
            },
        };
        assert_eq!(
            serde_json::to_value(&stamped).unwrap(),
            serde_json::json!({"packet_counter": 65535, "rate_of_turn": [0.5, 0.0, -1.0], "host_time_s": 0.5})
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn one(format: NumberFormat, v: f64) -> Vec<u8> {
        let mut out = Vec::new();
        write_value(&mut out, format, v);
        out
    }

    #[test]
    fn float_formats_are_big_endian_ieee() {
        assert_eq!(one(NumberFormat::Float32, 1.0), [0x3F, 0x80, 0, 0]);
        assert_eq!(
            one(NumberFormat::Float64, -2.0),
            [0xC0, 0, 0, 0, 0, 0, 0, 0]
        );
        assert_eq!(
            decode_value(&[0x41, 0x1C, 0xCC, 0xCD], NumberFormat::Float32),
            Some(f64::from(9.8f32))
        );
        assert_eq!(
            decode_value(&[0x41, 0x1C, 0xCC], NumberFormat::Float32),
            None
        );
    }

    #[test]
    fn fixed_1220_is_a_signed_32_bit_count_of_2_pow_minus_20() {
        let f = NumberFormat::Fixed1220;
        assert_eq!(one(f, 1.0), [0x00, 0x10, 0x00, 0x00]);
        assert_eq!(one(f, -1.0), [0xFF, 0xF0, 0x00, 0x00]);
        assert_eq!(one(f, 0.5), [0x00, 0x08, 0x00, 0x00]);
        assert_eq!(decode_value(&[0xFF, 0xF8, 0x00, 0x00], f), Some(-0.5));
        assert_eq!(
            decode_value(&[0x7F, 0xFF, 0xFF, 0xFF], f),
            Some(2048.0 - 1.0 / 1048576.0)
        );
        assert_eq!(decode_value(&[0x80, 0x00, 0x00, 0x00], f), Some(-2048.0));
        assert_eq!(
            decode_value(&[0xFF, 0xFF, 0xFF, 0xFF], f),
            Some(-1.0 / 1048576.0)
        );
    }

    #[test]
    fn fixed_1632_is_fraction_then_signed_integer() {
        let f = NumberFormat::Fixed1632;
        assert_eq!(one(f, 1.0), [0, 0, 0, 0, 0x00, 0x01]);
        assert_eq!(one(f, 1.5), [0x80, 0, 0, 0, 0x00, 0x01]);
        // -1.5 = -2 + 0.5: the fraction stays positive.
        assert_eq!(one(f, -1.5), [0x80, 0, 0, 0, 0xFF, 0xFE]);
        assert_eq!(one(f, -0.25), [0xC0, 0, 0, 0, 0xFF, 0xFF]);
        assert_eq!(decode_value(&[0x80, 0, 0, 0, 0xFF, 0xFE], f), Some(-1.5));
        assert_eq!(decode_value(&[0, 0, 0, 0, 0x80, 0x00], f), Some(-32768.0));
        assert_eq!(
            decode_value(&[0xFF, 0xFF, 0xFF, 0xFF, 0xFF, 0xFF], f),
            Some(-1.0 / 4294967296.0)
        );
        assert_eq!(decode_value(&[0x40, 0, 0, 0, 0x01, 0x00], f), Some(256.25));
    }

    #[test]
    fn items_decode_by_type_and_unknown_ones_are_kept() {
        let mut p = Vec::new();
        push_item(&mut p, id::PACKET_COUNTER, &[0x12, 0x34]).unwrap();
        push_values(&mut p, 0x2015, &[1.0, 0.0, -0.5, 0.25]).unwrap(); // NED, 12.20
        push_values(&mut p, 0x4023, &[0.0, 0.0, 9.81]).unwrap();
        push_item(&mut p, 0x5042, &[1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12]).unwrap();
        let s = decode_mtdata2(&p).unwrap();
        assert_eq!(s.packet_counter, Some(0x1234));
        assert_eq!(s.quaternion, Some([1.0, 0.0, -0.5, 0.25]));
        assert_eq!(s.frame, Some(CoordinateFrame::Ned));
        assert_eq!(s.acceleration, Some([0.0, 0.0, 9.81]));
        assert_eq!(
            s.unknown,
            vec![RawItem {
                data_id: 0x5042,
                data: (1..=12).collect()
            }]
        );
    }

    #[test]
    fn malformed_items_name_their_offset() {
        let mut p = vec![0x10, 0x20, 0x02, 0, 1];
        p.extend([0x40, 0x20, 0x08, 0, 0, 0, 0, 0, 0, 0, 0]);
        assert!(matches!(
            decode_mtdata2(&p),
            Err(XbusError::ItemSize {
                offset: 5,
                data_id: 0x4020,
                size: 8,
                expected: 12,
                ..
            })
        ));
        assert!(matches!(
            decode_mtdata2(&[0x10, 0x20, 0x05, 1]),
            Err(XbusError::ItemTruncated {
                offset: 0,
                size: 5,
                left: 1,
                ..
            })
        ));
        assert!(matches!(
            decode_mtdata2(&[0x10, 0x20, 0x02, 0, 1, 0x10]),
            Err(XbusError::ItemHeaderTruncated { offset: 5, left: 1 })
        ));
        assert_eq!(decode_mtdata2(&[]).unwrap(), XbusSample::default());
    }

    #[test]
    fn every_field_round_trips_in_every_format() {
        let s = XbusSample {
            packet_counter: Some(65535),
            sample_time_fine: Some(u32::MAX),
            sample_time_coarse: Some(12),
            utc_time: Some(UtcTime {
                ns: 5,
                year: 2024,
                month: 2,
                day: 29,
                hour: 23,
                minute: 59,
                second: 60,
                flags: 7,
            }),
            status_byte: Some(3),
            status_word: Some(0x8000_0001),
            quaternion: Some([0.5, -0.5, 0.5, -0.5]),
            euler: Some([10.25, -45.5, 179.75]),
            rotation_matrix: Some([1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0]),
            acceleration: Some([0.125, -0.25, 9.8125]),
            free_acceleration: Some([0.0, 0.0, -0.5]),
            delta_v: Some([0.001953125, 0.0, 0.0]),
            rate_of_turn: Some([1.5, -3.0, 0.0]),
            magnetic_field: Some([0.5, 0.25, -1.0]),
            delta_q: Some([1.0, 0.0, 0.0, 0.0]),
            temperature: Some(36.5),
            frame: Some(CoordinateFrame::Nwu),
            unknown: vec![RawItem {
                data_id: 0x7010,
                data: vec![9; 76],
            }],
        };
        for format in NumberFormat::ALL {
            let mut p = Vec::new();
            encode_mtdata2(&s, format, &mut p).unwrap();
            // Every value above is exact in every format.
            assert_eq!(decode_mtdata2(&p).unwrap(), s, "{format}");
        }
    }
}

#[cfg(test)]
mod display_tests {
    use super::*;
    use crate::{Stamp, Stamped};

    #[test]
    fn a_sample_s_line_shows_what_it_has_and_a_dash_for_the_rest() {
        let mut x = Stamped {
            stamp: Stamp {
                device_time_s: Some(0.07),
                host_time_s: 1.25,
                utc_ns: 0,
            },
            sample: XbusSample {
                packet_counter: Some(7),
                quaternion: Some([1.0, 0.0, 0.0, 0.0]),
                acceleration: Some([-0.0001, 0.0022, 9.8106]),
                ..XbusSample::default()
            },
        };
        assert_eq!(
            x.to_string(),
            "#7 host 1.250 s device 0.0700 s q [1.0000, 0.0000, 0.0000, 0.0000] \
             acc [-0.000, 0.002, 9.811] m/s² gyr - rad/s"
        );
        x.sample = XbusSample {
            rate_of_turn: Some([0.5, -1.0, 0.0]),
            ..XbusSample::default()
        };
        x.stamp.device_time_s = None;
        assert_eq!(
            x.to_string(),
            "#- host 1.250 s device - q - acc - m/s² gyr [0.500, -1.000, 0.000] rad/s"
        );
    }
}
