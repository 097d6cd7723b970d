//! Analytic vertical motions of the centre of mass added to its mean height
//! (walking's inverted pendulum, running's and hopping's bounce, a sync jump),
//! each with its exact velocity and acceleration.

use super::G;
use crate::curve::Curve;

/// An analytic vertical motion of the centre of mass added to the mean height:
/// value, velocity and acceleration are known exactly.
#[derive(Clone, Debug)]
pub enum Oscillation {
    /// Walking: the inverted pendulum, highest at mid-stance and lowest in double
    /// support, `amplitude * cos(2 pi (t - t_mid) / period)` with `t_mid` a
    /// mid-stance instant.
    Walk {
        amplitude_m: f64,
        period_s: f64,
        t_mid: f64,
        ramp: Curve,
    },
    /// Running or hopping: stance of `stance_s` with a half-sine force, ballistic
    /// flight of `period_s - stance_s`; `t_on` is a touchdown instant.
    Bounce {
        period_s: f64,
        stance_s: f64,
        t_on: f64,
        ramp: Curve,
    },
    /// A sync jump: quintic pieces through (time, height, velocity, acceleration)
    /// knots with a ballistic flight between `knots[3]` and `knots[4]`.
    Jump { knots: Vec<[f64; 4]> },
}

impl Oscillation {
    /// Height offset, velocity and acceleration at `t`.
    pub fn eval(&self, t: f64) -> (f64, f64, f64) {
        match self {
            Oscillation::Walk {
                amplitude_m,
                period_s,
                t_mid,
                ramp,
            } => {
                let w = 2.0 * std::f64::consts::PI / period_s;
                let x = w * (t - t_mid);
                let (z, v, a) = (
                    amplitude_m * x.cos(),
                    -amplitude_m * w * x.sin(),
                    -amplitude_m * w * w * x.cos(),
                );
                ramped(ramp, t, (z, v, a))
            }
            Oscillation::Bounce {
                period_s,
                stance_s,
                t_on,
                ramp,
            } => {
                let (p, ts) = (*period_s, *stance_s);
                let tf = (p - ts).max(0.0);
                let v0 = G * tf / 2.0;
                let c = G * p * std::f64::consts::PI / (2.0 * ts);
                let tau = (t - t_on).rem_euclid(p);
                let k = ts / std::f64::consts::PI;
                let zva = if tau < ts {
                    let s = tau / k;
                    (
                        -v0 * tau - G * tau * tau / 2.0 + c * (k * tau - k * k * s.sin()),
                        -v0 - G * tau + c * k * (1.0 - s.cos()),
                        -G + c * s.sin(),
                    )
                } else {
                    let f = tau - ts;
                    (v0 * f - G * f * f / 2.0, v0 - G * f, -G)
                };
                ramped(ramp, t, zva)
            }
            Oscillation::Jump { knots } => {
                if t <= knots[0][0] || t >= knots[knots.len() - 1][0] {
                    return (0.0, 0.0, 0.0);
                }
                let i = knots.partition_point(|k| k[0] <= t) - 1;
                let (k0, k1) = (knots[i], knots[i + 1]);
                if i == 3 {
                    let f = t - k0[0];
                    return (k0[1] + k0[2] * f - G * f * f / 2.0, k0[2] - G * f, -G);
                }
                quintic(k0, k1, t)
            }
        }
    }
}

fn ramped(ramp: &Curve, t: f64, (z, v, a): (f64, f64, f64)) -> (f64, f64, f64) {
    let (r, r1, r2) = ramp.eval3(t);
    (r * z, r1 * z + r * v, r2 * z + 2.0 * r1 * v + r * a)
}

/// Quintic Hermite between knots (t, z, v, a): value, velocity and acceleration.
fn quintic(k0: [f64; 4], k1: [f64; 4], t: f64) -> (f64, f64, f64) {
    let h = k1[0] - k0[0];
    let s = ((t - k0[0]) / h).clamp(0.0, 1.0);
    // Coefficients of z(s) = sum c_i s^i with derivatives in s scaled by h.
    let (z0, v0, a0) = (k0[1], k0[2] * h, k0[3] * h * h);
    let (z1, v1, a1) = (k1[1], k1[2] * h, k1[3] * h * h);
    let c0 = z0;
    let c1 = v0;
    let c2 = a0 / 2.0;
    let c3 = 10.0 * (z1 - z0) - 6.0 * v0 - 4.0 * v1 - 1.5 * a0 + 0.5 * a1;
    let c4 = -15.0 * (z1 - z0) + 8.0 * v0 + 7.0 * v1 + 1.5 * a0 - a1;
    let c5 = 6.0 * (z1 - z0) - 3.0 * v0 - 3.0 * v1 - 0.5 * a0 + 0.5 * a1;
    let z = c0 + s * (c1 + s * (c2 + s * (c3 + s * (c4 + s * c5))));
    let dz = c1 + s * (2.0 * c2 + s * (3.0 * c3 + s * (4.0 * c4 + s * 5.0 * c5)));
    let ddz = 2.0 * c2 + s * (6.0 * c3 + s * (12.0 * c4 + s * 20.0 * c5));
    (z, dz / h, ddz / (h * h))
}

#[cfg(test)]
mod tests {
    use std::f64::consts::PI;

    use super::*;

    fn close(a: (f64, f64, f64), b: (f64, f64, f64), tol: f64) -> bool {
        (a.0 - b.0).abs() < tol && (a.1 - b.1).abs() < tol && (a.2 - b.2).abs() < tol
    }

    #[test]
    fn a_walk_is_a_cosine_highest_at_mid_stance() {
        let (amp, period) = (0.02, 0.5);
        let w = 2.0 * PI / period;
        let walk = Oscillation::Walk {
            amplitude_m: amp,
            period_s: period,
            t_mid: 3.0,
            ramp: Curve::constant(1.0),
        };
        assert!(close(walk.eval(3.0), (amp, 0.0, -amp * w * w), 1e-12));
        // A quarter period later: level, falling fastest.
        assert!(close(walk.eval(3.125), (0.0, -amp * w, 0.0), 1e-12));
        // Ramped in over 0..1 s (Hermite with flat ends: r = 0.5, r' = 1.5,
        // r'' = 0 half way), the product rule: (r z, r' z + r v, 2 r' v + r a).
        let ramped = Oscillation::Walk {
            amplitude_m: amp,
            period_s: period,
            t_mid: 0.5,
            ramp: Curve::new(vec![(0.0, 0.0), (1.0, 1.0)]),
        };
        assert!(close(
            ramped.eval(0.5),
            (0.5 * amp, 1.5 * amp, -0.5 * amp * w * w),
            1e-12
        ));
    }

    #[test]
    fn a_bounce_lands_and_takes_off_at_the_mean_height_and_flies_ballistically() {
        let (p, ts, t_on) = (0.4, 0.15, 1.0);
        let b = Oscillation::Bounce {
            period_s: p,
            stance_s: ts,
            t_on,
            ramp: Curve::constant(1.0),
        };
        let tf = p - ts;
        let v0 = G * tf / 2.0;
        // Touchdown: no force yet, falling at the flight's speed.
        assert!(close(b.eval(t_on), (0.0, -v0, -G), 1e-9));
        // Mid-stance: lowest (at rest), the half-sine force at its top.
        let mid = b.eval(t_on + ts / 2.0);
        assert!(mid.0 < 0.0 && mid.1.abs() < 1e-9, "{mid:?}");
        assert!((mid.2 - G * (p * PI / (2.0 * ts) - 1.0)).abs() < 1e-9);
        // Take-off: back at the mean height, rising at v0.
        assert!(close(b.eval(t_on + ts - 1e-12), (0.0, v0, -G), 1e-6));
        // Apex of the flight: v0² / 2g up, at rest.
        let apex = b.eval(t_on + ts + tf / 2.0);
        assert!(close(apex, (G * tf * tf / 8.0, 0.0, -G), 1e-9), "{apex:?}");
        // Periodic.
        assert!(close(
            b.eval(t_on + 3.0 * p + 0.05),
            b.eval(t_on + 0.05),
            1e-9
        ));
    }

    #[test]
    fn a_jump_passes_through_its_knots_with_a_ballistic_flight() {
        let (v0, rise) = (1.7, 0.05);
        let t_to = 0.95;
        let t_land = t_to + 2.0 * v0 / G;
        let knots = vec![
            [0.0, 0.0, 0.0, 0.0],
            [0.35, -0.08, -0.7, 0.0],
            [0.7, -0.16, 0.0, G],
            [t_to, rise, v0, -G],
            [t_land, rise, -v0, -G],
            [t_land + 0.13, -0.13, 0.0, 1.2 * G],
            [t_land + 0.75, 0.0, 0.0, 0.0],
        ];
        let jump = Oscillation::Jump {
            knots: knots.clone(),
        };
        for k in &knots[1..knots.len() - 1] {
            assert!(close(jump.eval(k[0]), (k[1], k[2], k[3]), 1e-9), "{k:?}");
        }
        let apex = jump.eval(0.5 * (t_to + t_land));
        assert!(close(apex, (rise + v0 * v0 / (2.0 * G), 0.0, -G), 1e-9));
        assert_eq!(jump.eval(-1.0), (0.0, 0.0, 0.0));
        assert_eq!(jump.eval(t_land + 2.0), (0.0, 0.0, 0.0));
    }

    #[test]
    fn the_quintic_matches_value_velocity_and_acceleration_at_both_knots() {
        let (k0, k1) = ([0.0, 1.0, 2.0, 3.0], [2.0, -1.0, 0.5, -4.0]);
        assert!(close(quintic(k0, k1, 0.0), (1.0, 2.0, 3.0), 1e-9));
        assert!(close(quintic(k0, k1, 2.0), (-1.0, 0.5, -4.0), 1e-9));
    }
}
