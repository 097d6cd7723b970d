//! The centre of mass's vertical motion and the total vertical ground reaction
//! force that drives it.
//!
//! The force is the primary quantity: `F = m (g + a_z)` holds by construction
//! because the height is integrated from the force. While the body is supported,
//! the force is whatever makes the centre of mass track the plan's reference (a
//! stiff PD law on top of the reference's own acceleration, never pulling); in
//! flight it is exactly zero and the centre of mass is ballistic.

use crate::plan::{G, Plan};

/// Integration step, seconds: ten times the suit's rate.
pub const STEP_S: f64 = 1.0 / 2400.0;

const STIFFNESS_HZ: f64 = 4.0;
const DAMPING_RATIO: f64 = 0.9;
const MAX_CORRECTION: f64 = 1.0 * G;

/// The integrated vertical motion over a time range, evaluable at any instant.
#[derive(Clone, Debug)]
pub struct Vertical {
    t0: f64,
    mass_kg: f64,
    z: Vec<f64>,
    v: Vec<f64>,
    force_n: Vec<f64>,
}

impl Vertical {
    /// Integrates from `t0` to `t1` (seconds). `com_above_pelvis_m` turns the plan's
    /// pelvis heights into centre-of-mass heights.
    pub fn integrate(
        plan: &Plan,
        mass_kg: f64,
        com_above_pelvis_m: f64,
        t0: f64,
        t1: f64,
    ) -> Vertical {
        let n = ((t1 - t0) / STEP_S).ceil() as usize + 2;
        let reference = |t: f64| {
            let (mut z, mut v, mut a) = plan.pelvis_z3(t);
            for o in &plan.oscillations {
                let (oz, ov, oa) = o.eval(t);
                z += oz;
                v += ov;
                a += oa;
            }
            (z + com_above_pelvis_m, v, a)
        };
        let w = 2.0 * std::f64::consts::PI * STIFFNESS_HZ;
        let (kp, kd) = (w * w, 2.0 * DAMPING_RATIO * w);
        let (mut z, mut v, _) = reference(t0);
        let mut out = Vertical {
            t0,
            mass_kg,
            z: Vec::with_capacity(n),
            v: Vec::with_capacity(n),
            force_n: Vec::with_capacity(n),
        };
        for i in 0..n {
            let t = t0 + i as f64 * STEP_S;
            let (zr, vr, ar) = reference(t);
            let f = if plan.supported(t) {
                // The correction is bounded: a late landing is absorbed over a few
                // tens of milliseconds, as legs do, not by an impulse.
                let correction =
                    (kp * (zr - z) + kd * (vr - v)).clamp(-MAX_CORRECTION, MAX_CORRECTION);
                (mass_kg * (G + ar + correction)).max(0.0)
            } else {
                0.0
            };
            out.z.push(z);
            out.v.push(v);
            out.force_n.push(f);
            // Exact for the stored force held over [t, t + dt): a semi-implicit
            // Euler step would put the motion half a step (0.2 ms) ahead of
            // the force that causes it, which a force-based sync measures.
            let a = f / mass_kg - G;
            z += (v + 0.5 * a * STEP_S) * STEP_S;
            v += a * STEP_S;
        }
        out
    }

    fn locate(&self, t: f64) -> (usize, f64) {
        let x = ((t - self.t0) / STEP_S).max(0.0);
        let i = (x.floor() as usize).min(self.z.len() - 2);
        (i, (x - i as f64).min(1.0))
    }

    /// Centre-of-mass height, metres.
    pub fn com_z(&self, t: f64) -> f64 {
        let (i, s) = self.locate(t);
        // Exact for the piecewise-constant force of the integrator.
        let a = self.force_n[i] / self.mass_kg - G;
        let tau = s * STEP_S;
        self.z[i] + (self.v[i] + 0.5 * a * tau) * tau
    }

    /// Total vertical ground reaction force (feet and chair), newtons.
    pub fn force_n(&self, t: f64) -> f64 {
        let (i, _) = self.locate(t);
        self.force_n[i]
    }

    pub fn mass_kg(&self) -> f64 {
        self.mass_kg
    }
}
