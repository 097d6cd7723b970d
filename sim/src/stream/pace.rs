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
