//! The plan's builder: its state between phases, the keyframes it collects,
//! the footholds it opens and closes, and [`PlanBuilder::finish`], which turns
//! them into a [`Plan`] within the legs' reach.

use glam::{Vec2, Vec3};
use underfoot_drivers::{Segment, Side};

use super::FOREVER_S;
use super::oscillation::Oscillation;
use super::reach::{reach_limited, smooth_below};
use super::types::{JumpTiming, Plan, Stance, Swing, Terrain, side_index};
use crate::anthropometry::SimSubject;
use crate::curve::Curve;

/// A foothold being built: open until the foot lifts.
#[derive(Clone, Debug)]
pub(super) struct Open {
    pub(super) t_on: f64,
    pub(super) t_flat: f64,
    pub(super) pitch_on: f32,
    pub(super) heel: Vec3,
    pub(super) yaw: f32,
    pub(super) swing_in: Swing,
}

impl Open {
    const STANDING: Open = Open {
        t_on: -FOREVER_S,
        t_flat: -FOREVER_S,
        pitch_on: 0.0,
        heel: Vec3::ZERO,
        yaw: 0.0,
        swing_in: Swing::STEP,
    };
}

/// Builds a [`Plan`] phase by phase. Every phase starts and ends standing.
pub struct PlanBuilder<'a> {
    pub(super) subject: &'a SimSubject,
    pub(super) t: f64,
    pub(super) facing: f32,
    pub(super) origin: Vec2,
    /// Standing centre between the ankles, take frame (u, v).
    pub(super) centre: Vec2,
    pub(super) ground: f32,
    pub(super) open: [Open; 2],
    pub(super) done: [Vec<Stance>; 2],
    pub(super) terrain: Terrain,
    pub(super) keys: Keys,
    pub(super) oscillations: Vec<Oscillation>,
    pub(super) jumps: Vec<JumpTiming>,
    pub(super) activity: (f64, f64),
}

#[derive(Default)]
pub(super) struct Keys {
    pub(super) u: Vec<(f64, f64)>,
    pub(super) v: Vec<(f64, f64)>,
    pub(super) z: Vec<(f64, f64)>,
    pub(super) ground: Vec<(f64, f64)>,
    pub(super) lean: Vec<(f64, f64)>,
    pub(super) arm_forward: Vec<(f64, f64)>,
    pub(super) arm_gain: Vec<(f64, f64)>,
    pub(super) elbow: Vec<(f64, f64)>,
    pub(super) chair: Vec<(f64, f64)>,
    pub(super) bias: Vec<(f64, f64)>,
}

/// Standing posture values of the keyframed channels.
pub(super) const STAND_ELBOW: f64 = 0.15;
pub(super) const TOE_OUT: f32 = 0.08;

impl<'a> PlanBuilder<'a> {
    /// Starts standing at time `t0` at `origin` facing `facing_rad`, on ground of
    /// height `ground_m`.
    pub fn new(
        subject: &'a SimSubject,
        t0: f64,
        origin: Vec2,
        facing_rad: f32,
        ground_m: f32,
    ) -> Self {
        let mut b = PlanBuilder {
            subject,
            t: t0,
            facing: facing_rad,
            origin,
            centre: Vec2::ZERO,
            ground: ground_m,
            // Both feet stand from the far past; their footholds are set below.
            open: [Open::STANDING, Open::STANDING],
            done: [Vec::new(), Vec::new()],
            terrain: Terrain {
                origin_m: origin,
                axis: Vec2::new(facing_rad.cos(), facing_rad.sin()),
                base_m: ground_m,
                breaks: Vec::new(),
            },
            keys: Keys::default(),
            oscillations: Vec::new(),
            jumps: Vec::new(),
            activity: (t0, t0),
        };
        for side in Side::BOTH {
            let (heel, yaw) = b.foothold(side, b.centre, b.ground);
            let o = &mut b.open[side_index(side)];
            o.heel = heel;
            o.yaw = yaw;
        }
        b.stand_keys(-FOREVER_S);
        b.stand_keys(t0);
        b
    }

    pub fn time(&self) -> f64 {
        self.t
    }

    pub(super) fn half_width(&self) -> f32 {
        self.subject.skeleton.offsets_m[Segment::LeftUpperLeg.index()]
            .y
            .abs()
            + 0.015
    }

    pub(super) fn leg_m(&self) -> f32 {
        self.subject.leg_m()
    }

    /// Pelvis height of quiet standing on ground of height `ground`: knees nearly straight.
    pub(super) fn stand_z(&self, ground: f32) -> f64 {
        f64::from(ground + 0.99 * self.leg_m() + self.subject.foot.ankle_height_m)
    }

    pub(super) fn world(&self, p: Vec2) -> Vec2 {
        let (s, c) = self.facing.sin_cos();
        self.origin + Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
    }

    /// Heel point and yaw of a flat foot whose ankle stands at `ankle` (take frame).
    pub(super) fn foothold(&self, side: Side, centre: Vec2, ground: f32) -> (Vec3, f32) {
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        let ankle = self.world(centre + Vec2::new(0.0, sign * self.half_width()));
        let yaw = self.facing + sign * TOE_OUT;
        let back = Vec2::new(yaw.cos(), yaw.sin()) * self.subject.foot.heel_back_m;
        let heel = ankle - back;
        (Vec3::new(heel.x, heel.y, ground), yaw)
    }

    pub(super) fn stand_keys(&mut self, t: f64) {
        let z = self.stand_z(self.ground);
        let k = &mut self.keys;
        k.u.push((t, f64::from(self.centre.x)));
        k.v.push((t, f64::from(self.centre.y)));
        k.z.push((t, z));
        k.ground.push((t, f64::from(self.ground)));
        k.lean.push((t, 0.0));
        k.arm_forward.push((t, 0.0));
        k.arm_gain.push((t, 0.0));
        k.elbow.push((t, STAND_ELBOW));
        k.chair.push((t, 0.0));
        k.bias.push((t, 0.5));
    }

    pub(super) fn lift(&mut self, side: Side, t_heel_off: f64, t_off: f64, pitch_off: f32) {
        let i = side_index(side);
        let o = self.open[i].clone();
        let t_heel_off = t_heel_off.max(o.t_flat).min(t_off);
        self.done[i].push(Stance {
            t_on: o.t_on,
            t_flat: o.t_flat,
            t_heel_off,
            t_off,
            pitch_on_rad: o.pitch_on,
            pitch_off_rad: if t_off > t_heel_off { pitch_off } else { 0.0 },
            heel_m: o.heel,
            yaw_rad: o.yaw,
            swing_in: o.swing_in,
        });
    }

    #[allow(clippy::too_many_arguments)]
    pub(super) fn land(
        &mut self,
        side: Side,
        t_on: f64,
        t_flat: f64,
        pitch_on: f32,
        heel: Vec3,
        yaw: f32,
        swing_in: Swing,
    ) {
        self.open[side_index(side)] = Open {
            t_on,
            t_flat: t_flat.max(t_on),
            pitch_on: if t_flat > t_on { pitch_on } else { 0.0 },
            heel,
            yaw,
            swing_in,
        };
    }

    /// Marks the activity proper (what the dataset keeps after trimming).
    pub fn mark_activity(&mut self, start: f64, end: f64) {
        self.activity = (start, end);
    }

    pub fn finish(mut self) -> Plan {
        let t_end = self.t;
        for side in Side::BOTH {
            self.lift(side, FOREVER_S, FOREVER_S, 0.0);
        }
        self.stand_keys(t_end + 1.0);
        let sorted = |mut v: Vec<(f64, f64)>| {
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            Curve::new(v)
        };
        let keys = std::mem::take(&mut self.keys);
        let mut plan = Plan {
            feet: self.done,
            terrain: self.terrain,
            facing_rad: self.facing,
            origin_m: self.origin,
            pelvis_u: sorted(keys.u),
            pelvis_v: sorted(keys.v),
            ground_z: sorted(keys.ground),
            pelvis_offset: Curve::default(),
            pelvis_offset_keys: Vec::new(),
            oscillations: self.oscillations,
            lean: sorted(keys.lean),
            arm_forward: sorted(keys.arm_forward),
            arm_gain: sorted(keys.arm_gain),
            elbow: sorted(keys.elbow),
            chair: sorted(keys.chair),
            left_bias: sorted(keys.bias),
            jumps: self.jumps,
            activity_s: self.activity,
        };
        let absolute = reach_limited(&plan, self.subject, keys.z);
        plan.pelvis_offset_keys = absolute
            .iter()
            .map(|&(t, z)| (t, z - plan.ground_z.at(t)))
            .collect();
        plan.pelvis_offset = smooth_below(&plan.pelvis_offset_keys);
        plan
    }
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::session::session_subjects;

    #[test]
    fn a_standing_plan_puts_the_feet_beside_the_centre_and_the_hips_over_them() {
        let subject = &session_subjects(1, 2)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(1);
        let (origin, facing, ground) = (Vec2::new(1.0, 0.5), 0.3f32, 0.1f32);
        let mut b = PlanBuilder::new(subject, 0.0, origin, facing, ground);
        b.stand(3.0, &mut rng);
        assert_eq!(b.time(), 3.0);
        b.mark_activity(1.0, 2.0);
        let plan = b.finish();
        assert_eq!(plan.activity_s, (1.0, 2.0));
        let half_width = subject.skeleton.offsets_m[Segment::LeftUpperLeg.index()]
            .y
            .abs()
            + 0.015;
        for (side, sign) in [(Side::Left, 1.0f32), (Side::Right, -1.0)] {
            // One stance from the far past to the far future.
            let st = plan.stances(side);
            assert_eq!(st.len(), 1);
            assert_eq!((st[0].t_on, st[0].t_off), (-FOREVER_S, FOREVER_S));
            // The ankle half a hip width to the side, the heel behind it along
            // the foot, toed out by 0.08 rad.
            let (s, c) = facing.sin_cos();
            let ankle = origin + Vec2::new(-s, c) * sign * half_width;
            let yaw = facing + sign * 0.08;
            let heel = ankle - Vec2::new(yaw.cos(), yaw.sin()) * subject.foot.heel_back_m;
            assert!((st[0].heel_m.truncate() - heel).length() < 1e-6, "{side:?}");
            assert_eq!(st[0].heel_m.z, ground);
            assert!((st[0].yaw_rad - yaw).abs() < 1e-6);
        }
        // Knees nearly straight: 99 % of the leg above the ankles.
        let z = f64::from(ground + 0.99 * subject.leg_m() + subject.foot.ankle_height_m);
        for t in [-10.0, 0.0, 1.5, 3.0, 10.0] {
            assert!(
                (plan.pelvis_z(t) - z).abs() < 1e-9,
                "t {t}: {}",
                plan.pelvis_z(t)
            );
            assert!(plan.supported(t));
        }
        // Postural sway: within 8 mm of the centre.
        assert!((plan.pelvis_xy(1.5) - origin).length() <= 0.008 + 1e-6);
        assert!(plan.oscillations.is_empty() && plan.jumps.is_empty());
    }
}
