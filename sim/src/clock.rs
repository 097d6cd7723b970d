//! The three clocks of a take and the insole export's artefacts.
//!
//! The suit's clock is the reference (frame `i` is at `i / 240` s). Both insoles
//! reach the text export through the app's clock, which is offset and drifts
//! against the suit's; each insole adds its own small residual. The export's time
//! column is the app's regular 10 ms grid; the sample on row `j` of side `s` was
//! taken at suit time `t_suit = time_j * (1 + drift_s) + offset_s + jitter`.
//! One side starts late, both have short gaps, and one row is missing from the
//! file altogether (a skipped timestamp).

use rand::Rng;
use rand_distr::{Distribution, Normal, Poisson};
use serde::{Deserialize, Serialize};
use underfoot_drivers::Side;

/// Insole export rate, Hz.
pub const INSOLE_RATE_HZ: f64 = 100.0;

/// Ranges of the clock models and artefacts; defaults follow real exports.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClockConfig {
    /// The app's offset against the suit is uniform in ± this, seconds.
    pub app_offset_max_s: f64,
    pub app_drift_max_ppm: f64,
    pub residual_offset_max_s: f64,
    pub residual_drift_max_ppm: f64,
    /// Standard deviation of each sample's instant around its grid time, seconds:
    /// the insole's oscillator and the app's assignment of samples to rows. The
    /// export's time column itself is regular, as Moticon's is.
    pub jitter_std_s: f64,
    /// The late side starts up to this long after the other.
    pub late_start_max_s: f64,
    /// Mean number of gaps per side per minute; each 1..=`gap_max_rows` rows.
    pub gaps_per_minute: f64,
    pub gap_max_rows: usize,
    pub skipped_timestamps: usize,
}

impl Default for ClockConfig {
    fn default() -> Self {
        ClockConfig {
            app_offset_max_s: 3.0,
            app_drift_max_ppm: 100.0,
            residual_offset_max_s: 0.04,
            residual_drift_max_ppm: 5.0,
            jitter_std_s: 0.0003,
            late_start_max_s: 1.5,
            gaps_per_minute: 2.0,
            gap_max_rows: 7,
            skipped_timestamps: 1,
        }
    }
}

/// A linear clock model: `t_suit = t_device * (1 + drift_ppm * 1e-6) + offset_s`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClockModel {
    pub offset_s: f64,
    pub drift_ppm: f64,
}

impl ClockModel {
    pub const IDENTITY: ClockModel = ClockModel {
        offset_s: 0.0,
        drift_ppm: 0.0,
    };

    pub fn to_suit(&self, device_s: f64) -> f64 {
        device_s * (1.0 + self.drift_ppm * 1e-6) + self.offset_s
    }

    pub fn from_suit(&self, suit_s: f64) -> f64 {
        (suit_s - self.offset_s) / (1.0 + self.drift_ppm * 1e-6)
    }
}

/// A run of missing rows of one side, in export rows (after the skipped rows
/// were removed).
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Gap {
    pub first_row: usize,
    pub rows: usize,
}

/// One insole's timing truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct InsoleTiming {
    pub clock: ClockModel,
    /// Its residual against the app's clock (part of `clock`).
    pub residual: ClockModel,
    /// First export row with this side's data.
    pub first_row: usize,
    pub gaps: Vec<Gap>,
}

/// The export's rows and, for each side and row, whether a sample is there and
/// the suit time at which it was taken.
#[derive(Clone, Debug)]
pub struct InsoleSchedule {
    pub app: ClockModel,
    pub time_s: Vec<f64>,
    /// The app's grid times that are missing from the file.
    pub skipped_s: Vec<f64>,
    pub left: InsoleTiming,
    pub right: InsoleTiming,
    /// Per side (left, right) and row: suit time of the sample, or `None`.
    pub instants: [Vec<Option<f64>>; 2],
}

impl InsoleSchedule {
    pub fn timing(&self, side: Side) -> &InsoleTiming {
        match side {
            Side::Left => &self.left,
            Side::Right => &self.right,
        }
    }

    /// Draws the clocks and artefacts for an export covering suit times
    /// `[app.offset, suit_end_s]`, with the app clock given.
    pub fn draw(
        cfg: &ClockConfig,
        app: ClockModel,
        suit_end_s: f64,
        rng: &mut impl Rng,
    ) -> InsoleSchedule {
        let rows = (app.from_suit(suit_end_s) * INSOLE_RATE_HZ).ceil().max(1.0) as usize;
        let mut grid: Vec<f64> = (0..rows).map(|j| j as f64 / INSOLE_RATE_HZ).collect();
        let mut skipped_s = Vec::new();
        for _ in 0..cfg.skipped_timestamps {
            if grid.len() < 1000 {
                break;
            }
            let j = rng.random_range(300..grid.len() - 300);
            skipped_s.push(grid.remove(j));
        }
        skipped_s.sort_by(f64::total_cmp);
        let late_side = if rng.random_bool(0.5) {
            Side::Left
        } else {
            Side::Right
        };
        let late_rows =
            (rng.random_range(0.2..cfg.late_start_max_s.max(0.21)) * INSOLE_RATE_HZ) as usize;
        let jitter = Normal::new(0.0, cfg.jitter_std_s.max(0.0)).expect("finite jitter");
        let minutes = grid.len() as f64 / INSOLE_RATE_HZ / 60.0;
        let timing = |side: Side, rng: &mut dyn rand::RngCore| {
            let residual = ClockModel {
                offset_s: rng.random_range(-cfg.residual_offset_max_s..=cfg.residual_offset_max_s),
                drift_ppm: rng
                    .random_range(-cfg.residual_drift_max_ppm..=cfg.residual_drift_max_ppm),
            };
            let clock = ClockModel {
                offset_s: app.offset_s + residual.offset_s,
                drift_ppm: app.drift_ppm + residual.drift_ppm,
            };
            let first_row = if side == late_side { late_rows } else { 0 };
            let mut gaps = Vec::new();
            let count = if cfg.gaps_per_minute > 0.0 {
                Poisson::new(cfg.gaps_per_minute * minutes).map_or(0.0, |p| p.sample(rng)) as usize
            } else {
                0
            };
            for _ in 0..count {
                let len = rng.random_range(1..=cfg.gap_max_rows.max(1));
                if grid.len() <= first_row + 400 {
                    break;
                }
                let at = rng.random_range(first_row + 200..grid.len() - 200);
                gaps.push(Gap {
                    first_row: at,
                    rows: len,
                });
            }
            gaps.sort_by_key(|g| g.first_row);
            let instants: Vec<Option<f64>> = grid
                .iter()
                .enumerate()
                .map(|(j, &t)| {
                    let missing = j < first_row
                        || gaps
                            .iter()
                            .any(|g| j >= g.first_row && j < g.first_row + g.rows);
                    let dt = jitter.sample(rng);
                    (!missing).then(|| clock.to_suit(t) + dt)
                })
                .collect();
            (
                InsoleTiming {
                    clock,
                    residual,
                    first_row,
                    gaps,
                },
                instants,
            )
        };
        let (left, li) = timing(Side::Left, rng);
        let (right, ri) = timing(Side::Right, rng);
        InsoleSchedule {
            app,
            time_s: grid,
            skipped_s,
            left,
            right,
            instants: [li, ri],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn clock_model_inverts() {
        let c = ClockModel {
            offset_s: -2.5,
            drift_ppm: 80.0,
        };
        let t = 123.456;
        assert!((c.from_suit(c.to_suit(t)) - t).abs() < 1e-12);
        assert!((c.to_suit(100.0) - (100.0 * 1.00008 - 2.5)).abs() < 1e-12);
    }

    #[test]
    fn schedule_has_late_start_gaps_and_a_skipped_row() {
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
        let cfg = ClockConfig {
            gaps_per_minute: 6.0,
            ..ClockConfig::default()
        };
        let app = ClockModel {
            offset_s: 1.0,
            drift_ppm: 50.0,
        };
        let s = InsoleSchedule::draw(&cfg, app, 61.0, &mut rng);
        assert_eq!(s.skipped_s.len(), 1);
        assert_eq!(s.time_s.len(), 6000 - 1);
        let late = s.left.first_row.max(s.right.first_row);
        assert!((20..=150).contains(&late), "{late}");
        for (side, t) in [(0, &s.left), (1, &s.right)] {
            let missing = s.instants[side].iter().filter(|x| x.is_none()).count();
            let expected = t.first_row + t.gaps.iter().map(|g| g.rows).sum::<usize>();
            assert!(missing <= expected && missing + 7 * t.gaps.len() >= expected);
            assert!(t.gaps.iter().all(|g| (1..=7).contains(&g.rows)));
        }
    }
}
