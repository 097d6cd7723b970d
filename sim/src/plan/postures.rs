//! Phases that keep both feet where they stand: quiet standing, idling with
//! weight shifts, sitting on a chair and crouching.

use rand::Rng;
use underfoot_drivers::Segment;

use super::builder::{PlanBuilder, STAND_ELBOW};

impl PlanBuilder<'_> {
    /// Quiet standing for `seconds`, with a little postural sway.
    pub fn stand(&mut self, seconds: f64, rng: &mut impl Rng) {
        let t0 = self.t;
        let steps = (seconds / 1.5).floor().max(1.0) as usize;
        for i in 1..steps {
            let t = t0 + seconds * i as f64 / steps as f64;
            self.keys.v.push((
                t,
                f64::from(self.centre.y) + rng.random_range(-0.008..0.008),
            ));
            self.keys
                .bias
                .push((t, 0.5 + rng.random_range(-0.05..0.05)));
        }
        self.t += seconds;
        self.stand_keys(self.t);
    }

    /// Standing with slow weight shifts from one foot to the other.
    pub fn idle(&mut self, seconds: f64, rng: &mut impl Rng) {
        let t0 = self.t;
        let mut t = t0;
        let mut left = rng.random_bool(0.5);
        let w = f64::from(self.half_width());
        while t + 3.0 < t0 + seconds {
            t += rng.random_range(2.5..5.0);
            let shift: f64 = rng.random_range(0.08..0.2);
            let bias = if left { 0.5 + shift } else { 0.5 - shift };
            self.keys.bias.push((t, bias));
            self.keys
                .v
                .push((t, f64::from(self.centre.y) + (bias - 0.5) * 2.0 * w * 0.5));
            self.keys.lean.push((t, rng.random_range(-0.03..0.04)));
            self.keys
                .z
                .push((t, self.stand_z(self.ground) - rng.random_range(0.0..0.01)));
            left = !left;
        }
        self.t = t0 + seconds;
        self.stand_keys(self.t);
    }

    /// Sitting down on a chair and standing up again, repeatedly.
    pub fn sit(&mut self, seconds: f64, rng: &mut impl Rng) {
        let cycle = 9.0;
        let n = (seconds / cycle).floor().max(1.0) as usize;
        let z_stand = self.stand_z(self.ground);
        let thigh = f64::from(self.subject.skeleton.bone_length_m(Segment::LeftLowerLeg));
        // Hip joints of a seated person are about 57 % of their standing height.
        let seat = f64::from(self.ground) + 0.57 * (z_stand - f64::from(self.ground));
        let back = 0.8 * thigh;
        for _ in 0..n {
            let t = self.t;
            let u0 = f64::from(self.centre.x);
            let hold = 3.0 + rng.random_range(-0.5..0.5);
            let k = &mut self.keys;
            k.lean.extend([
                (t + 1.0, 0.55),
                (t + 2.0, 0.15),
                (t + 2.0 + hold, 0.15),
                (t + 2.6 + hold, 0.6),
                (t + 4.0 + hold, 0.0),
            ]);
            k.u.extend([
                (t + 1.2, u0 - 0.5 * back),
                (t + 2.0, u0 - back),
                (t + 2.0 + hold, u0 - back),
                (t + 3.0 + hold, u0 - 0.4 * back),
            ]);
            k.z.extend([
                (t + 1.2, 0.5 * (z_stand + seat)),
                (t + 2.0, seat),
                (t + 2.0 + hold, seat),
                (t + 3.0 + hold, 0.5 * (z_stand + seat)),
            ]);
            k.chair.extend([
                (t + 1.6, 0.0),
                (t + 2.0, 0.78),
                (t + 2.0 + hold, 0.78),
                (t + 2.3 + hold, 0.0),
            ]);
            k.arm_forward.extend([
                (t + 2.0, 0.35),
                (t + 2.0 + hold, 0.35),
                (t + 4.0 + hold, 0.0),
            ]);
            k.elbow.extend([
                (t + 2.0, 0.7),
                (t + 2.0 + hold, 0.7),
                (t + 4.0 + hold, STAND_ELBOW),
            ]);
            self.t = t + 4.0 + hold;
            self.stand_keys(self.t);
            self.t += (cycle - 4.0 - hold).max(1.0);
            self.stand_keys(self.t);
        }
    }

    /// Crouching down, holding, and rising, repeatedly.
    pub fn crouch(&mut self, seconds: f64, rng: &mut impl Rng) {
        let cycle = 7.0;
        let n = (seconds / cycle).floor().max(1.0) as usize;
        let z_stand = self.stand_z(self.ground);
        let low = f64::from(self.ground) + 0.45 * (z_stand - f64::from(self.ground));
        for _ in 0..n {
            let t = self.t;
            let u0 = f64::from(self.centre.x);
            let hold = 3.0 + rng.random_range(-0.5..0.5);
            let k = &mut self.keys;
            k.lean.extend([(t + 1.5, 0.75), (t + 1.5 + hold, 0.75)]);
            k.u.extend([(t + 1.5, u0 - 0.12), (t + 1.5 + hold, u0 - 0.12)]);
            k.z.extend([(t + 1.5, low), (t + 1.5 + hold, low)]);
            k.arm_forward
                .extend([(t + 1.5, 0.9), (t + 1.5 + hold, 0.9)]);
            self.t = t + 3.0 + hold;
            self.stand_keys(self.t);
            self.t += (cycle - 3.0 - hold).max(1.0);
            self.stand_keys(self.t);
        }
    }
}

#[cfg(test)]
mod tests {
    use glam::Vec2;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::plan::Plan;
    use crate::session::session_subjects;

    /// A plan of one posture phase after a second of standing, the time the
    /// phase started and the standing pelvis height (ground at 0).
    fn plan_of(phase: impl FnOnce(&mut PlanBuilder, &mut ChaCha8Rng)) -> (Plan, f64, f64) {
        let subject = &session_subjects(1, 6)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(9);
        let mut b = PlanBuilder::new(subject, 0.0, Vec2::ZERO, 0.0, 0.0);
        b.stand(1.0, &mut rng);
        let t0 = b.time();
        phase(&mut b, &mut rng);
        let z_stand = f64::from(0.99 * subject.leg_m() + subject.foot.ankle_height_m);
        (b.finish(), t0, z_stand)
    }

    #[test]
    fn standing_sways_a_little_and_shares_the_load() {
        let (plan, t0, z) = plan_of(|b, rng| b.stand(12.0, rng));
        for i in 0..=120 {
            let t = t0 + 0.1 * f64::from(i);
            assert!(plan.pelvis_v.at(t).abs() <= 0.008, "{t}");
            assert!((plan.left_bias.at(t) - 0.5).abs() <= 0.05, "{t}");
            assert!((plan.pelvis_z(t) - z).abs() < 1e-9);
        }
    }

    #[test]
    fn idling_shifts_the_weight_from_one_foot_to_the_other() {
        let (plan, t0, _) = plan_of(|b, rng| b.idle(30.0, rng));
        let bias: Vec<f64> = (0..=300)
            .map(|i| plan.left_bias.at(t0 + 0.1 * f64::from(i)))
            .collect();
        // Shifts of 0.08 to 0.2 either way from even.
        assert!(bias.iter().all(|b| (0.3..=0.7).contains(b)));
        assert!(bias.iter().any(|b| *b >= 0.58) && bias.iter().any(|b| *b <= 0.42));
    }

    #[test]
    fn sitting_lowers_the_hips_to_57_percent_onto_a_chair_behind() {
        let subject = &session_subjects(1, 6)[0];
        let (plan, t0, z) = plan_of(|b, rng| b.sit(9.0, rng));
        // The hold is 2.5 to 3.5 s from t0 + 2 s: t0 + 3.25 s is inside it by
        // more than the smoothing's reach (0.5 s erosion, 0.45 s kernel).
        let t = t0 + 3.25;
        assert!(
            (plan.pelvis_z(t) - 0.57 * z).abs() < 1e-9,
            "{}",
            plan.pelvis_z(t)
        );
        assert_eq!(plan.chair.at(t), 0.78);
        assert_eq!(plan.lean.at(t), 0.15);
        let thigh = f64::from(subject.skeleton.bone_length_m(Segment::LeftLowerLeg));
        assert!((plan.pelvis_u.at(t) + 0.8 * thigh).abs() < 1e-9);
        assert_eq!(plan.chair.at(t0 + 9.5), 0.0);
    }

    #[test]
    fn crouching_lowers_the_hips_to_45_percent_leaning_forward() {
        let (plan, t0, z) = plan_of(|b, rng| b.crouch(7.0, rng));
        // The hold is 2.5 to 3.5 s from t0 + 1.5 s.
        let t = t0 + 2.75;
        assert!(
            (plan.pelvis_z(t) - 0.45 * z).abs() < 1e-9,
            "{}",
            plan.pelvis_z(t)
        );
        assert_eq!(plan.lean.at(t), 0.75);
        assert_eq!(plan.arm_forward.at(t), 0.9);
        assert!((plan.pelvis_u.at(t) + 0.12).abs() < 1e-12);
        assert_eq!(plan.chair.at(t), 0.0);
    }
}
