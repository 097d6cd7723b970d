//! Real-time pacing of an emitter: sample k goes out at start + t_k / speed.

use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug)]
pub struct Pacer {
    start: Instant,
    speed: f64,
}

impl Pacer {
    /// `speed` 1 plays in real time, 10 ten times faster; 0 or infinity as
    /// fast as possible.
    pub fn new(speed: f64) -> Pacer {
        Pacer {
            start: Instant::now(),
            speed,
        }
    }

    pub fn start(&self) -> Instant {
        self.start
    }

    /// When the sample at take time `t_s` is due.
    pub fn due(&self, t_s: f64) -> Option<Instant> {
        (self.speed.is_finite() && self.speed > 0.0)
            .then(|| self.start + Duration::from_secs_f64((t_s / self.speed).max(0.0)))
    }

    /// Sleeps until the sample at take time `t_s` is due.
    pub fn wait(&self, t_s: f64) {
        if let Some(due) = self.due(t_s) {
            let now = Instant::now();
            if due > now {
                std::thread::sleep(due - now);
            }
        }
    }
}

/// One sample as an emitter sent it: which sample, from which sender (and
/// character), and when, in seconds since the log's origin on the host's
/// monotonic clock, read just before the datagram was written to its socket.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sent {
    /// The sample: an MVN frame's sample counter, an OpenGo row.
    pub sample: u64,
    /// The sender (times the characters per sender, plus the character).
    pub sender: usize,
    pub at_s: f64,
}

/// Where an emitter records when it sent each sample, on the same monotonic
/// clock as a receiver built with `HostClock::starting_at(origin)`: the
/// receiver's `host_time_s` minus `at_s` is the datagram's latency.
#[derive(Clone, Debug)]
pub struct SendLog {
    origin: Instant,
    sent: std::sync::Arc<std::sync::Mutex<Vec<Sent>>>,
}

impl SendLog {
    pub fn new(origin: Instant) -> SendLog {
        SendLog {
            origin,
            sent: Default::default(),
        }
    }

    pub fn origin(&self) -> Instant {
        self.origin
    }

    /// Seconds since the origin, now.
    pub fn now_s(&self) -> f64 {
        Instant::now()
            .saturating_duration_since(self.origin)
            .as_secs_f64()
    }

    /// Adds an emitter's records (kept apart while it runs, so that sending
    /// takes no lock).
    pub fn extend(&self, sent: Vec<Sent>) {
        self.sent
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .extend(sent);
    }

    /// Every record so far, in the order they were added.
    pub fn take(&self) -> Vec<Sent> {
        std::mem::take(&mut *self.sent.lock().unwrap_or_else(|e| e.into_inner()))
    }
}
