//! When a live sample arrived: the device's own time, the host's monotonic
//! receive time and UTC.

use std::time::{Instant, SystemTime, UNIX_EPOCH};

/// The three clocks of one received sample.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Stamp {
    /// The device's own clock in seconds (MVN time code, Xbus SampleTimeFine,
    /// OpenGo time, BLE device time); `None` where the message carries none.
    pub device_time_s: Option<f64>,
    /// Host monotonic receive time, seconds since the receiver's clock started.
    pub host_time_s: f64,
    /// Host wall-clock receive time, nanoseconds since the Unix epoch (UTC).
    pub utc_ns: i64,
}

/// A decoded sample with its stamp.
#[derive(Clone, Debug, PartialEq)]
pub struct Stamped<T> {
    pub stamp: Stamp,
    pub sample: T,
}

/// The host side of a stamp: a monotonic origin, read at each arrival.
#[derive(Clone, Copy, Debug)]
pub struct HostClock {
    origin: Instant,
}

impl Default for HostClock {
    fn default() -> Self {
        HostClock::new()
    }
}

impl HostClock {
    pub fn new() -> HostClock {
        HostClock {
            origin: Instant::now(),
        }
    }

    /// Starts at a given instant, so that several receivers share one timeline.
    pub fn starting_at(origin: Instant) -> HostClock {
        HostClock { origin }
    }

    /// The host part of a stamp taken now.
    pub fn stamp(&self, device_time_s: Option<f64>) -> Stamp {
        Stamp {
            device_time_s,
            host_time_s: self.origin.elapsed().as_secs_f64(),
            utc_ns: utc_now_ns(),
        }
    }
}

/// UTC now in nanoseconds since the Unix epoch (0 if the clock is before it).
pub fn utc_now_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map(|d| d.as_nanos() as i64)
        .unwrap_or(0)
}
