//! What a plan is made of: the footholds of each foot, how a foot swings
//! between them, the ground, the sync jumps' timing and the [`Plan`] itself.

use glam::{Vec2, Vec3};
use underfoot_drivers::Side;

use super::oscillation::Oscillation;
use crate::curve::Curve;

/// One foothold of one foot: from initial contact `t_on` to lift-off `t_off`.
///
/// The foot pitches about the heel while `pitch > 0` (after heel strike, or before a
/// heel-last lift-off) and about the ball while `pitch < 0` (after a forefoot
/// strike, or after heel-off), and is flat between `t_flat` and `t_heel_off`: the
/// contact point that carries the foot never moves.
#[derive(Clone, Debug, PartialEq)]
pub struct Stance {
    pub t_on: f64,
    pub t_flat: f64,
    pub t_heel_off: f64,
    pub t_off: f64,
    pub pitch_on_rad: f32,
    pub pitch_off_rad: f32,
    /// The heel contact point of the flat foot, world metres (Z is the ground there).
    pub heel_m: Vec3,
    /// Heading of the foot, radians about Z.
    pub yaw_rad: f32,
    /// How the foot travels from the previous foothold to this one.
    pub swing_in: Swing,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Swing {
    /// A step: sole clearance `lift_m` above the straight path, highest at the
    /// fraction `peak` of the swing; the height change between footholds happens
    /// over the fraction window `rise` (early when climbing, late when descending).
    Step {
        lift_m: f32,
        peak: f32,
        rise: (f32, f32),
    },
    /// The foot is carried off the ground behind the pelvis (the free leg of a hop).
    Carried { back_m: f32, up_m: f32 },
    /// The foot flies with the body, in free fall (a double-leg jump): what makes
    /// an accelerometer in the insole read about 0 g.
    Ballistic,
}

impl Swing {
    pub const STEP: Swing = Swing::Step {
        lift_m: 0.06,
        peak: 0.5,
        rise: (0.0, 1.0),
    };
}

/// The ground: flat at height 0 except along the travel axis of a take, where
/// stairs and obstacles are intervals of constant height.
#[derive(Clone, Debug, PartialEq)]
pub struct Terrain {
    pub origin_m: Vec2,
    /// Unit vector of the travel axis, world XY.
    pub axis: Vec2,
    /// Height before the first breakpoint, metres.
    pub base_m: f32,
    /// (along-axis position, height from there on), increasing positions.
    pub breaks: Vec<(f32, f32)>,
}

impl Terrain {
    pub fn along(&self, p: Vec2) -> f32 {
        (p - self.origin_m).dot(self.axis)
    }

    pub fn height_along(&self, a: f32) -> f32 {
        let i = self.breaks.partition_point(|b| b.0 <= a);
        if i == 0 {
            self.base_m
        } else {
            self.breaks[i - 1].1
        }
    }

    /// Ground height under a world point, metres.
    pub fn height_m(&self, p: Vec2) -> f32 {
        self.height_along(self.along(p))
    }
}

/// What happened when in a take, on the suit's clock (seconds).
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct JumpTiming {
    /// Start of the countermovement.
    pub start_s: f64,
    pub takeoff_s: f64,
    pub landing_s: f64,
    /// Back to quiet standing.
    pub end_s: f64,
}

/// Everything the body does in a take.
#[derive(Clone, Debug)]
pub struct Plan {
    pub feet: [Vec<Stance>; 2],
    pub terrain: Terrain,
    /// Heading of the body (where it faces), radians about Z.
    pub facing_rad: f32,
    pub origin_m: Vec2,
    /// Pelvis horizontal position in the take's frame (u along the facing, v to
    /// its left), metres.
    pub pelvis_u: Curve,
    pub pelvis_v: Curve,
    /// Ground height under the body (through the footholds), world metres.
    pub ground_z: Curve,
    /// Mean pelvis height above `ground_z`, metres; the centre of mass tracks
    /// the sum plus the oscillations, offset by the standing pelvis-to-COM height.
    pub pelvis_offset: Curve,
    pub(super) pelvis_offset_keys: Vec<(f64, f64)>,
    pub oscillations: Vec<Oscillation>,
    /// Trunk pitch forward, radians.
    pub lean: Curve,
    /// Shoulder flexion added to the swing, radians (arms forward positive).
    pub arm_forward: Curve,
    pub arm_gain: Curve,
    pub elbow: Curve,
    /// Fraction of the vertical support carried by a chair.
    pub chair: Curve,
    /// Share of the double-support load wanted on the left foot (0.5 even).
    pub left_bias: Curve,
    pub jumps: Vec<JumpTiming>,
    /// The activity proper, without the sync jumps and quiet standing.
    pub activity_s: (f64, f64),
}

impl Plan {
    /// Mean pelvis height (world metres) with its first and second derivatives.
    pub fn pelvis_z3(&self, t: f64) -> (f64, f64, f64) {
        let (g, g1, g2) = self.ground_z.eval3(t);
        let (o, o1, o2) = self.pelvis_offset.eval3(t);
        (g + o, g1 + o1, g2 + o2)
    }

    pub fn pelvis_z(&self, t: f64) -> f64 {
        self.pelvis_z3(t).0
    }

    pub fn stances(&self, side: Side) -> &[Stance] {
        &self.feet[side_index(side)]
    }

    /// World XY of a point of the take's frame.
    pub fn world_xy(&self, u: f64, v: f64) -> Vec2 {
        let (s, c) = self.facing_rad.sin_cos();
        let (u, v) = (u as f32, v as f32);
        self.origin_m + Vec2::new(c * u - s * v, s * u + c * v)
    }

    pub fn pelvis_xy(&self, t: f64) -> Vec2 {
        self.world_xy(self.pelvis_u.at(t), self.pelvis_v.at(t))
    }

    /// Whether any foot is on the ground or the chair carries weight.
    pub fn supported(&self, t: f64) -> bool {
        self.chair.at(t) > 1e-6 || self.feet.iter().any(|st| stance_at(st, t).is_some())
    }
}

pub fn side_index(side: Side) -> usize {
    match side {
        Side::Left => 0,
        Side::Right => 1,
    }
}

/// The stance of a foot that holds `t`, if any.
pub fn stance_at(stances: &[Stance], t: f64) -> Option<&Stance> {
    let i = stances.partition_point(|s| s.t_on <= t);
    let s = stances.get(i.checked_sub(1)?)?;
    (t < s.t_off).then_some(s)
}

/// The swing's lift profile (0 at lift-off and touchdown, 1 at `peak`), at the
/// swing fraction `s`: a smooth bump warped so that its top sits at `peak`.
pub fn swing_bump(s: f32, peak: f32) -> f32 {
    let sigma = if s < peak {
        0.5 * s / peak
    } else {
        0.5 + 0.5 * (s - peak) / (1.0 - peak)
    };
    16.0 * sigma * sigma * (1.0 - sigma) * (1.0 - sigma)
}

#[cfg(test)]
mod tests {
    use std::f32::consts::FRAC_PI_2;

    use super::*;
    use crate::plan::PlanBuilder;
    use crate::session::session_subjects;

    #[test]
    fn terrain_heights_change_at_each_breakpoint() {
        // Travel along +Y from (1, 2): a flight of two 0.17 m steps, then down.
        let t = Terrain {
            origin_m: Vec2::new(1.0, 2.0),
            axis: Vec2::Y,
            base_m: 0.0,
            breaks: vec![(1.0, 0.17), (1.3, 0.34), (2.0, 0.0)],
        };
        assert!((t.along(Vec2::new(5.0, 3.2)) - 1.2).abs() < 1e-6);
        assert_eq!(t.height_along(-5.0), 0.0);
        assert_eq!(t.height_along(0.999), 0.0);
        // At a breakpoint the new height holds.
        assert_eq!(t.height_along(1.0), 0.17);
        assert_eq!(t.height_along(1.5), 0.34);
        assert_eq!(t.height_along(2.5), 0.0);
        // 1.5 m along whatever the sideways position.
        assert_eq!(t.height_m(Vec2::new(-7.0, 3.5)), 0.34);
    }

    fn stance(t_on: f64, t_off: f64) -> Stance {
        Stance {
            t_on,
            t_flat: t_on,
            t_heel_off: t_off,
            t_off,
            pitch_on_rad: 0.0,
            pitch_off_rad: 0.0,
            heel_m: Vec3::ZERO,
            yaw_rad: 0.0,
            swing_in: Swing::STEP,
        }
    }

    #[test]
    fn a_stance_holds_from_contact_until_lift_off() {
        let st = [stance(-1e9, 1.0), stance(1.5, 2.2), stance(3.0, 3.6)];
        let on = |t: f64| stance_at(&st, t).map(|s| s.t_on);
        assert_eq!(on(0.5), Some(-1e9));
        assert_eq!(on(1.0), None, "lift-off ends the stance");
        assert_eq!(on(1.2), None);
        assert_eq!(on(1.5), Some(1.5), "contact starts it");
        assert_eq!(on(2.19), Some(1.5));
        assert_eq!(on(3.6), None);
        assert_eq!(on(10.0), None);
    }

    #[test]
    fn the_swing_bump_is_one_at_its_peak_and_zero_at_the_ends() {
        for peak in [0.3, 0.5, 0.65] {
            assert_eq!(swing_bump(0.0, peak), 0.0);
            assert_eq!(swing_bump(1.0, peak), 0.0);
            assert!((swing_bump(peak, peak) - 1.0).abs() < 1e-6);
        }
        // Half way up (sigma 1/4): 16 (1/4)² (3/4)² = 0.5625; with the peak at
        // 0.3 that is s = 0.15, and s = 0.65 is half way down (sigma 3/4).
        assert!((swing_bump(0.25, 0.5) - 0.5625).abs() < 1e-6);
        assert!((swing_bump(0.15, 0.3) - 0.5625).abs() < 1e-6);
        assert!((swing_bump(0.65, 0.3) - 0.5625).abs() < 1e-6);
    }

    #[test]
    fn the_take_frame_turns_with_the_facing() {
        let subject = &session_subjects(1, 2)[0];
        let plan = PlanBuilder::new(subject, 0.0, Vec2::new(2.0, -1.0), FRAC_PI_2, 0.0).finish();
        // Facing +Y: forward (u) is world +Y, left (v) is world -X.
        assert!((plan.world_xy(1.0, 0.0) - Vec2::new(2.0, 0.0)).length() < 1e-6);
        assert!((plan.world_xy(0.0, 1.0) - Vec2::new(1.0, -1.0)).length() < 1e-6);
        assert_eq!(side_index(Side::Left), 0);
        assert_eq!(side_index(Side::Right), 1);
        assert_eq!(plan.stances(Side::Right), &plan.feet[1][..]);
        assert!(plan.supported(0.5));
    }
}
