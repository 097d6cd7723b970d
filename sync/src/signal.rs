//! The signals both devices share: the magnitude of the specific force at a
//! foot, in g. It is independent of the sensor's orientation, so the insole's
//! accelerometer and the suit's foot kinematics can be compared directly.

use glam::Vec3;
use underfoot_drivers::Segment;

use crate::track::{InsoleTrack, MotionTrack};

pub const G: f32 = 9.81;

/// |angular rate| in dps of one insole per row; NaN where the row is missing.
pub fn insole_dps(insole: &InsoleTrack) -> Vec<f32> {
    insole
        .angular_rate_dps
        .iter()
        .zip(&insole.present)
        .map(|(a, &p)| if p { a.length() } else { f32::NAN })
        .collect()
}

/// |acceleration| in g of one insole per row; NaN where the row is missing.
pub fn insole_g(insole: &InsoleTrack) -> Vec<f32> {
    insole
        .acceleration_g
        .iter()
        .zip(&insole.present)
        .map(|(a, &p)| if p { a.length() } else { f32::NAN })
        .collect()
}

const FEET: [Segment; 2] = [Segment::LeftFoot, Segment::RightFoot];

/// |a + g| / g at the foot segment's origin per suit frame, from MVN's
/// acceleration element where the file has it, else from positions
/// differentiated twice after a 5-frame moving average (which tames the
/// six-decimal rounding of the positions).
pub fn foot_origin_g(motion: &MotionTrack, foot: usize) -> Vec<f32> {
    let s = FEET[foot].index();
    let n = motion.len();
    let g = Vec3::new(0.0, 0.0, G);
    if let Some(acc) = &motion.accelerations {
        return acc.iter().map(|a| (a[s] + g).length() / G).collect();
    }
    let p: Vec<Vec3> = motion.positions_m.iter().map(|f| f[s]).collect();
    let smooth: Vec<Vec3> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(2);
            let hi = (i + 2).min(n - 1);
            p[lo..=hi].iter().copied().sum::<Vec3>() / (hi - lo + 1) as f32
        })
        .collect();
    second_difference(&smooth, motion.rate_hz)
        .iter()
        .map(|a| (*a + g).length() / G)
        .collect()
}

fn second_difference(p: &[Vec3], rate_hz: f64) -> Vec<Vec3> {
    let n = p.len();
    let k = (rate_hz * rate_hz) as f32;
    (0..n)
        .map(|i| {
            let a = p[i.saturating_sub(1)];
            let c = p[(i + 1).min(n - 1)];
            if i == 0 || i + 1 == n {
                Vec3::ZERO
            } else {
                (a - 2.0 * p[i] + c) * k
            }
        })
        .collect()
}

/// The insole's accelerometer as the suit sees it: the IMU point's trajectory
/// from the suit's frames, read at any instant the way the insole reads it (the
/// acceleration averaged by a second difference over ±10 ms). Evaluating at the
/// insole's own instants, rather than resampling a 240 Hz signal, keeps sharp
/// events from depending on where the suit's frames fall.
pub struct VirtualImu {
    points: Vec<Vec3>,
    orientations: Vec<glam::Quat>,
    t0_s: f64,
    rate_hz: f64,
}

/// The insoles' averaging half-width, seconds.
pub const INSOLE_AVERAGING_S: f64 = 0.01;

impl VirtualImu {
    pub fn new(motion: &MotionTrack, foot: usize) -> VirtualImu {
        let s = FEET[foot].index();
        let r = motion.imu_in_foot_m[foot];
        VirtualImu {
            points: motion
                .positions_m
                .iter()
                .zip(&motion.orientations)
                .map(|(pos, q)| pos[s] + q[s] * r)
                .collect(),
            orientations: motion.orientations.iter().map(|q| q[s]).collect(),
            t0_s: motion.t0_s,
            rate_hz: motion.rate_hz,
        }
    }

    /// Catmull-Rom position of the IMU point at suit time `t`.
    fn position(&self, t: f64) -> Option<Vec3> {
        let x = (t - self.t0_s) * self.rate_hz;
        if x < 1.0 || x >= (self.points.len() - 2) as f64 {
            return None;
        }
        let i = x.floor() as usize;
        let f = (x - i as f64) as f32;
        let [p0, p1, p2, p3] = [
            self.points[i - 1],
            self.points[i],
            self.points[i + 1],
            self.points[i + 2],
        ];
        Some(
            p1 + 0.5
                * f
                * (p2 - p0
                    + f * (2.0 * p0 - 5.0 * p1 + 4.0 * p2 - p3 + f * (3.0 * (p1 - p2) + p3 - p0))),
        )
    }

    fn orientation(&self, t: f64) -> Option<glam::Quat> {
        let x = (t - self.t0_s) * self.rate_hz;
        if x < 0.0 || x >= (self.orientations.len() - 1) as f64 {
            return None;
        }
        let i = x.floor() as usize;
        let (a, mut b) = (self.orientations[i], self.orientations[i + 1]);
        if a.dot(b) < 0.0 {
            b = -b;
        }
        Some(a.slerp(b, (x - i as f64) as f32))
    }

    /// Angular rate magnitude in dps at suit time `t`, averaged over ±10 ms as
    /// the insole's gyroscope reads it. Orientations interpolate far better than
    /// second differences of positions, so this carries the finest timing.
    pub fn dps_at(&self, t: f64) -> Option<f64> {
        let h = INSOLE_AVERAGING_S;
        let (a, b) = (self.orientation(t - h)?, self.orientation(t + h)?);
        let mut d = b * a.inverse();
        if d.w < 0.0 {
            d = -d;
        }
        let angle = 2.0 * f64::from(d.xyz().length()).atan2(f64::from(d.w));
        Some(angle.to_degrees() / (2.0 * h))
    }

    /// |a + g| / g at suit time `t`.
    pub fn g_at(&self, t: f64) -> Option<f64> {
        let h = INSOLE_AVERAGING_S;
        let (a, b, c) = (
            self.position(t - h)?,
            self.position(t)?,
            self.position(t + h)?,
        );
        let acc = (a - 2.0 * b + c) / (h * h) as f32 + Vec3::new(0.0, 0.0, G);
        Some(f64::from(acc.length() / G))
    }
}

/// A suit-side signal tabulated on a fine regular grid, read back by linear
/// interpolation: matching evaluates it millions of times.
pub struct Tabulated {
    t0_s: f64,
    step_s: f64,
    values: Vec<f64>,
}

impl Tabulated {
    /// `f` over `[t0, t1]` every `step_s` seconds (NaN where `f` has no value).
    pub fn new(f: impl Fn(f64) -> Option<f64>, t0: f64, t1: f64, step_s: f64) -> Tabulated {
        let n = ((t1 - t0) / step_s).ceil().max(0.0) as usize + 1;
        Tabulated {
            t0_s: t0,
            step_s,
            values: (0..n)
                .map(|i| f(t0 + i as f64 * step_s).unwrap_or(f64::NAN))
                .collect(),
        }
    }

    pub fn at(&self, t: f64) -> Option<f64> {
        let x = (t - self.t0_s) / self.step_s;
        if x < 0.0 {
            return None;
        }
        let i = x.floor() as usize;
        let (a, b) = (*self.values.get(i)?, *self.values.get(i + 1)?);
        let v = a + (b - a) * (x - i as f64);
        v.is_finite().then_some(v)
    }
}
