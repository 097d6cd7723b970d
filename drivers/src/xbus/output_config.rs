//! The SetOutputConfiguration payload (N × (u16 data ID, u16 rate)) and its
//! text form, one `Name:\n  rate` block per setting, blocks joined by a newline
//! with none after the last (the form of einride/xsens-go's `outputconfig.golden`).

use super::XbusError;
use super::data_id::{self, CoordinateFrame, NumberFormat, describe};

/// A rate meaning "every sample" (0 means the same to a device).
pub const MAX_RATE: u16 = 0xFFFF;

/// One requested output: a data ID at a rate in Hz.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub struct OutputSetting {
    pub data_id: u16,
    /// Hz; [`MAX_RATE`] (or 0) for every sample.
    pub rate_hz: u16,
}

impl OutputSetting {
    pub const fn new(data_id: u16, rate_hz: u16) -> OutputSetting {
        OutputSetting { data_id, rate_hz }
    }

    pub const fn is_max_rate(&self) -> bool {
        self.rate_hz == MAX_RATE || self.rate_hz == 0
    }
}

/// What a recording asks of a tracker: PacketCounter and SampleTimeFine with
/// every sample (loss counting and the device clock), and orientation,
/// specific force and angular rate at `rate_hz`, in `format`, ENU.
pub fn recording_outputs(format: NumberFormat, rate_hz: u16) -> Vec<OutputSetting> {
    let real = |k| data_id::make(k, format, CoordinateFrame::Enu);
    vec![
        OutputSetting::new(data_id::PACKET_COUNTER, MAX_RATE),
        OutputSetting::new(data_id::SAMPLE_TIME_FINE, MAX_RATE),
        OutputSetting::new(real(data_id::QUATERNION), rate_hz),
        OutputSetting::new(real(data_id::ACCELERATION), rate_hz),
        OutputSetting::new(real(data_id::RATE_OF_TURN), rate_hz),
    ]
}

/// Appends the payload of the settings.
pub fn encode_output_config(settings: &[OutputSetting], out: &mut Vec<u8>) {
    for s in settings {
        out.extend_from_slice(&s.data_id.to_be_bytes());
        out.extend_from_slice(&s.rate_hz.to_be_bytes());
    }
}

/// Decodes a payload; a length that is not a multiple of 4 is an error.
pub fn decode_output_config(payload: &[u8]) -> Result<Vec<OutputSetting>, XbusError> {
    if !payload.len().is_multiple_of(4) {
        return Err(XbusError::OutputConfigLength {
            len: payload.len(),
            offset: payload.len() / 4 * 4,
        });
    }
    Ok(payload
        .chunks_exact(4)
        .map(|c| OutputSetting {
            data_id: u16::from_be_bytes([c[0], c[1]]),
            rate_hz: u16::from_be_bytes([c[2], c[3]]),
        })
        .collect())
}

/// The text form: `PacketCounter:\n  Max\nAcceleration(Float32):\n  100 Hz`.
pub fn format_output_config(settings: &[OutputSetting]) -> String {
    let mut s = String::new();
    for (i, o) in settings.iter().enumerate() {
        if i > 0 {
            s.push('\n');
        }
        s.push_str(&describe(o.data_id));
        s.push_str(":\n  ");
        if o.is_max_rate() {
            s.push_str("Max");
        } else {
            s.push_str(&format!("{} Hz", o.rate_hz));
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn payload_round_trips_and_formats() {
        let settings = [
            OutputSetting::new(0x1020, MAX_RATE),
            OutputSetting::new(0x4021, 100),
        ];
        let mut p = Vec::new();
        encode_output_config(&settings, &mut p);
        assert_eq!(p, [0x10, 0x20, 0xFF, 0xFF, 0x40, 0x21, 0x00, 0x64]);
        assert_eq!(decode_output_config(&p).unwrap(), settings);
        assert_eq!(
            format_output_config(&settings),
            "PacketCounter:\n  Max\nAcceleration(FP1220):\n  100 Hz"
        );
        assert!(matches!(
            decode_output_config(&p[..7]),
            Err(XbusError::OutputConfigLength { len: 7, offset: 4 })
        ));
    }
}
