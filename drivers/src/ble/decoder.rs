//! Notification decoders: our profile's, and the trait a vendor profile would
//! implement so that the driver stays the same when one becomes available.

use crate::insole::InsoleSample;

use super::profile::{FrameError, InsoleFrame, TICK_S};

/// One decoded notification.
#[derive(Clone, Debug, PartialEq)]
pub struct DecodedFrame {
    /// The device's sample counter, below [`InsoleDecoder::sequence_modulus`].
    pub sequence: u64,
    /// Device time in seconds, unwrapped by the decoder; `None` if the profile
    /// carries none (the sample's `device_time_s` is then the decoder's best guess).
    pub device_time_s: Option<f64>,
    pub sample: InsoleSample,
}

/// Turns a notification's bytes into a sample. Stateful (`&mut self`) so that
/// it can unwrap a device clock; must never panic, whatever the bytes.
pub trait InsoleDecoder: Send {
    fn decode(&mut self, bytes: &[u8]) -> Result<DecodedFrame, FrameError>;
    /// Where the sequence number wraps (256 for a one-byte counter).
    fn sequence_modulus(&self) -> u64;
}

/// Decoder of the underfoot profile ([`super::profile`]): unwraps the 32-bit
/// tick clock to the value nearest the newest time seen, so that a late frame
/// across a wrap lands on the right side of it.
#[derive(Clone, Debug, Default)]
pub struct UnderfootDecoder {
    /// Newest unwrapped device time, ticks.
    newest_ticks: Option<i64>,
}

const WRAP_TICKS: i64 = 1 << 32;

impl UnderfootDecoder {
    pub fn new() -> UnderfootDecoder {
        UnderfootDecoder::default()
    }

    fn unwrap_ticks(&mut self, ticks: u32) -> i64 {
        let raw = i64::from(ticks);
        let unwrapped = match self.newest_ticks {
            None => raw,
            Some(newest) => {
                let base = newest - newest.rem_euclid(WRAP_TICKS);
                [base - WRAP_TICKS, base, base + WRAP_TICKS]
                    .map(|b| b + raw)
                    .into_iter()
                    .min_by_key(|t| (t - newest).abs())
                    .unwrap_or(raw)
            }
        };
        if self.newest_ticks.is_none_or(|n| unwrapped > n) {
            self.newest_ticks = Some(unwrapped);
        }
        unwrapped
    }
}

impl InsoleDecoder for UnderfootDecoder {
    fn decode(&mut self, bytes: &[u8]) -> Result<DecodedFrame, FrameError> {
        let frame = InsoleFrame::decode(bytes)?;
        let t = self.unwrap_ticks(frame.device_ticks) as f64 * TICK_S;
        Ok(DecodedFrame {
            sequence: u64::from(frame.sequence),
            device_time_s: Some(t),
            sample: frame.to_sample(t),
        })
    }

    fn sequence_modulus(&self) -> u64 {
        1 << 32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_tick_clock_unwraps_forwards_and_for_late_frames() {
        let mut d = UnderfootDecoder::new();
        let max = u32::MAX;
        assert_eq!(d.unwrap_ticks(max - 100), i64::from(max - 100));
        assert_eq!(d.unwrap_ticks(50), WRAP_TICKS + 50);
        // A late frame from before the wrap stays before it.
        assert_eq!(d.unwrap_ticks(max - 50), i64::from(max - 50));
        assert_eq!(d.unwrap_ticks(150), WRAP_TICKS + 150);
    }
}
