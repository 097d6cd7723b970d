//! What a live stream has seen: counts of received, lost, late, repeated and
//! malformed messages, and the sequence tracker that derives them from a
//! device's wrapping sample counter.

/// Counts since a stream opened. `received` counts every well-formed message,
/// duplicates and late ones included; `lost` is the number of sequence numbers
/// never seen (a late arrival takes its loss back).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
#[cfg_attr(feature = "serde", derive(serde::Serialize))]
pub struct Counters {
    pub received: u64,
    pub lost: u64,
    pub out_of_order: u64,
    pub duplicated: u64,
    pub malformed: u64,
}

impl Counters {
    /// Adds another stream's counts (several characters, connections or sides).
    pub fn add(&mut self, o: &Counters) {
        self.received += o.received;
        self.lost += o.lost;
        self.out_of_order += o.out_of_order;
        self.duplicated += o.duplicated;
        self.malformed += o.malformed;
    }
}

/// `received 10, lost 2, out of order 1, duplicated 3, malformed 4`: what
/// the listeners print at the end.
impl std::fmt::Display for Counters {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "received {}, lost {}, out of order {}, duplicated {}, malformed {}",
            self.received, self.lost, self.out_of_order, self.duplicated, self.malformed
        )
    }
}

/// Counters followed by a device's own counts (reconnects, skipped bytes,
/// ...): serialised as one flat object, the five counters first, then `extra`
/// in its order (the listeners' `{"counters": ...}`).
#[derive(Clone, Copy, Debug)]
pub struct CountersWith<'a> {
    pub counters: &'a Counters,
    pub extra: &'a [(&'a str, u64)],
}

/// The counters' text, then each of `extra` as `, name count` with the
/// name's underscores as spaces (`, skipped bytes 17`).
impl std::fmt::Display for CountersWith<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.counters)?;
        for (name, count) in self.extra {
            write!(f, ", {} {count}", name.replace('_', " "))?;
        }
        Ok(())
    }
}

#[cfg(feature = "serde")]
impl serde::Serialize for CountersWith<'_> {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeMap;
        let c = self.counters;
        let mut m = s.serialize_map(Some(5 + self.extra.len()))?;
        for (k, v) in [
            ("received", c.received),
            ("lost", c.lost),
            ("out_of_order", c.out_of_order),
            ("duplicated", c.duplicated),
            ("malformed", c.malformed),
        ]
        .into_iter()
        .chain(self.extra.iter().copied())
        {
            m.serialize_entry(k, &v)?;
        }
        m.end()
    }
}

/// Logs malformed input once per burst: the first of a burst is logged (with
/// the count held back from the previous burst); the rest, until a second
/// passes without one, are only counted.
#[derive(Debug, Default)]
pub struct BurstLog {
    last: Option<std::time::Instant>,
    suppressed: u64,
}

impl BurstLog {
    pub fn note(&mut self, stream: &str, what: &dyn std::fmt::Display) {
        let now = std::time::Instant::now();
        let new_burst = self
            .last
            .is_none_or(|t| now.duration_since(t) > std::time::Duration::from_secs(1));
        if new_burst {
            if self.suppressed > 0 {
                tracing::warn!(
                    "{stream}: malformed input: {what} ({} more in the previous burst)",
                    self.suppressed
                );
            } else {
                tracing::warn!("{stream}: malformed input: {what}");
            }
            self.suppressed = 0;
        } else {
            self.suppressed += 1;
        }
        self.last = Some(now);
    }
}

/// How one sequence number arrived.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Arrival {
    /// The first message, or the one after the last.
    InOrder,
    /// Ahead of the expected number: this many were skipped (counted lost).
    Gap(u64),
    /// Behind the newest seen and not seen before: delivered late.
    Late,
    /// Seen before: the caller drops it.
    Duplicate,
    /// So far behind that the device must have restarted its counter.
    Restart,
}

/// Derives losses, reordering and duplicates from sequence numbers that wrap
/// at `modulus` (2³² for MVN's sample counter, 2¹⁶ for Xbus's packet counter).
/// Remembers the last 128 numbers: within that window a duplicate and a late
/// arrival are told apart exactly; a number further behind than the window
/// (or a quarter of the modulus, for small counters) is a counter restart.
#[derive(Clone, Debug)]
pub struct SequenceTracker {
    modulus: u64,
    restart_back: u64,
    /// One past the newest number seen, unwrapped.
    next: Option<u64>,
    /// Bit i: number `next - 1 - i` was seen.
    seen: u128,
}

const WINDOW: u64 = 128;

impl SequenceTracker {
    /// `modulus` below 8 is taken as 8 (such a counter cannot tell much).
    pub fn new(modulus: u64) -> SequenceTracker {
        let modulus = modulus.max(8);
        SequenceTracker {
            modulus,
            restart_back: WINDOW.min(modulus / 4),
            next: None,
            seen: 0,
        }
    }

    /// Records one arrival of `seq` (taken modulo the modulus) in `counters`.
    pub fn observe(&mut self, seq: u64, counters: &mut Counters) -> Arrival {
        let m = self.modulus;
        let seq = seq % m;
        counters.received += 1;
        let Some(next) = self.next else {
            self.next = Some(seq + 1);
            self.seen = 1;
            return Arrival::InOrder;
        };
        let diff = (seq + m - next % m) % m;
        let back = m - diff;
        if diff < m / 2 {
            let step = diff + 1;
            self.seen = if step >= 128 { 0 } else { self.seen << step } | 1;
            self.next = Some(next + step);
            if diff == 0 {
                Arrival::InOrder
            } else {
                counters.lost += diff;
                Arrival::Gap(diff)
            }
        } else if back > self.restart_back {
            self.next = Some(seq + 1);
            self.seen = 1;
            Arrival::Restart
        } else {
            // Within the window: whether it was seen is known exactly.
            let bit = back - 1;
            if self.seen & (1u128 << bit) != 0 {
                counters.duplicated += 1;
                return Arrival::Duplicate;
            }
            self.seen |= 1u128 << bit;
            counters.out_of_order += 1;
            counters.lost = counters.lost.saturating_sub(1);
            Arrival::Late
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(modulus: u64, seqs: &[u64]) -> (Counters, Vec<Arrival>) {
        let mut t = SequenceTracker::new(modulus);
        let mut c = Counters::default();
        let a = seqs.iter().map(|&s| t.observe(s, &mut c)).collect();
        (c, a)
    }

    #[test]
    fn in_order_loss_swap_and_duplicate_are_counted_exactly() {
        let (c, a) = run(1 << 32, &[10, 11, 13, 15, 14, 14, 16, 11]);
        assert_eq!(
            a,
            vec![
                Arrival::InOrder,
                Arrival::InOrder,
                Arrival::Gap(1),
                Arrival::Gap(1),
                Arrival::Late,
                Arrival::Duplicate,
                Arrival::InOrder,
                Arrival::Duplicate,
            ]
        );
        assert_eq!(
            c,
            Counters {
                received: 8,
                lost: 1,
                out_of_order: 1,
                duplicated: 2,
                malformed: 0
            }
        );
    }

    #[test]
    fn the_packet_counter_wraps_at_65536() {
        let (c, a) = run(1 << 16, &[65534, 65535, 0, 2, 1]);
        assert_eq!(a[2], Arrival::InOrder);
        assert_eq!(a[3], Arrival::Gap(1));
        assert_eq!(a[4], Arrival::Late);
        assert_eq!(c.lost, 0);
        assert_eq!(c.out_of_order, 1);
    }

    #[test]
    fn a_counter_reset_is_not_a_flood_of_late_messages() {
        let (c, a) = run(1 << 32, &[100_000, 100_001, 0, 1]);
        assert_eq!(a[2], Arrival::Restart);
        assert_eq!(a[3], Arrival::InOrder);
        assert_eq!((c.lost, c.out_of_order), (0, 0));
    }

    #[test]
    fn a_number_behind_the_window_is_a_restart() {
        let (c, a) = run(1 << 32, &[0, 500, 1, 2]);
        assert_eq!(a[1], Arrival::Gap(499));
        // Number 1 is 499 behind, outside the remembered window: the device
        // restarted its counter (an app restarting at time 0, say).
        assert_eq!(a[2], Arrival::Restart);
        assert_eq!(a[3], Arrival::InOrder);
        assert_eq!((c.lost, c.out_of_order, c.duplicated), (499, 0, 0));
        // 128 behind is still in the window.
        let (_, a) = run(1 << 32, &[0, 1, 130, 3]);
        assert_eq!(a[3], Arrival::Late);
    }

    #[test]
    fn the_counters_text_names_each_count_then_the_device_s_own() {
        let c = Counters {
            received: 10,
            lost: 2,
            out_of_order: 1,
            duplicated: 3,
            malformed: 4,
        };
        assert_eq!(
            c.to_string(),
            "received 10, lost 2, out of order 1, duplicated 3, malformed 4"
        );
        let with = CountersWith {
            counters: &c,
            extra: &[("reconnects", 5), ("skipped_bytes", 17)],
        };
        assert_eq!(
            with.to_string(),
            "received 10, lost 2, out of order 1, duplicated 3, malformed 4, reconnects 5, skipped bytes 17"
        );
        let none = CountersWith {
            counters: &c,
            extra: &[],
        };
        assert_eq!(none.to_string(), c.to_string());
    }

    #[test]
    fn a_small_counter_wraps_without_false_duplicates() {
        let seqs: Vec<u64> = (0..1000).map(|k| k % 256).collect();
        let (c, a) = run(256, &seqs);
        assert!(a.iter().all(|x| *x == Arrival::InOrder), "{a:?}");
        assert_eq!((c.lost, c.duplicated, c.out_of_order), (0, 0, 0));
    }
}

#[cfg(all(test, feature = "serde"))]
mod json_tests {
    use super::*;

    const COUNTS: Counters = Counters {
        received: 10,
        lost: 2,
        out_of_order: 1,
        duplicated: 3,
        malformed: 4,
    };

    #[test]
    fn counters_serialise_with_their_field_names() {
        assert_eq!(
            serde_json::to_string(&COUNTS).unwrap(),
            r#"{"received":10,"lost":2,"out_of_order":1,"duplicated":3,"malformed":4}"#
        );
    }

    #[test]
    fn a_device_s_own_counts_follow_the_counters_in_one_object() {
        let with = CountersWith {
            counters: &COUNTS,
            extra: &[("reconnects", 5), ("skipped_bytes", 17)],
        };
        assert_eq!(
            serde_json::to_string(&with).unwrap(),
            r#"{"received":10,"lost":2,"out_of_order":1,"duplicated":3,"malformed":4,"reconnects":5,"skipped_bytes":17}"#
        );
    }
}
