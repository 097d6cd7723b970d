//! One device's health during a take: arrival rate, receive-to-disk latency,
//! stalls and the gaps they leave, clock steps, and its sync jumps.

use std::collections::VecDeque;
use std::time::Duration;

use underfoot_drivers::counters::Counters;

use crate::jumps::{JumpWatch, LiveJump, Signal};
use crate::manifest::{DeviceEntry, Gap};
use crate::status::{DeviceStatus, KeyValue};

/// A step of the device clock against the host's larger than this is a
/// clock jump, s (host delivery jitter on a loaded machine stays far below).
pub const CLOCK_JUMP_S: f64 = 0.25;
/// How long a clock jump stays on the live view, s.
const CLOCK_JUMP_SHOWN_S: f64 = 5.0;

/// Receive-to-disk latencies, ms, in 0.1 ms bins up to 10 s: the take's
/// percentiles without keeping every sample.
#[derive(Clone, Debug)]
pub struct LatencyHistogram {
    bins: Vec<u64>,
    count: u64,
}

const BIN_MS: f64 = 0.1;
const BINS: usize = 100_000;

impl Default for LatencyHistogram {
    fn default() -> Self {
        LatencyHistogram {
            bins: vec![0; BINS + 1],
            count: 0,
        }
    }
}

impl LatencyHistogram {
    pub fn add(&mut self, ms: f64) {
        let b = ((ms.max(0.0) / BIN_MS) as usize).min(BINS);
        self.bins[b] += 1;
        self.count += 1;
    }

    pub fn merge(&mut self, o: &LatencyHistogram) {
        for (a, b) in self.bins.iter_mut().zip(&o.bins) {
            *a += b;
        }
        self.count += o.count;
    }

    pub fn count(&self) -> u64 {
        self.count
    }

    /// The `q` quantile (0..=1), ms, by the workspace's one definition
    /// ([`underfoot_drivers::quantile`]) over the latencies each taken at its
    /// bin's upper edge (so never below the true quantile by more than a bin).
    pub fn quantile(&self, q: f64) -> Option<f64> {
        let n = usize::try_from(self.count).ok()?;
        underfoot_drivers::quantile::ranked_quantile(n, q, |rank| self.at_rank(rank as u64))
    }

    /// The upper edge of the bin that holds the latency of rank `rank`
    /// (0: the least), ms.
    fn at_rank(&self, rank: u64) -> f64 {
        let mut seen = 0;
        for (i, n) in self.bins.iter().enumerate() {
            seen += n;
            if seen > rank {
                return (i + 1) as f64 * BIN_MS;
            }
        }
        self.bins.len() as f64 * BIN_MS
    }
}

/// Something the recorder should tell the operator and the manifest.
#[derive(Clone, Debug, PartialEq)]
pub enum HealthEvent {
    Stalled { device: String, since_s: f64 },
    Resumed { device: String, after_s: f64 },
    ClockJump { device: String, step_s: f64 },
    Jump { device: String, jump: LiveJump },
}

pub struct DeviceHealth {
    pub name: String,
    pub kind: String,
    stall_s: f64,
    last_host_s: Option<f64>,
    arrivals: VecDeque<f64>,
    /// Host receive times of raw records written since the last flush.
    unflushed: Vec<f64>,
    recent_latency: VecDeque<(f64, f64)>,
    pub latency: LatencyHistogram,
    pub counters: Counters,
    pub raw_records: u64,
    pub gaps: Vec<Gap>,
    key: KeyValue,
    offset: Option<f64>,
    clock_jump: Option<(f64, f64)>,
    watch: Option<JumpWatch>,
    pub jumps: Vec<LiveJump>,
}

impl DeviceHealth {
    pub fn new(name: &str, kind: &str, stall: Duration, signal: Option<Signal>) -> DeviceHealth {
        DeviceHealth {
            name: name.to_string(),
            kind: kind.to_string(),
            stall_s: stall.as_secs_f64(),
            last_host_s: None,
            arrivals: VecDeque::new(),
            unflushed: Vec::new(),
            recent_latency: VecDeque::new(),
            latency: LatencyHistogram::default(),
            counters: Counters::default(),
            raw_records: 0,
            gaps: Vec::new(),
            key: KeyValue::None,
            offset: None,
            clock_jump: None,
            watch: signal.map(JumpWatch::new),
            jumps: Vec::new(),
        }
    }

    fn stalled(&self) -> bool {
        self.gaps.last().is_some_and(|g| g.stop_s.is_none())
    }

    /// A raw record was written; returns the end of a stall it ends.
    pub fn on_raw(&mut self, host_s: f64) -> Option<HealthEvent> {
        self.raw_records += 1;
        self.unflushed.push(host_s);
        self.arrivals.push_back(host_s);
        while self.arrivals.front().is_some_and(|&a| host_s - a > 1.0) {
            self.arrivals.pop_front();
        }
        self.last_host_s = Some(self.last_host_s.map_or(host_s, |l| l.max(host_s)));
        if self.stalled() {
            let g = self.gaps.last_mut().expect("a stall has a gap");
            g.stop_s = Some(host_s);
            return Some(HealthEvent::Resumed {
                device: self.name.clone(),
                after_s: host_s - g.start_s,
            });
        }
        None
    }

    /// A decoded sample: key value, clock check, jump detection.
    pub fn on_sample(
        &mut self,
        host_s: f64,
        device_s: Option<f64>,
        key: KeyValue,
        body_signal: Option<f32>,
        counters: Counters,
    ) -> Vec<HealthEvent> {
        let mut out = Vec::new();
        self.counters = counters;
        if key != KeyValue::None {
            self.key = key;
        }
        if let Some(d) = device_s {
            let offset = host_s - d;
            if let Some(prev) = self.offset
                && (offset - prev).abs() > CLOCK_JUMP_S
            {
                self.clock_jump = Some((host_s, prev - offset));
                out.push(HealthEvent::ClockJump {
                    device: self.name.clone(),
                    step_s: prev - offset,
                });
            }
            self.offset = Some(offset);
        }
        if let (Some(w), Some(v)) = (self.watch.as_mut(), body_signal)
            && let Some(j) = w.push(device_s, host_s, v)
        {
            self.jumps.push(j);
            out.push(HealthEvent::Jump {
                device: self.name.clone(),
                jump: j,
            });
        }
        out
    }

    /// Counters from a driver between samples.
    pub fn set_counters(&mut self, c: Counters) {
        self.counters = c;
    }

    /// The file was fsynced at `now_s`: what was written since is on disk.
    pub fn on_flush(&mut self, now_s: f64) {
        for t in self.unflushed.drain(..) {
            let ms = (now_s - t) * 1000.0;
            self.latency.add(ms);
            self.recent_latency.push_back((now_s, ms));
        }
        while self
            .recent_latency
            .front()
            .is_some_and(|&(at, _)| now_s - at > 1.0)
        {
            self.recent_latency.pop_front();
        }
    }

    /// Looks for a stall at `now_s`.
    pub fn check(&mut self, now_s: f64) -> Option<HealthEvent> {
        if self.stalled() {
            return None;
        }
        let since = self.last_host_s.unwrap_or(0.0);
        if now_s - since > self.stall_s {
            self.gaps.push(Gap {
                start_s: since,
                stop_s: None,
            });
            return Some(HealthEvent::Stalled {
                device: self.name.clone(),
                since_s: since,
            });
        }
        None
    }

    /// The gaps, an open one closed at `end_s` (the take's end).
    pub fn close(&mut self, end_s: f64) {
        if let Some(g) = self.gaps.last_mut()
            && g.stop_s.is_none()
        {
            g.stop_s = Some(end_s);
        }
    }

    pub fn status(&self, now_s: f64) -> DeviceStatus {
        let mut recent: Vec<f64> = self.recent_latency.iter().map(|x| x.1).collect();
        recent.sort_by(f64::total_cmp);
        let q = |p: f64| {
            (!recent.is_empty()).then(|| {
                recent[((p * recent.len() as f64).ceil() as usize).clamp(1, recent.len()) - 1]
            })
        };
        let window = self.arrivals.iter().filter(|&&a| now_s - a <= 1.0).count();
        DeviceStatus {
            name: self.name.clone(),
            kind: self.kind.clone(),
            rate_hz: window as f64,
            received: self.counters.received,
            lost: self.counters.lost,
            malformed: self.counters.malformed,
            latency_p50_ms: q(0.5),
            latency_p99_ms: q(0.99),
            key: self.key,
            silent_s: self.last_host_s.map(|l| (now_s - l).max(0.0)),
            stalled: self.stalled(),
            gaps: self.gaps.len(),
            jumps: self.jumps.len(),
            clock_jump_s: self
                .clock_jump
                .filter(|&(at, _)| now_s - at < CLOCK_JUMP_SHOWN_S)
                .map(|(_, s)| s),
        }
    }

    pub fn entry(&self) -> DeviceEntry {
        DeviceEntry {
            name: self.name.clone(),
            kind: self.kind.clone(),
            received: self.counters.received,
            lost: self.counters.lost,
            malformed: self.counters.malformed,
            out_of_order: self.counters.out_of_order,
            duplicated: self.counters.duplicated,
            raw_records: self.raw_records,
            gaps: self.gaps.clone(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_silence_longer_than_the_stall_limit_is_a_gap_closed_by_the_next_sample() {
        let mut h = DeviceHealth::new("insoles", "opengo", Duration::from_millis(500), None);
        for i in 0..100 {
            assert!(h.on_raw(i as f64 * 0.01).is_none());
            assert!(h.check(i as f64 * 0.01).is_none());
        }
        assert!(h.check(1.3).is_none());
        let e = h.check(1.5).unwrap();
        assert_eq!(
            e,
            HealthEvent::Stalled {
                device: "insoles".into(),
                since_s: 0.99
            }
        );
        assert!(h.status(1.6).stalled);
        assert!(h.check(2.0).is_none(), "reported once");
        assert!(matches!(h.on_raw(3.0), Some(HealthEvent::Resumed { .. })));
        assert_eq!(
            h.entry().gaps,
            vec![Gap {
                start_s: 0.99,
                stop_s: Some(3.0)
            }]
        );
        assert!(!h.status(3.0).stalled);
    }

    #[test]
    fn a_device_silent_from_the_start_has_a_gap_from_zero() {
        let mut h = DeviceHealth::new("suit", "mvn", Duration::from_millis(500), None);
        assert!(h.check(0.4).is_none());
        assert!(h.check(0.6).is_some());
        h.close(2.0);
        assert_eq!(h.entry().gaps[0].start_s, 0.0);
        assert_eq!(h.entry().gaps[0].stop_s, Some(2.0));
    }

    #[test]
    fn latency_is_receive_to_fsync() {
        let mut h = DeviceHealth::new("suit", "mvn", Duration::from_millis(500), None);
        h.on_raw(1.0);
        h.on_raw(1.2);
        h.on_flush(1.25);
        assert_eq!(h.latency.count(), 2);
        // 250 ms and 50 ms, each to its bin's upper edge (0.1 ms bins), then
        // interpolated between the two ranks: 50.1 + q (250.1 - 50.1) ms.
        let p99 = h.latency.quantile(0.99).unwrap();
        assert!((p99 - 248.1).abs() < 0.11, "{p99}");
        let p50 = h.latency.quantile(0.5).unwrap();
        assert!((p50 - 150.1).abs() < 0.11, "{p50}");
        assert!((h.latency.quantile(1.0).unwrap() - 250.1).abs() < 0.11);
        assert!((h.latency.quantile(0.0).unwrap() - 50.1).abs() < 0.11);
        assert_eq!(LatencyHistogram::default().quantile(0.5), None);
    }

    #[test]
    fn a_device_clock_step_is_reported() {
        let mut h = DeviceHealth::new("suit", "mvn", Duration::from_millis(500), None);
        let c = Counters::default();
        assert!(
            h.on_sample(1.0, Some(0.5), KeyValue::None, None, c)
                .is_empty()
        );
        assert!(
            h.on_sample(1.01, Some(0.51), KeyValue::None, None, c)
                .is_empty()
        );
        let e = h.on_sample(1.02, Some(0.02), KeyValue::None, None, c);
        assert!(
            matches!(e[0], HealthEvent::ClockJump { step_s, .. } if (step_s + 0.5).abs() < 1e-9)
        );
        assert!(h.status(1.03).clock_jump_s.is_some());
    }
}
