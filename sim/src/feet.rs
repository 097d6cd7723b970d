//! Where each foot is at any instant: planted footholds rolling on heel or ball,
//! swings between them, and how the foot's load is spread between heel and
//! forefoot.

use glam::{Quat, Vec2, Vec3};
use underfoot_drivers::Side;

use crate::anthropometry::{FootGeometry, SimSubject};
use crate::curve::smoothstep;
use crate::plan::{Plan, Stance, Swing, side_index, swing_bump};

/// One foot at one instant, world frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FootState {
    /// Ankle joint (the foot segment's origin), metres.
    pub ankle_m: Vec3,
    pub foot: Quat,
    pub toe: Quat,
    /// Heading of the foot, radians about Z (its pitch aside).
    pub yaw_rad: f32,
    pub on_ground: bool,
    /// Heel / ball of the foot touching the ground (geometric contact).
    pub heel_down: bool,
    pub ball_down: bool,
    /// Share of this foot's load on the heel region, the rest on the forefoot.
    pub heel_share: f32,
    /// Share of the forefoot load on the toes.
    pub toe_share: f32,
    /// 0 at touchdown and lift-off, 1 when fully loaded: how much of a
    /// double-support load this foot can take.
    pub loading: f32,
}

fn pitch_in_stance(s: &Stance, t: f64) -> f32 {
    if t < s.t_flat {
        let r = ((s.t_flat - t) / (s.t_flat - s.t_on)) as f32;
        s.pitch_on_rad * r * r
    } else if t < s.t_heel_off || s.t_off <= s.t_heel_off {
        0.0
    } else {
        let r = ((t - s.t_heel_off) / (s.t_off - s.t_heel_off)).min(1.0) as f32;
        s.pitch_off_rad * r * r
    }
}

/// Foot orientation from heading and pitch (positive pitch lifts the toes).
fn foot_rotation(yaw: f32, pitch: f32) -> Quat {
    Quat::from_rotation_z(yaw) * Quat::from_rotation_y(-pitch)
}

fn yaw_dir(yaw: f32) -> Vec3 {
    Vec3::new(yaw.cos(), yaw.sin(), 0.0)
}

/// Ankle, foot and toe orientation of a planted foot with the given pitch.
fn planted(g: &FootGeometry, s: &Stance, pitch: f32) -> (Vec3, Quat, Quat) {
    let q = foot_rotation(s.yaw_rad, pitch);
    let flat = Quat::from_rotation_z(s.yaw_rad);
    if pitch >= 0.0 {
        let ankle = s.heel_m + q * Vec3::new(g.heel_back_m, 0.0, g.ankle_height_m);
        (ankle, q, q)
    } else {
        let ball = s.heel_m + yaw_dir(s.yaw_rad) * (g.heel_back_m + g.ball_forward_m);
        let ankle = ball + q * Vec3::new(-g.ball_forward_m, 0.0, g.ankle_height_m);
        (ankle, q, flat)
    }
}

/// Lowest heel share at the end of a forefoot-first stance and highest after a
/// heel strike; quiet standing carries a little more on the heel.
const STANDING_HEEL_SHARE: f32 = 0.55;

fn heel_share(s: &Stance, t: f64, pitch: f32) -> f32 {
    if pitch > 1e-4 {
        return 1.0;
    }
    if pitch < -1e-4 {
        return 0.0;
    }
    let start = if s.pitch_on_rad > 0.0 {
        1.0
    } else if s.pitch_on_rad < 0.0 {
        0.0
    } else {
        STANDING_HEEL_SHARE
    };
    let end = if s.pitch_off_rad < 0.0 {
        0.0
    } else if s.pitch_off_rad > 0.0 {
        1.0
    } else {
        STANDING_HEEL_SHARE
    };
    let flat = (s.t_heel_off - s.t_flat).max(0.0);
    let tau = (0.5 * flat).min(0.25);
    let a = 1.0 - smoothstep(s.t_flat, s.t_flat + tau, t) as f32;
    let b = smoothstep(s.t_heel_off - tau, s.t_heel_off, t) as f32;
    STANDING_HEEL_SHARE + (start - STANDING_HEEL_SHARE) * a + (end - STANDING_HEEL_SHARE) * b
}

impl Plan {
    /// The state of one foot at time `t` (seconds, suit clock).
    pub fn foot(&self, subject: &SimSubject, side: Side, t: f64) -> FootState {
        let g = &subject.foot;
        let stances = &self.feet[side_index(side)];
        let i = stances.partition_point(|s| s.t_on <= t);
        // Stances cover all time from the far past; `i == 0` cannot happen but
        // falls back to the first foothold.
        let cur = &stances[i.saturating_sub(1)];
        if t < cur.t_off || i == 0 || i >= stances.len() {
            let pitch = pitch_in_stance(cur, t);
            let (ankle, foot, toe) = planted(g, cur, pitch);
            let duration = cur.t_off - cur.t_on;
            let load_in = (0.05f64).min(0.3 * duration);
            let load_out = (0.08f64).min(0.3 * duration);
            let loading = (smoothstep(cur.t_on, cur.t_on + load_in, t)
                * (1.0 - smoothstep(cur.t_off - load_out, cur.t_off, t)))
                as f32;
            let heel = heel_share(cur, t, pitch);
            let toe_share = 0.2 + 0.5 * smoothstep(0.0, 0.6, f64::from(-pitch)) as f32;
            return FootState {
                ankle_m: ankle,
                foot,
                toe,
                yaw_rad: cur.yaw_rad,
                on_ground: true,
                heel_down: pitch >= -1e-4,
                ball_down: pitch <= 1e-4,
                heel_share: heel,
                toe_share,
                loading,
            };
        }
        self.swing(subject, cur, &stances[i], t)
    }

    fn swing(&self, subject: &SimSubject, a: &Stance, b: &Stance, t: f64) -> FootState {
        let g = &subject.foot;
        let (t0, t1) = (a.t_off, b.t_on);
        let dur = t1 - t0;
        let h = 1e-4;
        let (p0, _, _) = planted(g, a, a.pitch_off_rad);
        let (p0b, _, _) = planted(g, a, pitch_in_stance(a, t0 - h));
        let (p1, _, _) = planted(g, b, b.pitch_on_rad);
        let (p1b, _, _) = planted(g, b, pitch_in_stance(b, t1 + h));
        let v0 = (p0 - p0b) / h as f32;
        let v1 = (p1b - p1) / h as f32;
        let th0 = a.pitch_off_rad;
        let th1 = b.pitch_on_rad;
        // The pitch rates carry on from the stances: no angular-velocity step at
        // lift-off or touchdown for the insole's gyroscope to see.
        let dth0 = if a.t_off > a.t_heel_off {
            2.0 * th0 / (a.t_off - a.t_heel_off) as f32
        } else {
            0.0
        };
        let dth1 = if b.t_flat > b.t_on {
            -2.0 * th1 / (b.t_flat - b.t_on) as f32
        } else {
            0.0
        };
        let s = ((t - t0) / dur).clamp(0.0, 1.0) as f32;
        let (s2, s3) = (s * s, s * s * s);
        let h00 = 2.0 * s3 - 3.0 * s2 + 1.0;
        let h10 = s3 - 2.0 * s2 + s;
        let h01 = -2.0 * s3 + 3.0 * s2;
        let h11 = s3 - s2;
        let d = dur as f32;
        let mut ankle = p0 * h00 + v0 * d * h10 + p1 * h01 + v1 * d * h11;
        let mut pitch = th0 * h00 + dth0 * d * h10 + th1 * h01 + dth1 * d * h11;
        let yaw = a.yaw_rad + (b.yaw_rad - a.yaw_rad) * (3.0 * s2 - 2.0 * s3);
        match b.swing_in {
            Swing::Step { lift_m, peak, rise } => {
                // Height change over the rise window instead of the plain cubic.
                let cubic = h01;
                let windowed =
                    smoothstep(f64::from(rise.0), f64::from(rise.1), f64::from(s)) as f32;
                ankle.z += (p1.z - p0.z) * (windowed - cubic);
                ankle.z += lift_m * swing_bump(s, peak);
            }
            Swing::Ballistic => {
                // Free fall from lift-off to touchdown, the foot turning gently;
                // the push-off and the landing blend into it over a few tens of
                // milliseconds, as a foot's velocity cannot change at once.
                let tau = (t - t0).clamp(0.0, dur) as f32;
                let g = crate::plan::G as f32;
                let vz = (p1.z - p0.z) / d + 0.5 * g * d;
                let mut free = p0.lerp(p1, tau / d);
                free.z = p0.z + vz * tau - 0.5 * g * tau * tau;
                let w =
                    (smoothstep(t0, t0 + 0.04, t) * (1.0 - smoothstep(t1 - 0.03, t1, t))) as f32;
                ankle = ankle.lerp(free, w);
                pitch += w * (th0 + (th1 - th0) * (3.0 * s2 - 2.0 * s3) - pitch);
            }
            Swing::Carried { back_m, up_m } => {
                let hold =
                    (smoothstep(t0, t0 + 0.4, t) * (1.0 - smoothstep(t1 - 0.4, t1, t))) as f32;
                let pelvis = self.pelvis_xy(t);
                let fwd = Vec2::new(self.facing_rad.cos(), self.facing_rad.sin());
                let carried_xy =
                    pelvis - fwd * back_m + (p0.truncate() - pelvis).dot(fwd.perp()) * fwd.perp();
                let ground = self.terrain.height_m(carried_xy);
                let carried =
                    Vec3::new(carried_xy.x, carried_xy.y, ground + g.ankle_height_m + up_m);
                ankle = ankle.lerp(carried, hold);
            }
        }
        let foot = foot_rotation(yaw, pitch);
        // The toe lies flat at lift-off and touchdown after a ball contact and
        // straightens in the air.
        let r0 = if th0 < 0.0 { -th0 } else { 0.0 };
        let r1 = if th1 < 0.0 { -th1 } else { 0.0 };
        let rel = r0 * (1.0 - smoothstep(0.0, 0.5, f64::from(s)) as f32)
            + r1 * smoothstep(0.5, 1.0, f64::from(s)) as f32;
        let toe = foot_rotation(yaw, pitch + rel);
        FootState {
            ankle_m: ankle,
            foot,
            toe,
            yaw_rad: yaw,
            on_ground: false,
            heel_down: false,
            ball_down: false,
            heel_share: 0.0,
            toe_share: 0.0,
            loading: 0.0,
        }
    }
}
