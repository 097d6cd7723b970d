//! Clock models, how each device's was obtained, and the weighted line fit
//! through a device's anchors.

use serde::Serialize;

/// `t_suit = t_device * (1 + drift_ppm * 1e-6) + offset_s`, with `t_device` the
/// export's `time` column and `t_suit` the suit's frame time.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ClockModel {
    pub offset_s: f64,
    pub drift_ppm: f64,
}

impl ClockModel {
    pub fn to_suit(&self, device_s: f64) -> f64 {
        device_s * (1.0 + self.drift_ppm * 1e-6) + self.offset_s
    }

    pub fn from_suit(&self, suit_s: f64) -> f64 {
        (suit_s - self.offset_s) / (1.0 + self.drift_ppm * 1e-6)
    }

    /// Through one `(device, suit)` pair (offset only) or the first and last of
    /// several (offset and drift).
    pub fn through(pairs: &[(f64, f64)]) -> ClockModel {
        match pairs {
            [] => ClockModel {
                offset_s: 0.0,
                drift_ppm: 0.0,
            },
            [(d, s)] => ClockModel {
                offset_s: s - d,
                drift_ppm: 0.0,
            },
            [first, .., last] => {
                let scale = (last.1 - first.1) / (last.0 - first.0);
                ClockModel {
                    offset_s: first.1 - first.0 * scale,
                    drift_ppm: (scale - 1.0) * 1e6,
                }
            }
        }
    }
}

/// What a device's final clock model rests on.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum ClockSource {
    /// The force matches at the sync jumps alone.
    Jumps,
    /// The jumps and the force matches over the whole take, which explained
    /// the data as well as the jumps did.
    WholeTake,
    /// UnderPressure's `sync.csv`: nothing was detected.
    SyncCsv,
}

/// The names the docs and the JSON report use.
impl std::fmt::Display for ClockSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            ClockSource::Jumps => "jumps",
            ClockSource::WholeTake => "whole-take",
            ClockSource::SyncCsv => "sync-csv",
        })
    }
}

/// The state of an insole's angular-rate channels.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum GyroState {
    Present,
    /// No value in the export.
    Absent,
    /// Constant values (a disabled sensor).
    Flat,
}

/// A device's fitted clock with how it was obtained.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClockFit {
    #[serde(flatten)]
    pub model: ClockModel,
    /// Jumps the fit rests on; with one, only the offset is estimated.
    pub jumps_used: usize,
    pub drift_estimated: bool,
    pub source: ClockSource,
    /// Per jump: the force match's correction (ms) of the clock the flight
    /// edges gave, and its score (the share of the suit's force variance the
    /// insole explains, 0..1).
    pub refinement_ms: Vec<f64>,
    pub match_score: Vec<f64>,
    /// Windows of the whole take that matched (0: none, or the jumps alone).
    pub windows_used: usize,
    /// RMS of the anchors about the final model, ms: weighted, of those it
    /// rests on, for the whole take; of the jumps' and the windows' alike when
    /// it rests on the jumps (so it shows how far the windows disagreed).
    pub residual_ms: f64,
    /// About two standard errors of the model at the jumps and between them,
    /// ms (none for a `sync.csv`).
    pub expected_error_ms: Option<f64>,
    /// How much later the insole's IMU sees a jump's free fall than its
    /// pressure cells see the flight, ms (mean over the jumps; its filter's
    /// delay). Nothing in the clock depends on it.
    pub imu_lag_ms: Option<f64>,
    pub gyro: GyroState,
}

/// Weighted least-squares line `suit = device * scale + offset` through anchors
/// `(device_s, suit_s, weight)`.
pub fn fit_line(anchors: &[(f64, f64, f64)]) -> Option<ClockModel> {
    let w: f64 = anchors.iter().map(|a| a.2).sum();
    if anchors.len() < 2 || w <= 0.0 {
        return None;
    }
    let mx = anchors.iter().map(|a| a.2 * a.0).sum::<f64>() / w;
    let my = anchors.iter().map(|a| a.2 * a.1).sum::<f64>() / w;
    let sxx: f64 = anchors.iter().map(|a| a.2 * (a.0 - mx).powi(2)).sum();
    let sxy: f64 = anchors.iter().map(|a| a.2 * (a.0 - mx) * (a.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let scale = sxy / sxx;
    Some(ClockModel {
        offset_s: my - scale * mx,
        drift_ppm: (scale - 1.0) * 1e6,
    })
}

/// One `(device, suit)` time pair a clock must pass through, with its
/// standard error in suit seconds.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Anchor {
    pub device_s: f64,
    pub suit_s: f64,
    pub sigma_s: f64,
}

/// A weighted line through anchors, with its uncertainty.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LineFit {
    pub model: ClockModel,
    mean_device_s: f64,
    weight: f64,
    sxx: f64,
    /// Reduced chi-square of the anchors about the line (1 when they scatter
    /// as their errors say).
    pub chi2: f64,
    /// Weighted RMS of the anchors' residuals, seconds.
    pub residual_rms_s: f64,
}

impl LineFit {
    /// Standard error of the model's suit time at `device_s`, seconds, scaled up
    /// where the anchors scatter more than their errors say.
    pub fn sigma_at(&self, device_s: f64) -> f64 {
        let d = device_s - self.mean_device_s;
        (self.chi2.max(1.0) * (1.0 / self.weight + d * d / self.sxx)).sqrt()
    }
}

/// Weighted least-squares line through anchors weighted by `1 / sigma²`.
pub fn fit_anchors(anchors: &[Anchor]) -> Option<LineFit> {
    let weighted: Vec<(f64, f64, f64)> = anchors
        .iter()
        .filter(|a| a.sigma_s > 0.0 && a.sigma_s.is_finite())
        .map(|a| (a.device_s, a.suit_s, 1.0 / (a.sigma_s * a.sigma_s)))
        .collect();
    let model = fit_line(&weighted)?;
    let w: f64 = weighted.iter().map(|a| a.2).sum();
    let mx = weighted.iter().map(|a| a.2 * a.0).sum::<f64>() / w;
    let sxx: f64 = weighted.iter().map(|a| a.2 * (a.0 - mx).powi(2)).sum();
    let rss: f64 = weighted
        .iter()
        .map(|a| a.2 * (a.1 - model.to_suit(a.0)).powi(2))
        .sum();
    let dof = weighted.len().saturating_sub(2);
    Some(LineFit {
        model,
        mean_device_s: mx,
        weight: w,
        sxx,
        chi2: if dof > 0 { rss / dof as f64 } else { 1.0 },
        residual_rms_s: (rss / w).sqrt(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn anchors_fit_a_line_with_its_errors() {
        let truth = ClockModel {
            offset_s: 0.5,
            drift_ppm: -40.0,
        };
        let anchors: Vec<Anchor> = (0..11)
            .map(|i| {
                let d = i as f64 * 10.0;
                // Alternating ±1 ms errors on 1 ms anchors: chi-square near 1.
                let e = if i % 2 == 0 { 0.001 } else { -0.001 };
                Anchor {
                    device_s: d,
                    suit_s: truth.to_suit(d) + e,
                    sigma_s: 0.001,
                }
            })
            .collect();
        let fit = fit_anchors(&anchors).unwrap();
        assert!((fit.model.drift_ppm - truth.drift_ppm).abs() < 30.0);
        assert!((fit.residual_rms_s - 0.001).abs() < 1e-4);
        // The middle is known best: sigma / sqrt(11) there, more at the ends.
        assert!(
            (fit.sigma_at(50.0) - 0.001 * fit.chi2.max(1.0).sqrt() / 11f64.sqrt()).abs() < 1e-9
        );
        assert!(fit.sigma_at(0.0) > fit.sigma_at(50.0));
    }

    #[test]
    fn two_pairs_give_offset_and_drift() {
        let truth = ClockModel {
            offset_s: -1.25,
            drift_ppm: 80.0,
        };
        let m = ClockModel::through(&[(3.0, truth.to_suit(3.0)), (95.0, truth.to_suit(95.0))]);
        assert!((m.offset_s - truth.offset_s).abs() < 1e-9);
        assert!((m.drift_ppm - truth.drift_ppm).abs() < 1e-6);
        assert!((m.from_suit(m.to_suit(42.0)) - 42.0).abs() < 1e-12);
        let one = ClockModel::through(&[(3.0, 5.5)]);
        assert_eq!(
            one,
            ClockModel {
                offset_s: 2.5,
                drift_ppm: 0.0
            }
        );
    }
}
