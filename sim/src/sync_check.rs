//! A sync judged against a take's truth: how far estimated insole clocks are
//! from the true ones, in time at the jumps and mid-take, and in drift. The
//! estimates come in as plain numbers, so that the sync's tests and benchmarks
//! judge them the same way without the simulator knowing the sync.

use underfoot_drivers::Side;

use crate::clock::ClockModel;
use crate::take::Take;

/// An estimated insole clock's errors against the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockErrors {
    /// Estimated minus true suit time at [`Take::sync_check_instants_s`] (first
    /// jump, last jump, mid-take), ms.
    pub timing_ms: [f64; 3],
    /// Estimated minus true drift, ppm.
    pub drift_ppm: f64,
}

impl Take {
    /// The suit instants a sync is judged at, seconds: the first jump's takeoff,
    /// the last jump's takeoff, and midway between the jumps.
    pub fn sync_check_instants_s(&self) -> [f64; 3] {
        let jumps = &self.plan.jumps;
        let (first, last) = (&jumps[0], &jumps[jumps.len() - 1]);
        [
            first.takeoff_s,
            last.takeoff_s,
            0.5 * (first.landing_s + last.takeoff_s),
        ]
    }

    /// An estimated clock's error against an insole's true one at those
    /// instants, ms: `to_suit` maps the insole's export time to suit seconds.
    pub fn sync_errors_ms(&self, side: Side, to_suit: impl Fn(f64) -> f64) -> [f64; 3] {
        let truth = self.schedule.timing(side).clock;
        self.sync_check_instants_s()
            .map(|t| (to_suit(truth.from_suit(t)) - t) * 1000.0)
    }

    /// The errors of an estimated clock `t_suit = t_insole * (1 + drift_ppm *
    /// 1e-6) + offset_s` of the `side` insole.
    pub fn clock_errors(&self, side: Side, offset_s: f64, drift_ppm: f64) -> ClockErrors {
        let estimate = ClockModel {
            offset_s,
            drift_ppm,
        };
        ClockErrors {
            timing_ms: self.sync_errors_ms(side, |t| estimate.to_suit(t)),
            drift_ppm: drift_ppm - self.schedule.timing(side).clock.drift_ppm,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activity::Activity;
    use crate::session::session_subjects;
    use crate::take::TakeConfig;

    fn take() -> Take {
        let subject = &session_subjects(1, 5)[0];
        Take::new(subject, "idle", &TakeConfig::new(Activity::Idle, 4.0), 5)
    }

    #[test]
    fn the_true_clock_has_no_error() {
        let take = take();
        for side in Side::BOTH {
            let truth = take.schedule.timing(side).clock;
            let e = take.clock_errors(side, truth.offset_s, truth.drift_ppm);
            // Round trip through from_suit and to_suit: about 1e-15 s of the
            // tens of seconds, far below 1 ns.
            assert!(e.timing_ms.iter().all(|x| x.abs() < 1e-6), "{e:?}");
            assert_eq!(e.drift_ppm, 0.0);
        }
    }

    #[test]
    fn an_offset_shows_at_every_instant_and_a_drift_grows_with_time() {
        let take = take();
        let [first, last, mid] = take.sync_check_instants_s();
        assert!(first < mid && mid < last, "{first} {mid} {last}");
        let truth = take.schedule.timing(Side::Left).clock;
        // 1.5 ms late everywhere.
        let e = take.clock_errors(Side::Left, truth.offset_s + 0.0015, truth.drift_ppm);
        for x in e.timing_ms {
            assert!((x - 1.5).abs() < 1e-6, "{e:?}");
        }
        assert_eq!(e.drift_ppm, 0.0);
        // 10 ppm more drift: the error at suit time t is the insole time there
        // times 10e-6 s/s, in ms (tolerance: the f64 rounding, 1e-6 ms).
        let e = take.clock_errors(Side::Left, truth.offset_s, truth.drift_ppm + 10.0);
        for (x, t) in e.timing_ms.iter().zip(take.sync_check_instants_s()) {
            let expected = truth.from_suit(t) * 10e-6 * 1000.0;
            assert!((x - expected).abs() < 1e-6, "{x} vs {expected}");
        }
        assert!((e.drift_ppm - 10.0).abs() < 1e-9);
    }
}
