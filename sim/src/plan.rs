//! The take planner: footholds and stance timing of each foot, the pelvis path,
//! the centre-of-mass height reference and the posture keyframes, for a sequence
//! of phases (quiet standing, sync jumps, locomotion, sitting, crouching).
//!
//! Everything downstream is a pure function of a [`Plan`] and the time, so any
//! instant can be evaluated: the suit's 240 Hz frames and each insole's own,
//! jittered sample instants see the same body.

use glam::{Vec2, Vec3};
use rand::Rng;
use underfoot_drivers::{Segment, Side};

use crate::activity::{Direction, Gait, TerrainKind};
use crate::anthropometry::SimSubject;
use crate::curve::Curve;

/// Standard gravity used throughout, m/s² (UnderPressure normalises by 9.81).
pub const G: f64 = 9.81;

/// Far past and far future: standing stances extend to them.
pub const FOREVER_S: f64 = 1e9;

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
    pelvis_offset_keys: Vec<(f64, f64)>,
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
    /// Lowers the mean pelvis height by `dz` metres at each `(t, dz)`: where the
    /// integrated body would stretch a supporting leg beyond its reach.
    pub fn lower_pelvis(&mut self, fixes: &[(f64, f64)]) {
        // Lower a whole neighbourhood by the largest need in it: a violation at a
        // touchdown after a flight is fixed by pushing off less before it, and a
        // plateau keeps the flights ballistic with respect to the reference.
        const REACH_S: f64 = 0.5;
        const STEP_S: f64 = 0.05;
        let mut times: Vec<f64> = Vec::new();
        for &(t, _) in fixes {
            let mut k = ((t - REACH_S) / STEP_S).floor() as i64;
            while (k as f64) * STEP_S <= t + REACH_S {
                let x = k as f64 * STEP_S;
                if times.last().is_none_or(|l| x > *l + 1e-9) {
                    times.push(x);
                }
                k += 1;
            }
        }
        times.sort_by(f64::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let lowered: Vec<(f64, f64)> = times
            .iter()
            .map(|&t| {
                let dz = fixes
                    .iter()
                    .filter(|(f, _)| (f - t).abs() <= REACH_S)
                    .map(|f| f.1)
                    .fold(0.0, f64::max)
                    .min(0.03);
                (t, self.pelvis_offset.at(t) - dz)
            })
            .collect();
        let mut keys = std::mem::take(&mut self.pelvis_offset_keys);
        keys.retain(|(t, _)| !lowered.iter().any(|(f, _)| (f - t).abs() < STEP_S / 2.0));
        keys.extend(lowered);
        keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.pelvis_offset = smooth_below(&keys);
        self.pelvis_offset_keys = keys;
    }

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

/// A foothold being built: open until the foot lifts.
#[derive(Clone, Debug)]
struct Open {
    t_on: f64,
    t_flat: f64,
    pitch_on: f32,
    heel: Vec3,
    yaw: f32,
    swing_in: Swing,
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
    subject: &'a SimSubject,
    t: f64,
    facing: f32,
    origin: Vec2,
    /// Standing centre between the ankles, take frame (u, v).
    centre: Vec2,
    ground: f32,
    open: [Open; 2],
    done: [Vec<Stance>; 2],
    terrain: Terrain,
    keys: Keys,
    oscillations: Vec<Oscillation>,
    jumps: Vec<JumpTiming>,
    activity: (f64, f64),
}

#[derive(Default)]
struct Keys {
    u: Vec<(f64, f64)>,
    v: Vec<(f64, f64)>,
    z: Vec<(f64, f64)>,
    ground: Vec<(f64, f64)>,
    lean: Vec<(f64, f64)>,
    arm_forward: Vec<(f64, f64)>,
    arm_gain: Vec<(f64, f64)>,
    elbow: Vec<(f64, f64)>,
    chair: Vec<(f64, f64)>,
    bias: Vec<(f64, f64)>,
}

/// Standing posture values of the keyframed channels.
const STAND_ELBOW: f64 = 0.15;
const TOE_OUT: f32 = 0.08;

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

    fn half_width(&self) -> f32 {
        self.subject.skeleton.offsets_m[Segment::LeftUpperLeg.index()]
            .y
            .abs()
            + 0.015
    }

    fn leg_m(&self) -> f32 {
        self.subject.leg_m()
    }

    /// Pelvis height of quiet standing on ground of height `ground`: knees nearly straight.
    fn stand_z(&self, ground: f32) -> f64 {
        f64::from(ground + 0.99 * self.leg_m() + self.subject.foot.ankle_height_m)
    }

    fn world(&self, p: Vec2) -> Vec2 {
        let (s, c) = self.facing.sin_cos();
        self.origin + Vec2::new(c * p.x - s * p.y, s * p.x + c * p.y)
    }

    /// Heel point and yaw of a flat foot whose ankle stands at `ankle` (take frame).
    fn foothold(&self, side: Side, centre: Vec2, ground: f32) -> (Vec3, f32) {
        let sign = if side == Side::Left { 1.0 } else { -1.0 };
        let ankle = self.world(centre + Vec2::new(0.0, sign * self.half_width()));
        let yaw = self.facing + sign * TOE_OUT;
        let back = Vec2::new(yaw.cos(), yaw.sin()) * self.subject.foot.heel_back_m;
        let heel = ankle - back;
        (Vec3::new(heel.x, heel.y, ground), yaw)
    }

    fn stand_keys(&mut self, t: f64) {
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

    fn lift(&mut self, side: Side, t_heel_off: f64, t_off: f64, pitch_off: f32) {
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
    fn land(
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

    /// Marks the activity proper (what the dataset keeps after trimming).
    pub fn mark_activity(&mut self, start: f64, end: f64) {
        self.activity = (start, end);
    }

    /// Locomotion for about `seconds`, from standing to standing.
    pub fn locomotion(&mut self, gait: &Gait, seconds: f64, rng: &mut impl Rng) {
        if gait.hop {
            return self.hop(gait, seconds, rng);
        }
        let t_a = self.t;
        let p = 1.0 / gait.cadence_hz;
        let foot = self.subject.foot;
        let sole = foot.sole_length_m();
        let (travel, lateral_sway) = match gait.direction {
            Direction::Forward => (Vec2::X, true),
            Direction::Backward => (-Vec2::X, true),
            Direction::Left => {
                if rng.random_bool(0.5) {
                    (Vec2::Y, false)
                } else {
                    (-Vec2::Y, false)
                }
            }
        };
        let tread = sole + 0.07;
        let step_len = match gait.terrain {
            TerrainKind::Stairs { .. } => f64::from(tread),
            _ => gait.speed_mps * p,
        };
        let n_ramp = ((1.0 / p).round() as usize).max(2);
        let steps = ((seconds / p).floor() as usize)
            .saturating_sub(2)
            .max(2 * n_ramp + 1);
        let mut lead = if rng.random_bool(0.5) {
            Side::Left
        } else {
            Side::Right
        };
        if let TerrainKind::Stairs { .. } = gait.terrain {
            lead = Side::Right;
        }
        let ramp = |k: usize| -> f64 {
            let up = (k + 1) as f64 / (n_ramp + 1) as f64;
            let down = (steps - k) as f64 / (n_ramp + 1) as f64;
            up.min(down).min(1.0)
        };
        let duty = |k: usize| -> f64 {
            let r = ramp(k);
            let start = gait.duty.max(0.6);
            start + (gait.duty - start) * r
        };
        // Along-axis positions of the stance centres, and the terrain they make.
        let c_init = self.centre.dot(travel);
        let standing = self.centre;
        // A point of the travel axis through the standing centre, take frame.
        let local = |c: f32| -> Vec2 {
            if travel.y.abs() > 0.5 {
                Vec2::new(standing.x, c * travel.y)
            } else {
                Vec2::new(c * travel.x, standing.y)
            }
        };
        let mut centres = Vec::with_capacity(steps + 1);
        let mut ground = Vec::with_capacity(steps + 1);
        let axis_world = {
            let w = self.world(travel) - self.world(Vec2::ZERO);
            w.normalize()
        };
        self.terrain.axis = axis_world;
        self.terrain.origin_m = self.world(Vec2::ZERO);
        match gait.terrain {
            TerrainKind::Stairs { rise_m, up } => {
                let a0 = c_init + foot.ball_forward_m + foot.toe_length_m + 0.03;
                let n = steps;
                for j in 1..=n {
                    let h = if up {
                        self.ground + j as f32 * rise_m
                    } else {
                        self.ground - j as f32 * rise_m
                    };
                    self.terrain.breaks.push((a0 + (j - 1) as f32 * tread, h));
                }
                for j in 1..=n {
                    centres.push(a0 + (j - 1) as f32 * tread + foot.heel_back_m + 0.02);
                    ground.push(self.terrain.height_along(*centres.last().expect("pushed")));
                }
            }
            _ => {
                let mut c = c_init;
                for k in 0..steps {
                    c += (step_len * ramp(k)) as f32;
                    centres.push(c);
                    ground.push(self.ground);
                }
            }
        }
        // The closing step brings the other foot beside the last one.
        centres.push(*centres.last().expect("at least one step"));
        ground.push(*ground.last().expect("at least one step"));
        let mut obstacle_at: Vec<Option<f32>> = vec![None; steps + 2];
        if let TerrainKind::Obstacles {
            height_m,
            depth_m,
            every_steps,
        } = gait.terrain
        {
            let mut k = n_ramp + 1;
            while k + n_ramp + 2 < steps {
                let mid = 0.5 * (centres[k] + centres[k + 1]);
                self.terrain
                    .breaks
                    .push((mid - depth_m / 2.0, self.ground + height_m));
                self.terrain.breaks.push((mid + depth_m / 2.0, self.ground));
                obstacle_at[k + 1] = Some(mid);
                obstacle_at[k + 2] = Some(mid);
                k += every_steps.max(3);
            }
        }
        let ts0 = duty(0) * 2.0 * p;
        let t_mid0 = t_a + 2.0 * p - ts0 / 2.0;
        let other = lead.other();
        // Standing stances end: the lead foot first, the other one step later.
        let frac_off = if gait.pitch_off_rad.abs() > 0.02 {
            0.4
        } else {
            0.0
        };
        let frac_on = 0.12;
        let ts_first = 2.0 * p * 0.62;
        self.lift(
            lead,
            t_a - frac_off * ts_first * 0.5,
            t_a,
            gait.pitch_off_rad * 0.6,
        );
        self.lift(
            other,
            t_a + p - frac_off * ts_first * 0.5,
            t_a + p,
            gait.pitch_off_rad * 0.8,
        );
        let side_of = |k: usize| if k.is_multiple_of(2) { lead } else { other };
        let mut prev_centre = [c_init, c_init];
        for k in 0..=steps {
            let side = side_of(k);
            let ts = duty(k.min(steps - 1)) * 2.0 * p;
            let t_mid = t_mid0 + k as f64 * p;
            let t_on = t_mid - ts / 2.0;
            let t_off = t_mid + ts / 2.0;
            let c = centres[k];
            let sign = if side == Side::Left { 1.0 } else { -1.0 };
            let centre_local = local(c);
            let (heel, yaw) = self.foothold(side, centre_local, ground[k]);
            let from = prev_centre[side_index(side)];
            // Over an obstacle the swing peaks toward it (not all the way: a late
            // peak would slam the foot down) and is lifted so that the sole clears
            // the box by 8 cm where it crosses.
            let (lift_m, peak) = match (gait.terrain, obstacle_at[k]) {
                (TerrainKind::Obstacles { height_m, .. }, Some(mid)) if (c - from).abs() > 1e-3 => {
                    let at = (mid - from) / (c - from);
                    let peak = at.clamp(0.35, 0.65);
                    ((height_m + 0.08) / swing_bump(at, peak), peak)
                }
                _ => (gait.clearance_m, 0.5),
            };
            let rise = match gait.terrain {
                TerrainKind::Stairs { up: true, .. } => (0.0, 0.45),
                TerrainKind::Stairs { up: false, .. } => (0.55, 1.0),
                _ => (0.0, 1.0),
            };
            let swing = Swing::Step { lift_m, peak, rise };
            let closing = k == steps;
            let pitch_on = if closing {
                0.0
            } else {
                gait.pitch_on_rad * ramp(k).max(0.5) as f32
            };
            self.land(side, t_on, t_on + frac_on * ts, pitch_on, heel, yaw, swing);
            if !closing && k + 2 <= steps {
                let pitch_off = gait.pitch_off_rad * ramp(k).max(0.5) as f32;
                self.lift(side, t_off - frac_off * ts, t_off, pitch_off);
            }
            prev_centre[side_index(side)] = c;
            // The pelvis passes over each foothold at mid-stance, swaying toward it.
            let sway = if lateral_sway && !closing {
                sign * gait.sway_m * ramp(k)
            } else {
                0.0
            };
            self.keys.u.push((t_mid, f64::from(centre_local.x)));
            self.keys.v.push((t_mid, f64::from(centre_local.y) + sway));
            self.keys.z.push((t_mid, self.stand_z(ground[k]) - 0.02));
            self.keys.ground.push((t_mid, f64::from(ground[k])));
        }
        let t_last_mid = t_mid0 + steps as f64 * p;
        let t_end = t_last_mid + 0.6;
        let t_full = t_a + n_ramp as f64 * p;
        let t_fade = t_mid0 + (steps - n_ramp) as f64 * p;
        let ramp_curve = Curve::new(vec![
            (t_a, 0.0),
            (t_full, 1.0),
            (t_fade, 1.0),
            (t_last_mid, 0.0),
        ]);
        if gait.duty >= 0.5 {
            self.oscillations.push(Oscillation::Walk {
                amplitude_m: gait.bounce_m,
                period_s: p,
                t_mid: t_mid0,
                ramp: ramp_curve,
            });
        } else {
            self.oscillations.push(Oscillation::Bounce {
                period_s: p,
                stance_s: gait.duty * 2.0 * p,
                t_on: t_mid0 - gait.duty * p,
                ramp: ramp_curve,
            });
        }
        let k = &mut self.keys;
        k.lean
            .extend([(t_full, gait.lean_rad), (t_fade, gait.lean_rad)]);
        k.arm_gain.extend([
            (t_full, gait.arm_gain_rad_per_m),
            (t_fade, gait.arm_gain_rad_per_m),
        ]);
        k.elbow
            .extend([(t_full, gait.elbow_rad), (t_fade, gait.elbow_rad)]);
        let final_centre = local(centres[steps]);
        self.centre = final_centre;
        self.ground = ground[steps];
        self.t = t_end;
        self.stand_keys(t_end);
    }

    fn hop(&mut self, gait: &Gait, seconds: f64, rng: &mut impl Rng) {
        let t_a = self.t;
        let p = 1.0 / gait.cadence_hz;
        let ts = gait.duty * p;
        let hop = if rng.random_bool(0.5) {
            Side::Left
        } else {
            Side::Right
        };
        let free = hop.other();
        let sign = if hop == Side::Left { 1.0 } else { -1.0 };
        let n = ((seconds - 1.5) / p).floor().max(4.0) as usize;
        let n_ramp = 2;
        // Shift over the hopping foot, then lift the other one.
        let over = f64::from(sign * self.half_width()) * 0.8;
        let v_stand = f64::from(self.centre.y);
        self.keys.v.push((t_a + 0.5, v_stand + over));
        self.keys.bias.extend([
            (t_a, 0.5),
            (t_a + 0.5, if hop == Side::Left { 0.95 } else { 0.05 }),
        ]);
        self.lift(free, t_a + 0.5, t_a + 0.6, 0.0);
        let t_first = t_a + 1.2;
        self.lift(hop, t_first - 0.12, t_first, gait.pitch_off_rad * 0.7);
        let step = gait.speed_mps * p;
        let mut c = f64::from(self.centre.x);
        let ramp = |k: usize| -> f64 {
            let up = (k + 1) as f64 / (n_ramp + 1) as f64;
            let down = (n - k) as f64 / (n_ramp + 1) as f64;
            up.min(down).min(1.0)
        };
        let mut t_last_on = t_first;
        for k in 0..n {
            let t_on = t_first + (p - ts) + k as f64 * p;
            let t_off = t_on + ts;
            c += step * ramp(k);
            let centre = Vec2::new(c as f32, self.centre.y);
            let (heel, yaw) = self.foothold(hop, centre, self.ground);
            let swing = Swing::Step {
                lift_m: gait.clearance_m,
                peak: 0.5,
                rise: (0.0, 1.0),
            };
            self.land(
                hop,
                t_on,
                t_on + 0.25 * ts,
                gait.pitch_on_rad,
                heel,
                yaw,
                swing,
            );
            if k + 1 < n {
                self.lift(hop, t_off - 0.45 * ts, t_off, gait.pitch_off_rad);
            }
            self.keys.u.push((t_on + ts / 2.0, c));
            t_last_on = t_on;
        }
        let t_settle = t_last_on + 0.6;
        let centre = Vec2::new(c as f32, self.centre.y);
        let (heel, yaw) = self.foothold(free, centre, self.ground);
        self.land(
            free,
            t_settle,
            t_settle,
            0.0,
            heel,
            yaw,
            Swing::Carried {
                back_m: 0.25,
                up_m: 0.25,
            },
        );
        let t_end = t_settle + 0.6;
        self.keys.v.push((t_settle - 0.1, v_stand + over));
        self.keys
            .bias
            .extend([(t_settle - 0.05, if hop == Side::Left { 0.95 } else { 0.05 })]);
        // Every hop has its full flight, so the bounce is at full amplitude from
        // the first push-off to the last landing.
        let ramp_curve = Curve::new(vec![
            (t_first - 0.45, 0.0),
            (t_first - 0.5 * ts, 1.0),
            (t_last_on + 0.5 * ts, 1.0),
            (t_last_on + ts + 0.3, 0.0),
        ]);
        self.oscillations.push(Oscillation::Bounce {
            period_s: p,
            stance_s: ts,
            t_on: t_first + (p - ts),
            ramp: ramp_curve,
        });
        let z_hop = self.stand_z(self.ground) - 0.03;
        let k = &mut self.keys;
        k.z.extend([(t_first, z_hop), (t_last_on, z_hop)]);
        k.lean
            .extend([(t_first, gait.lean_rad), (t_last_on, gait.lean_rad)]);
        k.elbow
            .extend([(t_first, gait.elbow_rad), (t_last_on, gait.elbow_rad)]);
        self.centre = centre;
        self.t = t_end;
        self.stand_keys(t_end);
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

/// The mean pelvis height keyframes, lowered where a foot on the ground would
/// otherwise be out of the leg's reach: at every touchdown and lift-off the hips
/// must be within 97.5 % of the leg's length of each supporting ankle.
fn reach_limited(plan: &Plan, subject: &SimSubject, mut keys: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    keys.sort_by(|a, b| a.0.total_cmp(&b.0));
    let nominal = Curve::new(keys.clone());
    let sk = &subject.skeleton;
    let reach = 0.975 * subject.leg_m();
    let mut events: Vec<f64> = plan
        .feet
        .iter()
        .flatten()
        .flat_map(|s| [s.t_on, s.t_off])
        .filter(|t| t.abs() < FOREVER_S / 2.0)
        .collect();
    events.sort_by(f64::total_cmp);
    let mut extra = Vec::new();
    for &t in &events {
        // Just before and just after the event: the supporting feet differ.
        let mut ceiling = f64::INFINITY;
        for probe in [t - 1e-4, t + 1e-4] {
            let osc: f64 = plan.oscillations.iter().map(|o| o.eval(probe).0).sum();
            let pelvis = plan.pelvis_xy(probe);
            let (s, c) = plan.facing_rad.sin_cos();
            for side in Side::BOTH {
                let f = plan.foot(subject, side, probe);
                if !f.on_ground {
                    continue;
                }
                let hip_local = sk.offsets_m[Segment::LeftUpperLeg.index()].y.abs()
                    * if side == Side::Left { 1.0 } else { -1.0 };
                let hip = pelvis + Vec2::new(-s * hip_local, c * hip_local);
                let d = (f.ankle_m.truncate() - hip).length();
                let up = (reach * reach - d * d).max(0.0).sqrt();
                let limit = f64::from(f.ankle_m.z + up) - osc;
                ceiling = ceiling.min(limit);
            }
        }
        if nominal.at(t) > ceiling {
            extra.push((t, ceiling));
        }
    }
    if extra.is_empty() {
        return keys;
    }
    // The lowest limit within 0.6 s holds: a gait's hips stay at one level
    // instead of bobbing from one event to the next.
    let extra: Vec<(f64, f64)> = extra
        .iter()
        .map(|&(t, _)| {
            let low = extra
                .iter()
                .filter(|(u, _)| (u - t).abs() <= 0.6)
                .map(|e| e.1)
                .fold(f64::INFINITY, f64::min);
            (t, low)
        })
        .collect();
    // Nominal keyframes near a limit obey it too, so that the limited stretch is
    // a plateau rather than a dip at every event.
    let limits = extra.clone();
    keys.retain(|(t, _)| !limits.iter().any(|(e, _)| (e - t).abs() < 0.05));
    for (t, z) in keys.iter_mut() {
        let low = limits
            .iter()
            .filter(|(e, _)| (e - *t).abs() <= 0.6)
            .map(|e| e.1)
            .fold(f64::INFINITY, f64::min);
        *z = z.min(low);
    }
    keys.extend(extra);
    keys.sort_by(|a, b| a.0.total_cmp(&b.0));
    keys
}

/// The mean pelvis height through keyframes, eroded then smoothed: never above
/// the keyed curve (so reach limits hold) and with accelerations of a few
/// hundredths of g (the height a person carries changes slowly; the gait's own
/// bounce comes from the oscillations).
fn smooth_below(keys: &[(f64, f64)]) -> Curve {
    const DT: f64 = 0.05;
    const ERODE: usize = 10; // 0.5 s either side
    const SIGMA: f64 = 0.15;
    let raw = Curve::new(keys.to_vec());
    let finite: Vec<&(f64, f64)> = keys
        .iter()
        .filter(|k| k.0.abs() < FOREVER_S / 2.0)
        .collect();
    let (Some(first), Some(last)) = (finite.first(), finite.last()) else {
        return raw;
    };
    let t0 = first.0 - 2.0;
    let n = ((last.0 + 2.0 - t0) / DT).ceil() as usize + 1;
    let z: Vec<f64> = (0..n).map(|i| raw.at(t0 + i as f64 * DT)).collect();
    let eroded: Vec<f64> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(ERODE);
            let hi = (i + ERODE).min(n - 1);
            z[lo..=hi].iter().copied().fold(f64::INFINITY, f64::min)
        })
        .collect();
    let half = (3.0 * SIGMA / DT).floor() as isize;
    let weights: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 * DT / SIGMA).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let mut out = Vec::with_capacity(n + 2);
    out.push((-FOREVER_S, raw.at(-FOREVER_S)));
    for i in 0..n {
        let mut acc = 0.0;
        for (w, k) in weights.iter().zip(-half..=half) {
            let j = (i as isize + k).clamp(0, n as isize - 1) as usize;
            acc += w * eroded[j];
        }
        out.push((t0 + i as f64 * DT, acc / total));
    }
    out.push((FOREVER_S, raw.at(FOREVER_S)));
    Curve::new(out)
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
