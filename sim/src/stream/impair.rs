//! Network faults injected into an emitter's packets (loss, swaps,
//! duplicates, garbage), drawn from a seed and counted, so that a receiver's
//! counters can be checked exactly.

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// Probabilities per packet, each in 0..=1.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Impairments {
    /// The packet is never sent.
    pub loss: f64,
    /// The packet is held back and sent after the next one.
    pub reorder: f64,
    /// The packet is sent twice in a row.
    pub duplicate: f64,
    /// A packet of random bytes (or, on a byte stream, a burst of them) goes first.
    pub garbage: f64,
    pub seed: u64,
}

/// The faults a stream injects, each a probability per message (the
/// command line's `--loss`, `--reorder`, `--duplicate` and `--garbage`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[cfg_attr(feature = "clap", derive(clap::Args))]
pub struct Faults {
    /// Probability per message that it is never sent.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub loss: f64,
    /// Probability per message that it is sent after the next one.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub reorder: f64,
    /// Probability per message that it is sent twice.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub duplicate: f64,
    /// Probability per message that one of random bytes goes first.
    #[cfg_attr(feature = "clap", arg(long, default_value_t = 0.0))]
    pub garbage: f64,
}

/// A fault's probability outside 0..=1, by the name of its option.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("--{option} {value} is not in 0..=1")]
pub struct NotAProbability {
    pub option: &'static str,
    pub value: f64,
}

impl Impairments {
    /// `faults` drawn from `seed`; a probability outside 0..=1 (or NaN) is
    /// refused by its option's name, the first in the order of [`Faults`].
    pub fn new(faults: Faults, seed: u64) -> Result<Impairments, NotAProbability> {
        let Faults {
            loss,
            reorder,
            duplicate,
            garbage,
        } = faults;
        for (option, value) in [
            ("loss", loss),
            ("reorder", reorder),
            ("duplicate", duplicate),
            ("garbage", garbage),
        ] {
            if !(0.0..=1.0).contains(&value) {
                return Err(NotAProbability { option, value });
            }
        }
        Ok(Impairments {
            loss,
            reorder,
            duplicate,
            garbage,
            seed,
        })
    }

    pub fn is_none(&self) -> bool {
        self.loss == 0.0 && self.reorder == 0.0 && self.duplicate == 0.0 && self.garbage == 0.0
    }
}

/// What was injected, to compare with what a receiver counted.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Injected {
    pub sent: u64,
    pub dropped: u64,
    pub reordered: u64,
    pub duplicated: u64,
    pub garbage: u64,
}

impl Injected {
    pub fn add(&mut self, o: &Injected) {
        self.sent += o.sent;
        self.dropped += o.dropped;
        self.reordered += o.reordered;
        self.duplicated += o.duplicated;
        self.garbage += o.garbage;
    }
}

/// Applies [`Impairments`] to a sequence of packets. The first and the last
/// packet are never dropped or held, so that every fault is observable from
/// the sequence numbers around it.
pub struct Impairer {
    p: Impairments,
    rng: ChaCha8Rng,
    held: Option<Vec<Vec<u8>>>,
    first: bool,
    pub injected: Injected,
}

impl Impairer {
    pub fn new(p: Impairments) -> Impairer {
        Impairer {
            p,
            rng: ChaCha8Rng::seed_from_u64(p.seed ^ 0x1a5e_d00d),
            held: None,
            first: true,
            injected: Injected::default(),
        }
    }

    /// Feeds one packet; `emit` is called for each packet to send now, in
    /// order (a garbage packet is flagged `true`).
    pub fn feed(&mut self, packet: &[u8], last: bool, emit: impl FnMut(&[u8], bool)) {
        self.feed_group(std::slice::from_ref(&packet), last, emit);
    }

    /// Feeds the packets of one message (its fragments) as a unit: they are
    /// dropped, held back or repeated together, so that a receiver that
    /// counts whole messages sees exactly one fault.
    pub fn feed_group<P: AsRef<[u8]>>(
        &mut self,
        group: &[P],
        last: bool,
        mut emit: impl FnMut(&[u8], bool),
    ) {
        let protected = self.first || last;
        self.first = false;
        if self.p.is_none() {
            self.injected.sent += group.len() as u64;
            group.iter().for_each(|p| emit(p.as_ref(), false));
            return;
        }
        if self.rng.random_bool(self.p.garbage.clamp(0.0, 1.0)) {
            let n = self.rng.random_range(1..64usize);
            let junk: Vec<u8> = (0..n).map(|_| self.rng.random()).collect();
            self.injected.garbage += 1;
            emit(&junk, true);
        }
        if !protected && self.rng.random_bool(self.p.loss.clamp(0.0, 1.0)) {
            self.injected.dropped += 1;
            return;
        }
        if let Some(held) = self.held.take() {
            self.injected.sent += (group.len() + held.len()) as u64;
            group.iter().for_each(|p| emit(p.as_ref(), false));
            held.iter().for_each(|p| emit(p, false));
            return;
        }
        if !protected && self.rng.random_bool(self.p.reorder.clamp(0.0, 1.0)) {
            self.injected.reordered += 1;
            self.held = Some(group.iter().map(|p| p.as_ref().to_vec()).collect());
            return;
        }
        self.injected.sent += group.len() as u64;
        group.iter().for_each(|p| emit(p.as_ref(), false));
        if self.rng.random_bool(self.p.duplicate.clamp(0.0, 1.0)) {
            self.injected.duplicated += 1;
            self.injected.sent += group.len() as u64;
            group.iter().for_each(|p| emit(p.as_ref(), false));
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn impairments_take_probabilities_and_name_the_first_out_of_range() {
        let faults = Faults {
            loss: 0.25,
            reorder: 0.0,
            duplicate: 1.0,
            garbage: 0.5,
        };
        assert_eq!(
            Impairments::new(faults, 9),
            Ok(Impairments {
                loss: 0.25,
                reorder: 0.0,
                duplicate: 1.0,
                garbage: 0.5,
                seed: 9,
            })
        );
        let bad = Faults {
            reorder: -0.1,
            garbage: 2.0,
            ..faults
        };
        let err = Impairments::new(bad, 9).unwrap_err();
        assert_eq!(
            err,
            NotAProbability {
                option: "reorder",
                value: -0.1
            }
        );
        assert_eq!(err.to_string(), "--reorder -0.1 is not in 0..=1");
        let nan = Faults {
            garbage: f64::NAN,
            ..Faults::default()
        };
        assert_eq!(Impairments::new(nan, 0).unwrap_err().option, "garbage");
        assert!(Impairments::new(Faults::default(), 3).unwrap().is_none());
    }

    #[test]
    fn faults_are_counted_and_first_and_last_survive() {
        let p = Impairments {
            loss: 0.1,
            reorder: 0.1,
            duplicate: 0.1,
            garbage: 0.05,
            seed: 7,
        };
        let mut imp = Impairer::new(p);
        let mut out = Vec::new();
        let n = 1000u32;
        for k in 0..n {
            imp.feed(&k.to_be_bytes(), k == n - 1, |b, junk| {
                if !junk {
                    out.push(u32::from_be_bytes(b.try_into().unwrap()));
                }
            });
        }
        let i = imp.injected;
        assert_eq!(out[0], 0);
        assert_eq!(*out.last().unwrap(), n - 1);
        assert_eq!(i.sent as usize, out.len());
        assert_eq!(
            out.len() as u64,
            u64::from(n) - i.dropped + i.duplicated,
            "{i:?}"
        );
        assert!(i.dropped > 50 && i.reordered > 50 && i.duplicated > 50 && i.garbage > 20);
    }
}
