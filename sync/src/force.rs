//! The signal both devices share without any sensor model: the vertical force
//! under the body, in body weights.
//!
//! The insoles measure it (each foot's total force); the suit implies it, since
//! the feet's total vertical force is `m (g + a_z)` of the body's centre of mass.
//! The suit's side comes from MVN's `centerOfMass` acceleration where the file
//! has it, else from the segments' accelerations, else from their positions
//! differentiated twice, each weighted by its segment's mass fraction. Both
//! sides go through the same Gaussian low-pass, so that the match between
//! them is unbiased whatever either device's own filtering was, and what gets
//! aligned is exactly what the dataset needs aligned: the pressures with the
//! motion.

use glam::Vec3;
use serde::Serialize;
use underfoot_drivers::quantile::{self, Sorted};
use underfoot_drivers::{SEGMENT_COUNT, Segment};

use crate::track::{InsoleTrack, MotionTrack};

/// Standard deviation of the common low-pass, seconds (at least one suit frame).
pub const LOWPASS_S: f64 = 0.015;

const G: f64 = 9.81;

/// Mass fractions of the 23 MVN segments (de Leva 1996; the trunk split over
/// the spine segments, a fifth of each foot in its toes).
const MASS_FRACTION: [f64; SEGMENT_COUNT] = [
    0.1117, 0.0817, 0.0816, 0.0798, 0.0798, 0.0150, 0.0544, // pelvis to head
    0.0, 0.0271, 0.0162, 0.0061, // right arm
    0.0, 0.0271, 0.0162, 0.0061, // left arm
    0.1416, 0.0433, 0.0110, 0.0027, // right leg
    0.1416, 0.0433, 0.0110, 0.0027, // left leg
];

/// Where the suit's vertical acceleration of the centre of mass came from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum AccelerationSource {
    /// MVN's `centerOfMass` element.
    CentreOfMass,
    /// MVN's segment `acceleration` element, mass-weighted.
    Segments,
    /// Segment positions, mass-weighted and differentiated twice.
    Positions,
}

/// The names the docs and the JSON report use.
impl std::fmt::Display for AccelerationSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            AccelerationSource::CentreOfMass => "centre-of-mass",
            AccelerationSource::Segments => "segments",
            AccelerationSource::Positions => "positions",
        })
    }
}

/// Per segment origin, its weight in the body's centre of mass: each segment's
/// own centre is taken halfway to its distal child (its origin for the end
/// segments), so the weights are linear in positions and in accelerations.
fn origin_weights() -> [f64; SEGMENT_COUNT] {
    let mut w = [0.0; SEGMENT_COUNT];
    for s in Segment::ALL {
        let m = MASS_FRACTION[s.index()];
        let child = Segment::ALL.iter().find(|c| {
            c.parent() == Some(s) && !matches!(c, Segment::LeftUpperLeg | Segment::RightUpperLeg)
        });
        match child {
            Some(c) if !matches!(s, Segment::LeftShoulder | Segment::RightShoulder) => {
                w[s.index()] += 0.5 * m;
                w[c.index()] += 0.5 * m;
            }
            _ => w[s.index()] += m,
        }
    }
    let total: f64 = w.iter().sum();
    w.map(|x| x / total)
}

/// The suit's vertical force, body weights, per frame, low-passed.
pub struct SuitForce {
    pub t0_s: f64,
    pub rate_hz: f64,
    /// Per frame; NaN within three standard deviations of either end.
    pub values: Vec<f64>,
    /// Per frame: false where the low-pass reached a frame the file did not
    /// hold (interpolated, so its acceleration is made up). Matching skips
    /// those; detection reads through them.
    pub valid: Vec<bool>,
    pub source: AccelerationSource,
    pub sigma_s: f64,
}

/// The common low-pass of a take: [`LOWPASS_S`], or one suit frame if longer.
pub fn sigma_s(motion: &MotionTrack) -> f64 {
    LOWPASS_S.max(1.0 / motion.rate_hz)
}

/// A Gaussian kernel of `sigma` samples over ±3 sigma.
fn gaussian(sigma: f64) -> Vec<f64> {
    let r = (3.0 * sigma).ceil() as i64;
    let k: Vec<f64> = (-r..=r)
        .map(|j| (-0.5 * (j as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = k.iter().sum();
    k.into_iter().map(|x| x / sum).collect()
}

/// The second derivative of a Gaussian of `sigma` samples, made exact on
/// quadratics (sum 0, second moment 2), per sample squared.
fn gaussian_second_derivative(sigma: f64) -> Vec<f64> {
    let r = (4.0 * sigma).ceil() as i64;
    let s2 = sigma * sigma;
    let raw: Vec<f64> = (-r..=r)
        .map(|j| {
            let x = j as f64;
            (x * x / (s2 * s2) - 1.0 / s2) * (-0.5 * x * x / s2).exp()
        })
        .collect();
    let mean = raw.iter().sum::<f64>() / raw.len() as f64;
    let centred: Vec<f64> = raw.iter().map(|x| x - mean).collect();
    let moment: f64 = centred
        .iter()
        .enumerate()
        .map(|(i, k)| k * ((i as i64 - r) as f64).powi(2))
        .sum();
    centred.into_iter().map(|k| 2.0 * k / moment).collect()
}

fn convolve(x: &[f64], k: &[f64]) -> Vec<f64> {
    let r = k.len() / 2;
    (0..x.len())
        .map(|i| {
            if i < r || i + r >= x.len() {
                return f64::NAN;
            }
            k.iter().enumerate().map(|(j, w)| w * x[i + j - r]).sum()
        })
        .collect()
}

impl SuitForce {
    pub fn new(motion: &MotionTrack) -> SuitForce {
        let sigma = sigma_s(motion);
        let frames = sigma * motion.rate_hz;
        let w = origin_weights();
        let weighted = |v: &[Vec3; SEGMENT_COUNT]| -> f64 {
            (0..SEGMENT_COUNT).map(|s| w[s] * f64::from(v[s].z)).sum()
        };
        let (source, values) = if let Some(com) = &motion.centre_of_mass {
            let a: Vec<f64> = com.iter().map(|c| f64::from(c[2].z)).collect();
            (
                AccelerationSource::CentreOfMass,
                convolve(&a, &gaussian(frames)),
            )
        } else if let Some(acc) = &motion.accelerations {
            let a: Vec<f64> = acc.iter().map(weighted).collect();
            (
                AccelerationSource::Segments,
                convolve(&a, &gaussian(frames)),
            )
        } else {
            let z: Vec<f64> = motion.positions_m.iter().map(weighted).collect();
            let k = gaussian_second_derivative(frames);
            let rate2 = motion.rate_hz * motion.rate_hz;
            let a = convolve(&z, &k).into_iter().map(|x| x * rate2).collect();
            (AccelerationSource::Positions, a)
        };
        let reach = (4.0 * frames).ceil() as usize + 1;
        let mut valid = vec![true; motion.len()];
        for (i, _) in motion.filled.iter().enumerate().filter(|(_, f)| **f) {
            let lo = i.saturating_sub(reach);
            let hi = (i + reach).min(valid.len() - 1);
            valid[lo..=hi].iter_mut().for_each(|v| *v = false);
        }
        SuitForce {
            t0_s: motion.t0_s,
            rate_hz: motion.rate_hz,
            valid,
            values: values.into_iter().map(|a| 1.0 + a / G).collect(),
            source,
            sigma_s: sigma,
        }
    }

    /// Catmull-Rom value at suit time `t`.
    pub fn at(&self, t: f64) -> Option<f64> {
        let x = (t - self.t0_s) * self.rate_hz;
        if !(x >= 1.0 && x < (self.values.len() - 2) as f64) {
            return None;
        }
        let i = x.floor() as usize;
        if !self.valid[i - 1..=i + 2].iter().all(|v| *v) {
            return None;
        }
        let f = x - i as f64;
        let [p0, p1, p2, p3] = [
            self.values[i - 1],
            self.values[i],
            self.values[i + 1],
            self.values[i + 2],
        ];
        let v = p1
            + 0.5
                * f
                * (p2 - p0
                    + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0)));
        v.is_finite().then_some(v)
    }

    /// Frame times and values, for detection.
    pub fn series(&self) -> (Vec<f64>, Vec<f32>) {
        let t = (0..self.values.len())
            .map(|i| self.t0_s + i as f64 / self.rate_hz)
            .collect();
        (t, self.values.iter().map(|v| *v as f32).collect())
    }
}

/// One insole's total force per row, newtons: the export's total-force column
/// where it has one, else the sum of the cell pressures (a proxy in N/cm²,
/// proportional for a match); NaN where the row is missing.
pub fn insole_force(track: &InsoleTrack) -> Vec<f32> {
    (0..track.rows())
        .map(|i| {
            if !track.present[i] {
                return f32::NAN;
            }
            let f = track.total_force_n[i];
            if f.is_finite() {
                f
            } else {
                track.pressure_n_cm2[i].iter().sum()
            }
        })
        .collect()
}

/// The same Gaussian low-pass on a device's rows (times `t`, seconds), over
/// the present ones; NaN where less than `coverage` of the kernel's weight has
/// data (at 0.5 a row or two missing still gives a value, so that a flight is
/// not cut in two; matching asks for nearly all).
pub fn lowpass_rows(t: &[f64], v: &[f32], sigma_s: f64, coverage: f64) -> Vec<f32> {
    let n = t.len().min(v.len());
    let reach = 3.0 * sigma_s;
    // The kernel's whole weight on the rows' regular grid: rows absent from
    // the file count as missing, as empty ones do.
    let mut steps: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
    steps.sort_by(f64::total_cmp);
    let dt = steps
        .get(steps.len() / 2)
        .copied()
        .unwrap_or(0.01)
        .max(1e-4);
    let k = (reach / dt).floor() as i64;
    let full: f64 = (-k..=k)
        .map(|j| (-0.5 * (j as f64 * dt / sigma_s).powi(2)).exp())
        .sum();
    (0..n)
        .map(|i| {
            let (mut sum, mut weight) = (0.0, 0.0);
            let lo = t.partition_point(|x| *x < t[i] - reach);
            for j in lo..n {
                let d = t[j] - t[i];
                if d > reach {
                    break;
                }
                if v[j].is_finite() {
                    let w = (-0.5 * (d / sigma_s).powi(2)).exp();
                    sum += w * f64::from(v[j]);
                    weight += w;
                }
            }
            if weight >= coverage * full && weight > 0.0 {
                (sum / weight) as f32
            } else {
                f32::NAN
            }
        })
        .collect()
}

/// A level for a force signal: its median over the rows that carry load
/// (above a third of its 99th percentile), so standing reads about 1 whatever
/// the insoles' gain.
pub fn load_level(v: &[f32]) -> Option<f32> {
    let x = Sorted::new(v.iter().filter(|x| x.is_finite()).map(|&x| f64::from(x)));
    if x.len() < 10 {
        return None;
    }
    let p99 = x.quantile(0.99)?;
    let loaded: Vec<f64> = x
        .values()
        .iter()
        .copied()
        .filter(|v| *v > p99 / 3.0)
        .collect();
    let m = quantile::median(&loaded)? as f32;
    (m > 0.0).then_some(m)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_origin_weights_sum_to_one_and_favour_the_trunk() {
        let w = origin_weights();
        assert!((w.iter().sum::<f64>() - 1.0).abs() < 1e-12);
        assert!(w[Segment::Pelvis.index()] > w[Segment::LeftHand.index()]);
        assert_eq!(w[Segment::LeftShoulder.index()], 0.0);
    }

    #[test]
    fn the_second_derivative_kernel_is_exact_on_parabolas() {
        let k = gaussian_second_derivative(3.6);
        // z = 5 - 4.905 t² at 240 Hz: the second difference per sample² is
        // -9.81 / 240², so times 240² it reads -9.81.
        let rate = 240.0;
        let z: Vec<f64> = (0..200)
            .map(|i| {
                let t = i as f64 / rate;
                5.0 + 0.3 * t - 4.905 * t * t
            })
            .collect();
        let a = convolve(&z, &k);
        assert!((a[100] * rate * rate + 9.81).abs() < 1e-6, "{}", a[100]);
        assert!(a[0].is_nan());
    }

    #[test]
    fn the_row_lowpass_keeps_levels_and_skips_missing_rows() {
        let t: Vec<f64> = (0..100).map(|i| i as f64 * 0.01).collect();
        let mut v = vec![2.0f32; 100];
        v[50] = f32::NAN;
        v[70..80].iter_mut().for_each(|x| *x = f32::NAN);
        let out = lowpass_rows(&t, &v, 0.015, 0.5);
        assert!((out[50] - 2.0).abs() < 1e-6, "one missing row still reads");
        assert!(
            lowpass_rows(&t, &v, 0.015, 0.98)[50].is_nan(),
            "unless all rows must be there"
        );
        assert!(out[75].is_nan(), "ten missing rows do not");
        assert!(
            (out[0] - 2.0).abs() < 1e-6,
            "half a kernel at the start reads"
        );
    }
}
