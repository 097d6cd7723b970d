//! MTData2 data identifiers. An ID is a type (group in bits 11–15, type in bits
//! 4–7) plus, for real-valued types, a number format (bits 0–1) and, for
//! orientations and velocities, a coordinate frame (bits 2–3). 0x4020 and
//! 0x4021 are both Acceleration, in float32 and fixed 12.20.

use std::fmt;
use std::str::FromStr;

pub const TEMPERATURE: u16 = 0x0810;
pub const UTC_TIME: u16 = 0x1010;
pub const PACKET_COUNTER: u16 = 0x1020;
pub const ITOW: u16 = 0x1030;
pub const GNSS_AGE: u16 = 0x1040;
pub const PRESSURE_AGE: u16 = 0x1050;
pub const SAMPLE_TIME_FINE: u16 = 0x1060;
pub const SAMPLE_TIME_COARSE: u16 = 0x1070;
pub const QUATERNION: u16 = 0x2010;
pub const ROTATION_MATRIX: u16 = 0x2020;
pub const EULER_ANGLES: u16 = 0x2030;
pub const BARO_PRESSURE: u16 = 0x3010;
pub const DELTA_V: u16 = 0x4010;
pub const ACCELERATION: u16 = 0x4020;
pub const FREE_ACCELERATION: u16 = 0x4030;
pub const ACCELERATION_HR: u16 = 0x4040;
pub const ALTITUDE_ELLIPSOID: u16 = 0x5020;
pub const POSITION_ECEF: u16 = 0x5030;
pub const LAT_LON: u16 = 0x5040;
pub const GNSS_PVT_DATA: u16 = 0x7010;
pub const GNSS_SAT_INFO: u16 = 0x7020;
pub const RATE_OF_TURN: u16 = 0x8020;
pub const DELTA_Q: u16 = 0x8030;
pub const RATE_OF_TURN_HR: u16 = 0x8040;
pub const MAGNETIC_FIELD: u16 = 0xC020;
pub const VELOCITY_XYZ: u16 = 0xD010;
pub const STATUS_BYTE: u16 = 0xE010;
pub const STATUS_WORD: u16 = 0xE020;

/// The type part of an ID: format and frame bits cleared.
pub const fn kind(id: u16) -> u16 {
    id & 0xFFF0
}

/// How a real value is written.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum NumberFormat {
    /// IEEE 754 single, 4 bytes.
    #[default]
    Float32,
    /// Signed fixed point with 20 fraction bits, 4 bytes.
    Fixed1220,
    /// Signed fixed point with 32 fraction bits, 6 bytes: the 32-bit fraction,
    /// then the signed 16-bit integer part.
    Fixed1632,
    /// IEEE 754 double, 8 bytes.
    Float64,
}

impl NumberFormat {
    pub const ALL: [NumberFormat; 4] = [
        NumberFormat::Float32,
        NumberFormat::Fixed1220,
        NumberFormat::Fixed1632,
        NumberFormat::Float64,
    ];

    pub const fn from_id(id: u16) -> NumberFormat {
        match id & 0x3 {
            0 => NumberFormat::Float32,
            1 => NumberFormat::Fixed1220,
            2 => NumberFormat::Fixed1632,
            _ => NumberFormat::Float64,
        }
    }

    pub const fn bits(self) -> u16 {
        match self {
            NumberFormat::Float32 => 0,
            NumberFormat::Fixed1220 => 1,
            NumberFormat::Fixed1632 => 2,
            NumberFormat::Float64 => 3,
        }
    }

    /// Bytes per value.
    pub const fn size(self) -> usize {
        match self {
            NumberFormat::Float32 | NumberFormat::Fixed1220 => 4,
            NumberFormat::Fixed1632 => 6,
            NumberFormat::Float64 => 8,
        }
    }

    /// The name in the output-configuration text (`Float32`, `FP1220`, ...).
    pub const fn name(self) -> &'static str {
        match self {
            NumberFormat::Float32 => "Float32",
            NumberFormat::Fixed1220 => "FP1220",
            NumberFormat::Fixed1632 => "FP1632",
            NumberFormat::Float64 => "Float64",
        }
    }

    /// The command line's name.
    pub const fn cli_name(self) -> &'static str {
        match self {
            NumberFormat::Float32 => "float32",
            NumberFormat::Fixed1220 => "fixed1220",
            NumberFormat::Fixed1632 => "fixed1632",
            NumberFormat::Float64 => "float64",
        }
    }
}

impl fmt::Display for NumberFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.cli_name())
    }
}

impl FromStr for NumberFormat {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        NumberFormat::ALL
            .into_iter()
            .find(|f| f.cli_name().eq_ignore_ascii_case(s) || f.name().eq_ignore_ascii_case(s))
            .ok_or_else(|| {
                format!(
                    "unknown number format `{s}`: expected float32, fixed1220, fixed1632 or float64"
                )
            })
    }
}

/// The reference frame of orientations and velocities.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash)]
pub enum CoordinateFrame {
    /// East-North-Up (the default).
    #[default]
    Enu,
    /// North-East-Down.
    Ned,
    /// North-West-Up.
    Nwu,
}

impl CoordinateFrame {
    /// `None` for the reserved value (bits 2–3 both set).
    pub const fn from_id(id: u16) -> Option<CoordinateFrame> {
        match id & 0xC {
            0x0 => Some(CoordinateFrame::Enu),
            0x4 => Some(CoordinateFrame::Ned),
            0x8 => Some(CoordinateFrame::Nwu),
            _ => None,
        }
    }

    pub const fn bits(self) -> u16 {
        match self {
            CoordinateFrame::Enu => 0x0,
            CoordinateFrame::Ned => 0x4,
            CoordinateFrame::Nwu => 0x8,
        }
    }

    pub const fn name(self) -> &'static str {
        match self {
            CoordinateFrame::Enu => "EastNorthUp",
            CoordinateFrame::Ned => "NorthEastDown",
            CoordinateFrame::Nwu => "NorthWestUp",
        }
    }
}

/// The name of a data type (`kind(id)`), `None` where this module does not know it.
pub fn type_name(kind: u16) -> Option<&'static str> {
    Some(match kind {
        TEMPERATURE => "Temperature",
        UTC_TIME => "UTCTime",
        PACKET_COUNTER => "PacketCounter",
        ITOW => "ITOW",
        GNSS_AGE => "GPSAge",
        PRESSURE_AGE => "PressureAge",
        SAMPLE_TIME_FINE => "SampleTimeFine",
        SAMPLE_TIME_COARSE => "SampleTimeCoarse",
        QUATERNION => "Quaternion",
        ROTATION_MATRIX => "RotationMatrix",
        EULER_ANGLES => "EulerAngles",
        BARO_PRESSURE => "BaroPressure",
        DELTA_V => "DeltaV",
        ACCELERATION => "Acceleration",
        FREE_ACCELERATION => "FreeAcceleration",
        ACCELERATION_HR => "AccelerationHR",
        ALTITUDE_ELLIPSOID => "AltitudeEllipsoid",
        POSITION_ECEF => "PositionECEF",
        LAT_LON => "LatLon",
        GNSS_PVT_DATA => "GNSSPVTData",
        GNSS_SAT_INFO => "GNSSSatInfo",
        RATE_OF_TURN => "RateOfTurn",
        DELTA_Q => "DeltaQ",
        RATE_OF_TURN_HR => "RateOfTurnHR",
        MAGNETIC_FIELD => "MagneticField",
        VELOCITY_XYZ => "VelocityXYZ",
        STATUS_BYTE => "StatusByte",
        STATUS_WORD => "StatusWord",
        _ => return None,
    })
}

/// Whether the format bits of this type mean a number format.
pub fn has_format(kind: u16) -> bool {
    matches!(
        kind,
        TEMPERATURE
            | QUATERNION
            | ROTATION_MATRIX
            | EULER_ANGLES
            | DELTA_V
            | ACCELERATION
            | FREE_ACCELERATION
            | ACCELERATION_HR
            | ALTITUDE_ELLIPSOID
            | POSITION_ECEF
            | LAT_LON
            | DELTA_Q
            | RATE_OF_TURN
            | RATE_OF_TURN_HR
            | VELOCITY_XYZ
            | MAGNETIC_FIELD
    )
}

/// Whether the frame bits of this type mean a coordinate frame.
pub fn has_frame(kind: u16) -> bool {
    matches!(
        kind,
        QUATERNION | ROTATION_MATRIX | EULER_ANGLES | VELOCITY_XYZ
    )
}

/// An ID from a type, a format and a frame (each dropped where the type has none).
pub fn make(kind: u16, format: NumberFormat, frame: CoordinateFrame) -> u16 {
    let k = self::kind(kind);
    let mut id = k;
    if has_format(k) {
        id |= format.bits();
    }
    if has_frame(k) {
        id |= frame.bits();
    }
    id
}

/// The text form of an ID, as the output-configuration text writes it:
/// `PacketCounter`, `Acceleration(Float32)`, `EulerAngles(EastNorthUp,FP1220)`;
/// an unknown type is `Unknown(0x1234)`.
pub fn describe(id: u16) -> String {
    let k = kind(id);
    let Some(name) = type_name(k) else {
        return format!("Unknown(0x{id:04x})");
    };
    let format = NumberFormat::from_id(id).name();
    match (has_frame(k), has_format(k)) {
        (true, _) => match CoordinateFrame::from_id(id) {
            Some(frame) => format!("{name}({},{format})", frame.name()),
            None => format!("{name}(Reserved,{format})"),
        },
        (false, true) => format!("{name}({format})"),
        (false, false) => name.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_describe_as_the_golden_text_does() {
        assert_eq!(describe(0x1020), "PacketCounter");
        assert_eq!(describe(0x2030), "EulerAngles(EastNorthUp,Float32)");
        assert_eq!(describe(0x2031), "EulerAngles(EastNorthUp,FP1220)");
        assert_eq!(describe(0x2036), "EulerAngles(NorthEastDown,FP1632)");
        assert_eq!(describe(0x4021), "Acceleration(FP1220)");
        assert_eq!(describe(0xD010), "VelocityXYZ(EastNorthUp,Float32)");
        assert_eq!(describe(0x7010), "GNSSPVTData");
        assert_eq!(describe(0x0123), "Unknown(0x0123)");
        assert_eq!(
            make(ACCELERATION, NumberFormat::Float64, CoordinateFrame::Ned),
            0x4023
        );
        assert_eq!(
            make(QUATERNION, NumberFormat::Fixed1632, CoordinateFrame::Nwu),
            0x201A
        );
        assert_eq!(
            make(PACKET_COUNTER, NumberFormat::Float64, CoordinateFrame::Ned),
            0x1020
        );
        assert_eq!(
            "FIXED1220".parse::<NumberFormat>(),
            Ok(NumberFormat::Fixed1220)
        );
    }
}
