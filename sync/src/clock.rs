//! Clock models and their refinement by cross-correlating the feet's specific
//! force around each jump.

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

/// A device's fitted clock with how it was obtained.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ClockFit {
    #[serde(flatten)]
    pub model: ClockModel,
    /// Jumps the fit rests on; with one, only the offset is estimated.
    pub jumps_used: usize,
    pub drift_estimated: bool,
    /// Per jump: the refinement's shift (ms) and match score (0..1, 1 = the
    /// signals coincide).
    pub refinement_ms: Vec<f64>,
    pub match_score: Vec<f64>,
    /// Windows of the whole take the final fit rests on (0: the jumps alone).
    pub windows_used: usize,
}

/// One signal both devices measure: the suit's version as a function of suit
/// time, the device's per row (NaN where missing).
pub type Channel<'a> = (&'a dyn Fn(f64) -> Option<f64>, &'a [f32]);

/// The shift (seconds, added to the suit times the model gives) that best
/// overlays the device's samples on the suit's signals over the device-time
/// window `[a, b]`, with its match score (0..1) and the device signals' summed
/// variance (how much timing the window holds). Each channel's squared
/// differences are normalised by its variance; each window's means are removed
/// (a sensor bias shifts the level, not the timing). Searched over ±`span_ms` in
/// 1 ms steps, then a parabola through the best three for the sub-millisecond
/// part.
pub fn refine(
    channels: &[Channel<'_>],
    device_t: &[f64],
    window: (f64, f64),
    model: &ClockModel,
    span_ms: i32,
) -> Option<(f64, f64, f64)> {
    let lo = device_t.partition_point(|t| *t < window.0);
    let hi = device_t.partition_point(|t| *t <= window.1);
    let rows: Vec<usize> = (lo..hi)
        .filter(|&i| channels.iter().all(|c| c.1[i].is_finite()))
        .collect();
    if rows.len() < 20 {
        return None;
    }
    let times: Vec<f64> = rows.iter().map(|&i| model.to_suit(device_t[i])).collect();
    let stats: Vec<(f64, f64)> = channels
        .iter()
        .map(|c| {
            let v: Vec<f64> = rows.iter().map(|&i| f64::from(c.1[i])).collect();
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let var = v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / v.len() as f64;
            (mean, var)
        })
        .collect();
    let total_var: f64 = stats.iter().map(|s| s.1).sum();
    let cost = |lag: f64| -> Option<f64> {
        let mut total = 0.0;
        for (c, &(mean, var)) in channels.iter().zip(&stats) {
            if var <= 0.0 {
                continue;
            }
            let mut m = Vec::with_capacity(rows.len());
            for &t in &times {
                m.push(c.0(t + lag)?);
            }
            let m_mean = m.iter().sum::<f64>() / m.len() as f64;
            let mut sum = 0.0;
            for (&i, mv) in rows.iter().zip(&m) {
                let d = (f64::from(c.1[i]) - mean) - (mv - m_mean);
                sum += d * d;
            }
            total += sum / m.len() as f64 / var;
        }
        Some(total / channels.len() as f64)
    };
    const STEP: f64 = 0.001;
    let costs: Vec<Option<f64>> = (-span_ms..=span_ms)
        .map(|k| cost(f64::from(k) * STEP))
        .collect();
    let (best, c0) = costs
        .iter()
        .enumerate()
        .filter_map(|(i, c)| c.map(|c| (i, c)))
        .min_by(|a, b| a.1.total_cmp(&b.1))?;
    let mut lag = (best as i32 - span_ms) as f64 * STEP;
    if best > 0
        && best + 1 < costs.len()
        && let (Some(cm), Some(cp)) = (costs[best - 1], costs[best + 1])
    {
        let denom = cm - 2.0 * c0 + cp;
        if denom > 0.0 {
            lag += 0.5 * STEP * (cm - cp) / denom;
        }
    }
    Some((lag, (1.0 - c0).clamp(0.0, 1.0), total_var))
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

#[cfg(test)]
mod tests {
    use super::*;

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

    #[test]
    fn refinement_finds_a_sub_millisecond_shift() {
        // A smooth bump at 240 Hz; the device samples it at 100 Hz, 7.3 ms late.
        let rate = 240.0;
        let bump = |t: f64| (-((t - 2.0) / 0.05).powi(2)).exp() as f32;
        let _ = rate;
        let suit = |t: f64| Some(f64::from(bump(t)));
        let dt: Vec<f64> = (0..400).map(|i| i as f64 / 100.0).collect();
        let dy: Vec<f32> = dt.iter().map(|t| bump(t + 0.0073)).collect();
        let model = ClockModel {
            offset_s: 0.0,
            drift_ppm: 0.0,
        };
        let (lag, score, _) = refine(&[(&suit, &dy)], &dt, (1.5, 2.5), &model, 60).unwrap();
        assert!((lag - 0.0073).abs() < 2e-4, "{lag}");
        assert!(score > 0.99);
    }
}
