//! Both insoles of a simulated take through the simulated BLE link into the
//! driver at once, each side on its own connection (`underfoot sim stream
//! ble`), and what each driver counted against what its insole injected.

use std::time::Duration;

use serde::Serialize;
use serde::ser::SerializeStruct;
use underfoot_drivers::ble::profile::SERVICE_UUID;
use underfoot_drivers::ble::{Backoff, BleConfig, BleError, BleInsoleDriver, ScanFilter, Uuid};
use underfoot_drivers::counters::CountersWith;
use underfoot_drivers::{Counters, Side};

use super::ble::{SimBleConfig, SimBleReport, SimBleTransport, take_samples};
use crate::take::Take;

/// What one side ended with.
#[derive(Debug)]
pub struct BleSideRun {
    pub side: Side,
    /// Samples of the take on this side.
    pub samples: u64,
    /// Samples the driver delivered.
    pub delivered: u64,
    /// The driver's counters.
    pub counters: Counters,
    pub reconnects: u64,
    /// What the simulated insole injected.
    pub report: SimBleReport,
    /// The driver's last error, if it ended on one.
    pub end: Option<BleError>,
}

impl BleSideRun {
    /// The driver counted exactly the faults injected: every notification
    /// sent, lost, reordered, duplicated and malformed, and one reconnection
    /// per dropped connection.
    pub fn counters_match(&self) -> bool {
        let (i, c) = (&self.report.injected, &self.counters);
        c.received == i.sent
            && c.lost == i.dropped
            && c.out_of_order == i.reordered
            && c.duplicated == i.duplicated
            && c.malformed == i.garbage
            && self.reconnects == self.report.drops
    }

    /// How the run ended where that is worth showing: after the take the
    /// insole stops advertising, and the driver giving up then is the normal
    /// end.
    pub fn abnormal_end(&self) -> Option<&BleError> {
        match &self.end {
            Some(BleError::ReconnectsExhausted { .. }) if self.report.finished => None,
            e => e.as_ref(),
        }
    }
}

/// `sim stream ble`'s text for a side: what it sent and delivered, what its
/// insole injected, what its driver counted, whether the two agree, and an
/// abnormal end on a last line.
impl std::fmt::Display for BleSideRun {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let i = self.report.injected;
        let counted = CountersWith {
            counters: &self.counters,
            extra: &[("reconnects", self.reconnects)],
        };
        write!(
            f,
            "{}: {} samples, {} delivered\n  injected: sent {}, dropped {}, reordered {}, duplicated {}, garbage {}, connection drops {}\n  counted:  {counted}\n  {}",
            self.side.name(),
            self.samples,
            self.delivered,
            i.sent,
            i.dropped,
            i.reordered,
            i.duplicated,
            i.garbage,
            self.report.drops,
            if self.counters_match() {
                "counters match the injected faults"
            } else {
                "counters DIFFER from the injected faults"
            }
        )?;
        if let Some(e) = self.abnormal_end() {
            write!(f, "\n  ended: {e}")?;
        }
        Ok(())
    }
}

/// As `sim stream ble --json` prints a side: `side`, `samples`, `delivered`,
/// `injected` (`sent`, `dropped`, `reordered`, `duplicated`, `garbage`,
/// `connection_drops`), `counted` (the driver's counters and `reconnects`),
/// `match` ([`BleSideRun::counters_match`]) and `error` (the abnormal end,
/// or null).
impl Serialize for BleSideRun {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        #[derive(Serialize)]
        struct Injected {
            sent: u64,
            dropped: u64,
            reordered: u64,
            duplicated: u64,
            garbage: u64,
            connection_drops: u64,
        }
        let i = self.report.injected;
        let mut m = s.serialize_struct("BleSideRun", 7)?;
        m.serialize_field("side", self.side.name())?;
        m.serialize_field("samples", &self.samples)?;
        m.serialize_field("delivered", &self.delivered)?;
        m.serialize_field(
            "injected",
            &Injected {
                sent: i.sent,
                dropped: i.dropped,
                reordered: i.reordered,
                duplicated: i.duplicated,
                garbage: i.garbage,
                connection_drops: self.report.drops,
            },
        )?;
        m.serialize_field(
            "counted",
            &CountersWith {
                counters: &self.counters,
                extra: &[("reconnects", self.reconnects)],
            },
        )?;
        m.serialize_field("match", &self.counters_match())?;
        m.serialize_field("error", &self.abnormal_end().map(ToString::to_string))?;
        m.end()
    }
}

/// Plays both insoles of `take` at once, each through its own simulated link
/// and driver, until each insole has played its take and stopped
/// advertising. The two sides get different faults: the right side's fault
/// seed is `config`'s with bit 33 flipped, the left's with bit 32.
pub async fn stream_pair(take: &Take, config: &SimBleConfig) -> [BleSideRun; 2] {
    let (left, right) = tokio::join!(
        run_side(take, Side::Left, config),
        run_side(take, Side::Right, config)
    );
    [left, right]
}

async fn run_side(take: &Take, side: Side, config: &SimBleConfig) -> BleSideRun {
    let side_bit = match side {
        Side::Left => 1u64,
        Side::Right => 2,
    };
    let mut sim = config.clone();
    sim.impairments.seed ^= side_bit << 32;
    let samples = take_samples(take, side);
    let n = samples.len() as u64;
    let transport = SimBleTransport::new(samples, side, &sim);
    let driver_config = BleConfig {
        filter: ScanFilter {
            name: transport.peripheral().name.clone(),
            service: Some(Uuid::from_u128(SERVICE_UUID)),
        },
        scan_timeout: Duration::from_millis(100),
        backoff: Backoff {
            initial: Duration::from_millis(20),
            max: Duration::from_millis(100),
            factor: 2.0,
        },
        // The simulated insole stops advertising after the take: this ends the run.
        max_reconnects: Some(3),
        ..BleConfig::default()
    };
    let mut driver = BleInsoleDriver::new(transport, driver_config);
    let mut delivered = 0u64;
    let end = loop {
        match driver.next().await {
            Some(Ok(_)) => delivered += 1,
            Some(Err(e)) => break Some(e),
            None => break None,
        }
    };
    BleSideRun {
        side,
        samples: n,
        delivered,
        counters: driver.counters(),
        reconnects: driver.reconnects(),
        report: driver.transport().report(),
        end,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::session_subjects;
    use crate::stream::Impairments;
    use crate::{Activity, TakeConfig};

    #[test]
    fn a_side_s_text_sets_what_was_injected_against_what_was_counted() {
        let mut run = BleSideRun {
            side: Side::Right,
            samples: 500,
            delivered: 489,
            counters: Counters {
                received: 490,
                lost: 10,
                out_of_order: 2,
                duplicated: 1,
                malformed: 3,
            },
            reconnects: 1,
            report: SimBleReport {
                injected: crate::stream::Injected {
                    sent: 490,
                    dropped: 10,
                    reordered: 2,
                    duplicated: 1,
                    garbage: 3,
                },
                played: 500,
                connections: 2,
                drops: 1,
                finished: true,
            },
            end: None,
        };
        assert_eq!(
            run.to_string(),
            "right: 500 samples, 489 delivered\n  injected: sent 490, dropped 10, reordered 2, duplicated 1, garbage 3, connection drops 1\n  counted:  received 490, lost 10, out of order 2, duplicated 1, malformed 3, reconnects 1\n  counters match the injected faults"
        );
        run.counters.lost = 9;
        run.report.finished = false;
        run.end = Some(BleError::ReconnectsExhausted {
            attempts: 3,
            last: "gone".into(),
        });
        let text = run.to_string();
        assert!(text.contains("lost 9,"), "{text}");
        assert!(
            text.ends_with(
                "\n  counters DIFFER from the injected faults\n  ended: BLE link lost and 3 reconnection attempts failed; last: gone"
            ),
            "{text}"
        );
    }

    #[tokio::test(flavor = "multi_thread", worker_threads = 2)]
    async fn both_sides_count_exactly_the_injected_faults() {
        let subject = &session_subjects(1, 3)[0];
        let take = Take::new(subject, "ble", &TakeConfig::new(Activity::Walk, 5.0), 3);
        let config = SimBleConfig {
            speed: 0.0,
            impairments: Impairments {
                loss: 0.02,
                reorder: 0.02,
                duplicate: 0.02,
                garbage: 0.01,
                seed: 3,
            },
            drop_after: Some(300),
            ..SimBleConfig::default()
        };
        let runs = stream_pair(&take, &config).await;
        assert_eq!(runs.each_ref().map(|r| r.side), [Side::Left, Side::Right]);
        for run in &runs {
            let i = run.report.injected;
            assert_eq!(run.samples, take_samples(&take, run.side).len() as u64);
            assert!(run.report.finished, "{run:?}");
            assert!(
                i.dropped > 0 && i.duplicated > 0 && run.report.drops > 0,
                "{run:?}"
            );
            assert!(run.counters_match(), "{run:?}");
            assert!(run.abnormal_end().is_none(), "{run:?}");
            assert_eq!(run.delivered, i.sent - i.duplicated);
            let v = serde_json::to_value(run).unwrap();
            assert_eq!(
                v,
                serde_json::json!({
                    "side": run.side.name(),
                    "samples": run.samples,
                    "delivered": run.delivered,
                    "injected": {
                        "sent": i.sent,
                        "dropped": i.dropped,
                        "reordered": i.reordered,
                        "duplicated": i.duplicated,
                        "garbage": i.garbage,
                        "connection_drops": run.report.drops,
                    },
                    "counted": {
                        "received": run.counters.received,
                        "lost": run.counters.lost,
                        "out_of_order": run.counters.out_of_order,
                        "duplicated": run.counters.duplicated,
                        "malformed": run.counters.malformed,
                        "reconnects": run.reconnects,
                    },
                    "match": true,
                    "error": null,
                })
            );
        }
        // Different fault seeds: the two sides do not lose the same samples.
        assert_ne!(runs[0].report.injected, runs[1].report.injected);
    }
}
