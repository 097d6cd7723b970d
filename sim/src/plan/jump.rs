//! The sync jump: an in-place double-leg jump with its countermovement,
//! ballistic flight and landing, timed in [`JumpTiming`].

use glam::Vec2;
use rand::Rng;
use underfoot_drivers::Side;

use super::G;
use super::builder::{PlanBuilder, STAND_ELBOW};
use super::oscillation::Oscillation;
use super::types::{JumpTiming, Swing};

impl PlanBuilder<'_> {
    /// One in-place double-leg jump of `height_m` (centre-of-mass rise in flight).
    pub fn jump(&mut self, height_m: f64, rng: &mut impl Rng) {
        let t0 = self.t;
        let z_stand = self.stand_z(self.ground);
        let dip = 0.14 + rng.random_range(0.0..0.04);
        let v0 = (2.0 * G * height_m).sqrt();
        let t_low = t0 + 0.6 + rng.random_range(0.0..0.1);
        let t_to = t_low + 0.25;
        let t_land = t_to + 2.0 * v0 / G;
        let t_absorb = t_land + 0.13;
        let t_end = t_land + 0.75;
        let rise = 0.05;
        let knots = vec![
            [t0, 0.0, 0.0, 0.0],
            [t0 + 0.35, -dip / 2.0, -0.7, 0.0],
            [t_low, -dip, 0.0, 1.0 * G],
            [t_to, rise, v0, -G],
            [t_land, rise, -v0, -G],
            [t_absorb, -0.8 * dip, 0.0, 1.2 * G],
            [t_end, 0.0, 0.0, 0.0],
        ];
        self.oscillations.push(Oscillation::Jump { knots });
        let drift = Vec2::new(rng.random_range(-0.02..0.02), rng.random_range(-0.02..0.02));
        let landing_centre = self.centre + drift;
        for side in Side::BOTH {
            self.lift(side, t_to - 0.16, t_to, -0.5);
            let (heel, yaw) = self.foothold(side, landing_centre, self.ground);
            self.land(
                side,
                t_land,
                t_land + 0.1,
                -0.35,
                heel,
                yaw,
                Swing::Ballistic,
            );
        }
        let k = &mut self.keys;
        k.lean
            .extend([(t_low, 0.35), (t_to, 0.05), (t_absorb, 0.3), (t_end, 0.0)]);
        k.arm_forward
            .extend([(t_low, -0.6), (t_to, 1.2), (t_land, 0.5), (t_end, 0.0)]);
        k.elbow
            .extend([(t_low, 0.3), (t_to, 0.5), (t_end, STAND_ELBOW)]);
        let (u0, v0c) = (f64::from(self.centre.x), f64::from(self.centre.y));
        k.u.extend([
            (t_low, u0 - 0.03),
            (t_to, u0),
            (t_land, f64::from(landing_centre.x)),
        ]);
        k.v.extend([(t_to, v0c), (t_land, f64::from(landing_centre.y))]);
        k.z.push((t_end, z_stand));
        self.centre = landing_centre;
        self.t = t_end;
        self.stand_keys(t_end);
        self.jumps.push(JumpTiming {
            start_s: t0,
            takeoff_s: t_to,
            landing_s: t_land,
            end_s: t_end,
        });
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::session::session_subjects;

    #[test]
    fn a_jump_flies_for_twice_its_take_off_speed_over_g_with_both_feet_off() {
        let subject = &session_subjects(1, 3)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        let mut b = PlanBuilder::new(subject, 0.0, Vec2::ZERO, 0.0, 0.0);
        b.stand(1.0, &mut rng);
        let height = 0.15;
        b.jump(height, &mut rng);
        b.stand(1.0, &mut rng);
        let plan = b.finish();
        let j = &plan.jumps[0];
        // v0 = sqrt(2 g h) = 1.7155 m/s, in the air 2 v0 / g = 0.350 s.
        let v0 = (2.0 * G * height).sqrt();
        assert!((j.landing_s - j.takeoff_s - 2.0 * v0 / G).abs() < 1e-12);
        assert_eq!(j.start_s, 1.0);
        // The countermovement: 0.6 to 0.7 s down, 0.25 s up.
        let prep = j.takeoff_s - j.start_s;
        assert!((0.85..0.95).contains(&prep), "{prep}");
        assert!((j.end_s - j.landing_s - 0.75).abs() < 1e-12);
        for side in Side::BOTH {
            let st = plan.stances(side);
            assert_eq!(st.len(), 2);
            assert_eq!(st[0].t_off, j.takeoff_s);
            assert_eq!(st[1].t_on, j.landing_s);
            assert_eq!(st[1].swing_in, Swing::Ballistic);
        }
        let mid = 0.5 * (j.takeoff_s + j.landing_s);
        assert!(!plan.supported(mid));
        assert!(plan.supported(j.takeoff_s - 0.01) && plan.supported(j.landing_s + 0.01));
        // At the apex the centre of mass is 5 cm (the take-off extension) plus
        // the jump's height above standing, at rest.
        let (z, v, a) = plan.oscillations[0].eval(mid);
        assert!((z - (0.05 + height)).abs() < 1e-9, "{z}");
        assert!(v.abs() < 1e-9 && (a + G).abs() < 1e-12);
    }
}
