//! A recorded take's summary, as `underfoot record` prints it: text (the
//! take, why it stopped, what reached the disk, a line per device, the sync
//! jumps seen) or one JSON object, the form `underfoot session` writes per
//! take on its log output.

use std::fmt;
use std::path::Path;

use serde_json::{Value, json};

use crate::recorder::{StopReason, TakeOutcome};

/// A take of the session folder `session` and why it stopped.
pub struct TakeSummary<'a> {
    pub outcome: &'a TakeOutcome,
    pub reason: StopReason,
    pub session: &'a Path,
}

impl TakeSummary<'_> {
    /// The summary as one JSON object; receive-to-disk latencies in ms.
    pub fn json(&self) -> Value {
        let o = self.outcome;
        json!({
            "take": o.entry.name,
            "file": o.file,
            "session": self.session,
            "status": o.entry.status,
            "stop": self.reason.as_str(),
            "start_utc": o.entry.start_utc,
            "stop_utc": o.entry.stop_utc,
            "bytes": o.bytes,
            "flushes": o.flushes,
            "latency_p50_ms": o.latency.quantile(0.5),
            "latency_p99_ms": o.latency.quantile(0.99),
            "devices": o.entry.devices,
            "jumps": o.entry.jumps,
            "notes": o.entry.notes,
            "error": o.error.as_ref().map(|e| e.to_string()),
        })
    }
}

impl fmt::Display for TakeSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let o = self.outcome;
        write!(
            f,
            "take {} ({}, stopped by {}): {} bytes in {} flushes; receive-to-disk p99 {:.1} ms",
            o.entry.name,
            o.entry.status,
            self.reason,
            o.bytes,
            o.flushes,
            o.latency.quantile(0.99).unwrap_or(f64::NAN)
        )?;
        for d in &o.entry.devices {
            write!(
                f,
                "\n  {:<12} {:<7} received {:>8} lost {:>5} malformed {:>4} gaps {}",
                d.name,
                d.kind,
                d.received,
                d.lost,
                d.malformed,
                d.gaps.len()
            )?;
        }
        write!(f, "\n  sync jumps seen: {}", o.entry.jumps.len())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::health::LatencyHistogram;
    use crate::manifest::{DeviceEntry, JumpSeen, TakeEntry, TakeStatus};

    fn outcome() -> TakeOutcome {
        let mut suit = DeviceEntry::new("suit", "mvn");
        suit.received = 24000;
        suit.lost = 3;
        let mut latency = LatencyHistogram::default();
        for ms in [1.0, 2.0, 4.0] {
            latency.add(ms);
        }
        TakeOutcome {
            entry: TakeEntry {
                name: "walk".into(),
                file: "walk.mcap".into(),
                start_utc: "2026-12-20T06:00:00Z".into(),
                stop_utc: Some("2026-12-20T06:01:40Z".into()),
                status: TakeStatus::Complete,
                subject: None,
                devices: vec![suit, DeviceEntry::new("insoles", "opengo")],
                jumps: vec![JumpSeen {
                    device: "suit".into(),
                    takeoff_s: 1.0,
                    landing_s: 1.4,
                }],
                notes: Vec::new(),
            },
            file: "day1/walk.mcap".into(),
            bytes: 123456,
            flushes: 100,
            latency,
            error: None,
        }
    }

    #[test]
    fn the_text_has_a_line_per_device_and_the_jumps_seen() {
        let o = outcome();
        let s = TakeSummary {
            outcome: &o,
            reason: StopReason::Duration,
            session: Path::new("day1"),
        };
        let p99 = o.latency.quantile(0.99).unwrap();
        assert!((3.9..=4.1).contains(&p99), "{p99}");
        assert_eq!(
            s.to_string(),
            format!(
                "take walk (complete, stopped by its duration): 123456 bytes in 100 flushes; receive-to-disk p99 {p99:.1} ms\n\
                 \x20 suit         mvn     received    24000 lost     3 malformed    0 gaps 0\n\
                 \x20 insoles      opengo  received        0 lost     0 malformed    0 gaps 0\n\
                 \x20 sync jumps seen: 1"
            )
        );
    }

    #[test]
    fn the_json_names_the_session_and_the_stop() {
        let o = outcome();
        let j = TakeSummary {
            outcome: &o,
            reason: StopReason::Requested,
            session: Path::new("day1"),
        }
        .json();
        assert_eq!(j["take"], "walk");
        assert_eq!(j["file"], "day1/walk.mcap");
        assert_eq!(j["session"], "day1");
        assert_eq!(j["status"], "complete");
        assert_eq!(j["stop"], "requested");
        assert_eq!(j["bytes"], 123456);
        assert_eq!(j["devices"][0]["received"], 24000);
        assert_eq!(j["jumps"][0]["landing_s"], 1.4);
        assert_eq!(j["error"], Value::Null);
        assert_eq!(j["latency_p50_ms"].as_f64(), o.latency.quantile(0.5));
    }
}
