//! Matching the insoles' forces against the suit's: one insole around a jump,
//! both together over a window of the take.
//!
//! Each match is a least-squares fit of the suit's force (body weights) by the
//! insoles' (gain and level free, so an insole that under-reads does not
//! matter) over a grid of time shifts; the shift with the smallest residual,
//! refined to below the grid step, is the clock's correction there. Its
//! standard error comes from the residual's curvature and size, with the
//! residuals' correlation length set by the common low-pass, so that every
//! anchor is weighed by what it knows.

use crate::clock::ClockModel;
use crate::force::SuitForce;

/// Grid step of the searches, seconds.
const STEP_S: f64 = 0.001;

/// The result of a match.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Match {
    /// Add to the model's suit times, seconds.
    pub lag_s: f64,
    /// Standard error of `lag_s`, seconds.
    pub sigma_s: f64,
    /// Share of the suit force's variance the insole explains (0..1).
    pub r2: f64,
}

/// Residual sum of squares of `y ≈ a x + b`.
fn rss_1(x: &[f64], y: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let (mx, my) = (x.iter().sum::<f64>() / n, y.iter().sum::<f64>() / n);
    let (mut sxx, mut sxy, mut syy) = (0.0, 0.0, 0.0);
    for (a, b) in x.iter().zip(y) {
        let (dx, dy) = (a - mx, b - my);
        sxx += dx * dx;
        sxy += dx * dy;
        syy += dy * dy;
    }
    let rss = if sxx > 0.0 {
        syy - sxy * sxy / sxx
    } else {
        syy
    };
    (rss.max(0.0), syy)
}

/// Effective number of independent residuals over `duration_s` under the
/// common low-pass of standard deviation `sigma_s`.
fn independent(duration_s: f64, sigma_s: f64) -> f64 {
    duration_s / (2.0 * std::f64::consts::PI.sqrt() * sigma_s)
}

/// One insole's force (rows `t`, device seconds; low-passed, NaN where missing)
/// against the suit's over the device-time `window`, shifts within ±`span_ms`.
pub fn match_one(
    suit: &SuitForce,
    t: &[f64],
    force: &[f32],
    window: (f64, f64),
    model: &ClockModel,
    span_ms: i32,
) -> Option<Match> {
    let lo = t.partition_point(|x| *x < window.0);
    let hi = t.partition_point(|x| *x <= window.1);
    let span = f64::from(span_ms) * STEP_S;
    let rows: Vec<usize> = (lo..hi)
        .filter(|&i| {
            force[i].is_finite() && {
                let s = model.to_suit(t[i]);
                suit.at(s - span).is_some() && suit.at(s + span).is_some()
            }
        })
        .collect();
    if rows.len() < 20 {
        return None;
    }
    let x: Vec<f64> = rows.iter().map(|&i| f64::from(force[i])).collect();
    let times: Vec<f64> = rows.iter().map(|&i| model.to_suit(t[i])).collect();
    let mut costs = Vec::with_capacity((2 * span_ms + 1) as usize);
    let mut tss = 0.0;
    for k in -span_ms..=span_ms {
        let lag = f64::from(k) * STEP_S;
        let y: Vec<f64> = times
            .iter()
            .map(|s| suit.at(s + lag).unwrap_or(0.0))
            .collect();
        let (rss, syy) = rss_1(&x, &y);
        costs.push(rss);
        tss = f64::max(tss, syy);
    }
    let (best, _) = costs.iter().enumerate().min_by(|a, b| a.1.total_cmp(b.1))?;
    if best == 0 || best + 1 == costs.len() {
        return None;
    }
    let (cm, c0, cp) = (costs[best - 1], costs[best], costs[best + 1]);
    let curvature = (cm - 2.0 * c0 + cp) / (STEP_S * STEP_S);
    if curvature <= 0.0 || tss <= 0.0 {
        return None;
    }
    let offset = 0.5 * STEP_S * (cm - cp) / (cm - 2.0 * c0 + cp);
    let lag = f64::from(best as i32 - span_ms) * STEP_S + offset;
    let dof = (independent(window.1 - window.0, suit.sigma_s) - 2.0).max(1.0);
    let sigma = (2.0 * (c0 / dof) / curvature).sqrt();
    Some(Match {
        lag_s: lag,
        sigma_s: sigma,
        r2: 1.0 - c0 / tss,
    })
}

/// One insole's side of a window match: rows, low-passed force and clock.
pub struct Side<'a> {
    pub t: &'a [f64],
    pub force: &'a [f32],
    pub model: ClockModel,
}

impl Side<'_> {
    /// The force at suit time `s`, linear between rows, if both rows are there.
    fn at(&self, s: f64) -> Option<f64> {
        let d = self.model.from_suit(s);
        let j = self.t.partition_point(|x| *x <= d);
        if j == 0 || j >= self.t.len() {
            return None;
        }
        let (t0, t1) = (self.t[j - 1], self.t[j]);
        if t1 - t0 > 0.025 {
            return None;
        }
        let (a, b) = (f64::from(self.force[j - 1]), f64::from(self.force[j]));
        let v = a + (b - a) * (d - t0) / (t1 - t0);
        v.is_finite().then_some(v)
    }
}

/// Both insoles' forces, summed with a gain each, against the suit's over the
/// suit-time `window`, each insole shifted within ±`span_ms`. Walking loads
/// the feet in turn, so both shifts are determined; where the feet load alike
/// (standing, jumping) only their mean is, and the errors say so.
pub fn match_both(
    suit: &SuitForce,
    sides: [&Side<'_>; 2],
    window: (f64, f64),
    span_ms: i32,
) -> Option<[Match; 2]> {
    const GRID_S: f64 = 0.01;
    let n = ((window.1 - window.0) / GRID_S).floor() as usize;
    let shifts: Vec<f64> = (-span_ms..=span_ms)
        .map(|k| f64::from(k) * STEP_S)
        .collect();
    let m = shifts.len();
    let mut y = Vec::with_capacity(n);
    // Per side, per shift, the force at each kept point.
    let mut x: [Vec<Vec<f64>>; 2] = [
        vec![Vec::with_capacity(n); m],
        vec![Vec::with_capacity(n); m],
    ];
    'points: for k in 0..n {
        let s = window.0 + (k as f64 + 0.5) * GRID_S;
        let Some(ys) = suit.at(s) else { continue };
        let mut row: [Vec<f64>; 2] = [Vec::with_capacity(m), Vec::with_capacity(m)];
        for side in 0..2 {
            for d in &shifts {
                match sides[side].at(s - d) {
                    Some(v) => row[side].push(v),
                    None => continue 'points,
                }
            }
        }
        y.push(ys);
        for side in 0..2 {
            for (j, v) in row[side].iter().enumerate() {
                x[side][j].push(*v);
            }
        }
    }
    let points = y.len();
    if points < 100 {
        return None;
    }
    let np = points as f64;
    let my = y.iter().sum::<f64>() / np;
    let yc: Vec<f64> = y.iter().map(|v| v - my).collect();
    let syy: f64 = yc.iter().map(|v| v * v).sum();
    if syy <= 0.0 {
        return None;
    }
    let centred = |v: &Vec<f64>| -> Vec<f64> {
        let mean = v.iter().sum::<f64>() / np;
        v.iter().map(|a| a - mean).collect()
    };
    let xc: [Vec<Vec<f64>>; 2] = [0, 1].map(|s| x[s].iter().map(centred).collect());
    let dot = |a: &[f64], b: &[f64]| a.iter().zip(b).map(|(p, q)| p * q).sum::<f64>();
    let own: [Vec<(f64, f64)>; 2] =
        [0, 1].map(|s| xc[s].iter().map(|v| (dot(v, v), dot(v, &yc))).collect());
    let mut rss = vec![vec![f64::INFINITY; m]; m];
    for i in 0..m {
        for j in 0..m {
            let (a, ay) = own[0][i];
            let (b, by) = own[1][j];
            let ab = dot(&xc[0][i], &xc[1][j]);
            let det = a * b - ab * ab;
            if det <= 1e-12 * a * b {
                continue;
            }
            // The explained sum of squares of the two-regressor fit.
            let explained = (b * ay * ay - 2.0 * ab * ay * by + a * by * by) / det;
            rss[i][j] = (syy - explained).max(0.0);
        }
    }
    let (mut bi, mut bj) = (0, 0);
    for i in 0..m {
        for j in 0..m {
            if rss[i][j] < rss[bi][bj] {
                (bi, bj) = (i, j);
            }
        }
    }
    if bi == 0 || bj == 0 || bi + 1 == m || bj + 1 == m {
        return None;
    }
    let c = |di: isize, dj: isize| rss[(bi as isize + di) as usize][(bj as isize + dj) as usize];
    let h = STEP_S * STEP_S;
    let hxx = (c(1, 0) - 2.0 * c(0, 0) + c(-1, 0)) / h;
    let hyy = (c(0, 1) - 2.0 * c(0, 0) + c(0, -1)) / h;
    let hxy = (c(1, 1) - c(1, -1) - c(-1, 1) + c(-1, -1)) / (4.0 * h);
    let gx = (c(1, 0) - c(-1, 0)) / (2.0 * STEP_S);
    let gy = (c(0, 1) - c(0, -1)) / (2.0 * STEP_S);
    let det = hxx * hyy - hxy * hxy;
    if !(det > 0.0 && hxx > 0.0) {
        return None;
    }
    // Newton's step to the quadratic's minimum, kept within the grid cell.
    let step = [
        (-(hyy * gx - hxy * gy) / det).clamp(-STEP_S, STEP_S),
        (-(hxx * gy - hxy * gx) / det).clamp(-STEP_S, STEP_S),
    ];
    let dof = (independent(window.1 - window.0, suit.sigma_s) - 3.0).max(1.0);
    let s2 = c(0, 0) / dof;
    let var = [2.0 * s2 * hyy / det, 2.0 * s2 * hxx / det];
    let r2 = 1.0 - c(0, 0) / syy;
    let lag = [shifts[bi] + step[0], shifts[bj] + step[1]];
    Some([0, 1].map(|s| Match {
        lag_s: lag[s],
        sigma_s: var[s].max(0.0).sqrt(),
        r2,
    }))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A suit force of a jump-like pattern at 240 Hz.
    fn suit_of(f: impl Fn(f64) -> f64) -> SuitForce {
        SuitForce {
            t0_s: 0.0,
            rate_hz: 240.0,
            values: (0..2400).map(|i| f(i as f64 / 240.0)).collect(),
            valid: vec![true; 2400],
            source: crate::force::AccelerationSource::CentreOfMass,
            sigma_s: 0.015,
        }
    }

    fn bump(t: f64, at: f64, width: f64) -> f64 {
        (-((t - at) / width).powi(2)).exp()
    }

    #[test]
    fn one_insole_at_a_jump_finds_a_sub_millisecond_shift_whatever_its_gain() {
        let force =
            |t: f64| 1.0 + 1.5 * bump(t, 4.7, 0.08) - bump(t, 5.0, 0.12) + bump(t, 5.3, 0.05);
        let suit = suit_of(force);
        // The insole reads 0.4 x the force plus 20 N; its clock is 6.3 ms late.
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let f: Vec<f32> = t
            .iter()
            .map(|x| (20.0 + 0.4 * 700.0 * force(x + 0.0063)) as f32)
            .collect();
        let model = ClockModel {
            offset_s: 0.0,
            drift_ppm: 0.0,
        };
        let m = match_one(&suit, &t, &f, (4.2, 5.8), &model, 30).unwrap();
        assert!((m.lag_s - 0.0063).abs() < 2e-4, "{m:?}");
        assert!(m.r2 > 0.999);
    }

    #[test]
    fn both_insoles_over_a_window_find_their_own_shifts() {
        // Feet loaded in turn (0.5 s steps), the suit sees their sum.
        let foot = |t: f64, phase: f64| {
            let x = ((t + phase) * 1.0).rem_euclid(1.0);
            if x < 0.6 {
                (std::f64::consts::PI * x / 0.6).sin().powf(0.7)
            } else {
                0.0
            }
        };
        let suit = suit_of(|t| 0.6 * foot(t, 0.0) + 0.6 * foot(t, 0.5));
        let t: Vec<f64> = (0..1000).map(|i| i as f64 * 0.01).collect();
        let left: Vec<f32> = t
            .iter()
            .map(|x| (300.0 * foot(x + 0.0021, 0.0)) as f32)
            .collect();
        let right: Vec<f32> = t
            .iter()
            .map(|x| (250.0 * foot(x - 0.0034, 0.5)) as f32)
            .collect();
        let model = ClockModel {
            offset_s: 0.0,
            drift_ppm: 0.0,
        };
        let sides = [
            Side {
                t: &t,
                force: &left,
                model,
            },
            Side {
                t: &t,
                force: &right,
                model,
            },
        ];
        let [l, r] = match_both(&suit, [&sides[0], &sides[1]], (2.0, 4.0), 6).unwrap();
        assert!((l.lag_s - 0.0021).abs() < 3e-4, "{l:?}");
        assert!((r.lag_s + 0.0034).abs() < 3e-4, "{r:?}");
    }
}
