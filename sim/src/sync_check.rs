//! A sync judged against a take's truth: how far estimated insole clocks are
//! from the true ones, in time at the jumps and mid-take, and in drift. The
//! estimates come in as plain numbers, so that the sync's tests and benchmarks
//! judge them the same way without the simulator knowing the sync. The truth
//! comes from a [`Take`] in memory or from its `truth/<take>.json`
//! ([`SyncTruth`]): one check for both, so that a report on written takes and
//! the tests on simulated ones cannot disagree.

use std::io;
use std::path::{Path, PathBuf};

use serde::Deserialize;
use thiserror::Error;
use underfoot_drivers::Side;

use crate::clock::ClockModel;
use crate::take::Take;

/// An estimated insole clock's errors against the truth.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ClockErrors {
    /// Estimated minus true suit time at [`SyncTruth::instants_s`] (first
    /// jump, last jump, mid-take), ms.
    pub timing_ms: [f64; 3],
    /// Estimated minus true drift, ppm.
    pub drift_ppm: f64,
}

/// What a sync is judged against: each insole's true clock and the suit
/// instants the errors are taken at.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SyncTruth {
    /// Left, right: `t_suit = t_insole * (1 + drift_ppm * 1e-6) + offset_s`,
    /// `t_insole` the export's `time` column.
    pub clocks: [ClockModel; 2],
    /// Suit seconds: the first jump's takeoff, the last jump's takeoff, and
    /// midway between the first jump's landing and the last jump's takeoff.
    pub instants_s: [f64; 3],
}

/// Why a truth file gave no [`SyncTruth`].
#[derive(Debug, Error)]
pub enum TruthError {
    #[error("cannot read {}", path.display())]
    Io {
        path: PathBuf,
        #[source]
        source: io::Error,
    },
    /// Not JSON, or without the clocks and jumps of a take's truth
    /// (serde_json's message names the line and column, or the field).
    #[error("{}: not a take's truth: {source}", path.display())]
    Json {
        path: PathBuf,
        #[source]
        source: serde_json::Error,
    },
    #[error("{}: the truth lists no sync jump", path.display())]
    NoJump { path: PathBuf },
}

/// The parts of `truth/<take>.json` ([`crate::truth::TakeTruth`]) the check reads.
#[derive(Deserialize)]
struct TruthFile {
    left_insole: TruthInsole,
    right_insole: TruthInsole,
    jumps: Vec<TruthJump>,
}

#[derive(Deserialize)]
struct TruthInsole {
    clock: ClockModel,
}

#[derive(Deserialize)]
struct TruthJump {
    takeoff_s: f64,
    landing_s: f64,
}

/// The check's instants from the first and last jumps' (takeoff, landing), s.
fn instants_s(first: (f64, f64), last: (f64, f64)) -> [f64; 3] {
    [first.0, last.0, 0.5 * (first.1 + last.0)]
}

impl SyncTruth {
    pub fn of(take: &Take) -> SyncTruth {
        SyncTruth {
            clocks: Side::BOTH.map(|side| take.schedule.timing(side).clock),
            instants_s: take.sync_check_instants_s(),
        }
    }

    /// From the text of a take's `truth/<take>.json`; `path` names it in errors.
    pub fn from_json(path: &Path, text: &str) -> Result<SyncTruth, TruthError> {
        let t: TruthFile = serde_json::from_str(text).map_err(|source| TruthError::Json {
            path: path.to_path_buf(),
            source,
        })?;
        let (Some(first), Some(last)) = (t.jumps.first(), t.jumps.last()) else {
            return Err(TruthError::NoJump {
                path: path.to_path_buf(),
            });
        };
        Ok(SyncTruth {
            clocks: [t.left_insole.clock, t.right_insole.clock],
            instants_s: instants_s(
                (first.takeoff_s, first.landing_s),
                (last.takeoff_s, last.landing_s),
            ),
        })
    }

    /// Reads a take's `truth/<take>.json`.
    pub fn read(path: &Path) -> Result<SyncTruth, TruthError> {
        let text = std::fs::read_to_string(path).map_err(|source| TruthError::Io {
            path: path.to_path_buf(),
            source,
        })?;
        SyncTruth::from_json(path, &text)
    }

    pub fn clock(&self, side: Side) -> ClockModel {
        match side {
            Side::Left => self.clocks[0],
            Side::Right => self.clocks[1],
        }
    }

    /// An estimated clock's error against an insole's true one at the
    /// instants, ms: `to_suit` maps the insole's export time to suit seconds.
    pub fn errors_ms(&self, side: Side, to_suit: impl Fn(f64) -> f64) -> [f64; 3] {
        let truth = self.clock(side);
        self.instants_s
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
            timing_ms: self.errors_ms(side, |t| estimate.to_suit(t)),
            drift_ppm: drift_ppm - self.clock(side).drift_ppm,
        }
    }
}

impl Take {
    /// The suit instants a sync is judged at ([`SyncTruth::instants_s`]).
    pub fn sync_check_instants_s(&self) -> [f64; 3] {
        let jumps = &self.plan.jumps;
        let (first, last) = (&jumps[0], &jumps[jumps.len() - 1]);
        instants_s(
            (first.takeoff_s, first.landing_s),
            (last.takeoff_s, last.landing_s),
        )
    }

    /// [`SyncTruth::errors_ms`] of this take.
    pub fn sync_errors_ms(&self, side: Side, to_suit: impl Fn(f64) -> f64) -> [f64; 3] {
        SyncTruth::of(self).errors_ms(side, to_suit)
    }

    /// [`SyncTruth::clock_errors`] of this take.
    pub fn clock_errors(&self, side: Side, offset_s: f64, drift_ppm: f64) -> ClockErrors {
        SyncTruth::of(self).clock_errors(side, offset_s, drift_ppm)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activity::Activity;
    use crate::session::session_subjects;
    use crate::take::TakeConfig;
    use crate::truth::FilesTruth;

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

    fn truth_json(take: &Take) -> String {
        let files = FilesTruth {
            mvnx: "S1/xsens.mvnx/idle.mvnx".into(),
            opengo: "S1/moticon.txt/idle.txt".into(),
            frames: "S1/truth/idle.csv".into(),
        };
        serde_json::to_string_pretty(&take.truth(files)).unwrap()
    }

    #[test]
    fn the_truth_file_gives_the_check_of_the_take_in_memory() {
        let take = take();
        let read = SyncTruth::from_json(Path::new("truth/idle.json"), &truth_json(&take)).unwrap();
        let own = SyncTruth::of(&take);
        // serde_json's default float parsing may be an ulp off what it wrote.
        for (a, b) in read.instants_s.iter().zip(own.instants_s) {
            assert!((a - b).abs() <= 1e-12 * b.abs(), "{read:?} {own:?}");
        }
        for side in Side::BOTH {
            let (r, o) = (read.clock(side), own.clock(side));
            assert!((r.offset_s - o.offset_s).abs() <= 1e-12 * o.offset_s.abs().max(1.0));
            assert!((r.drift_ppm - o.drift_ppm).abs() <= 1e-12 * o.drift_ppm.abs().max(1.0));
            // A clock 2 ms early and 3 ppm fast: the same errors from both.
            let (offset_s, drift_ppm) = (o.offset_s - 0.002, o.drift_ppm + 3.0);
            let (er, eo) = (
                read.clock_errors(side, offset_s, drift_ppm),
                take.clock_errors(side, offset_s, drift_ppm),
            );
            for (x, y) in er.timing_ms.iter().zip(eo.timing_ms) {
                assert!((x - y).abs() < 1e-6, "{er:?} {eo:?}");
            }
            assert!((eo.timing_ms[0] + 2.0).abs() < 0.5, "{eo:?}");
            assert!((er.drift_ppm - 3.0).abs() < 1e-9, "{er:?}");
        }
    }

    #[test]
    fn a_truth_file_without_clocks_or_jumps_is_an_error_naming_it() {
        let path = Path::new("S1/truth/idle.json");
        let mut v: serde_json::Value = serde_json::from_str(&truth_json(&take())).unwrap();
        v["jumps"] = serde_json::Value::Array(Vec::new());
        let e = SyncTruth::from_json(path, &v.to_string()).unwrap_err();
        assert!(matches!(e, TruthError::NoJump { .. }), "{e:?}");
        assert_eq!(
            e.to_string(),
            "S1/truth/idle.json: the truth lists no sync jump"
        );
        v.as_object_mut().unwrap().remove("left_insole");
        let e = SyncTruth::from_json(path, &v.to_string()).unwrap_err();
        assert!(
            e.to_string()
                .starts_with("S1/truth/idle.json: not a take's truth: missing field `left_insole`"),
            "{e}"
        );
        let e = SyncTruth::read(Path::new("/nonexistent/idle.json")).unwrap_err();
        assert!(matches!(e, TruthError::Io { .. }), "{e:?}");
    }
}
