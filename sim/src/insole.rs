//! What an insole measures: cell pressures on Moticon's 0.25 N/cm² grid and its
//! IMU in the insole frame (the foot segment's axes), quantised as Moticon's
//! (1/2048 g, 0.07 dps), with sensor noise, biases and heel-strike transients.

use glam::{Quat, Vec2, Vec3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use underfoot_drivers::insole::CELL_CENTRES;
use underfoot_drivers::{CELL_COUNT, InsoleSample, Side};

use crate::anthropometry::SimSubject;
use crate::loads::CellPatterns;
use crate::plan::{G, Plan};
use crate::sensor::{Gyro, InsoleSensorModel};

/// Sensor noise and artefacts of one insole.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct InsoleNoise {
    /// Pressure noise: `base + per_unit * p` standard deviation, N/cm².
    pub pressure_std_n_cm2: f32,
    pub pressure_std_per_n_cm2: f32,
    pub acceleration_std_g: f32,
    pub angular_rate_std_dps: f32,
    /// Constant offsets drawn per take with these standard deviations.
    pub acceleration_bias_std_g: f32,
    pub angular_rate_bias_std_dps: f32,
    /// Peak of the decaying vertical vibration after each touchdown, g: the
    /// insole feels the impact that the suit's filtered kinematics do not show.
    pub impact_g: f32,
}

impl Default for InsoleNoise {
    fn default() -> Self {
        InsoleNoise {
            pressure_std_n_cm2: 0.06,
            pressure_std_per_n_cm2: 0.02,
            acceleration_std_g: 0.01,
            angular_rate_std_dps: 0.6,
            acceleration_bias_std_g: 0.01,
            angular_rate_bias_std_dps: 1.0,
            impact_g: 1.0,
        }
    }
}

pub const ACCELERATION_STEP_G: f32 = 1.0 / 2048.0;
pub const ANGULAR_RATE_STEP_DPS: f32 = 0.07;
pub const PRESSURE_STEP_N_CM2: f32 = 0.25;

/// Moticon reports the centre of pressure as (0, 0) below this total force.
pub const COP_MIN_FORCE_N: f32 = 50.0;

fn quantise(x: f32, step: f32) -> f32 {
    (x / step).round() * step
}

/// Half-width of the IMU's own averaging, seconds: a second difference over
/// ±10 ms is the acceleration averaged with a triangle of that half-width (its
/// response falls to half near 44 Hz), as an inertial sensor's digital low-pass
/// does before it is read at 100 Hz.
pub const IMU_AVERAGING_S: f64 = 0.01;

/// The IMU's true reading at `t`: acceleration in g including gravity and angular
/// rate in dps, both in the insole (foot segment) frame, averaged over
/// ±[`IMU_AVERAGING_S`]. The IMU sits at the insole's centre (the fixed model).
pub fn imu_truth(plan: &Plan, subject: &SimSubject, side: Side, t: f64) -> (Vec3, Vec3) {
    imu_averaged(plan, subject, side, 0.0, IMU_AVERAGING_S, t)
}

/// The reading of an IMU at `along` (Moticon's normalised insole length) with a
/// symmetric averaging of half-width `h` seconds, in the insole's frame.
fn imu_averaged(
    plan: &Plan,
    subject: &SimSubject,
    side: Side,
    along: f32,
    h: f64,
    t: f64,
) -> (Vec3, Vec3) {
    let imu = subject.foot.insole_point(along, 0.0, side == Side::Left);
    let at = |t: f64| {
        let f = plan.foot(subject, side, t);
        (f.ankle_m + f.foot * imu, f.foot)
    };
    let (p0, q0) = at(t - h);
    let (p1, q1) = at(t);
    let (p2, q2) = at(t + h);
    let acc_world = (p2 - 2.0 * p1 + p0) / (h * h) as f32;
    let specific = acc_world + Vec3::new(0.0, 0.0, G as f32);
    let acc_g = q1.inverse() * specific / G as f32;
    let omega_world = angular_velocity(q0, q2, 2.0 * h);
    let gyro_dps = (q1.inverse() * omega_world).to_array().map(f32::to_degrees);
    (acc_g, Vec3::from(gyro_dps))
}

/// Gauss-Laguerre nodes and weights (four points): `∫ e^-u f(u) du` over
/// `[0, ∞)`, exact for polynomials up to degree 7, so a causal first-order
/// low-pass costs four evaluations instead of a fine sub-sampled convolution.
const LAGUERRE: [(f64, f64); 4] = [
    (0.322_547_689_619_392, 0.603_154_104_341_634),
    (1.745_761_101_158_346, 0.357_418_692_437_800),
    (4.536_620_296_921_128, 0.038_887_908_515_005),
    (9.395_070_912_301_133, 0.000_539_294_705_561),
];

/// The IMU's reading under a take's sensor model: placed, filtered (symmetric
/// averaging, then the causal low-pass) and tilted; before bias, scale and noise.
pub fn imu_reading(
    plan: &Plan,
    subject: &SimSubject,
    side: Side,
    model: &InsoleSensorModel,
    t: f64,
) -> (Vec3, Vec3) {
    let h = model.filter.averaging_half_width_s;
    let tau = model.filter.causal_time_constant_s;
    let (acc, gyro) = if tau > 0.0 {
        let mut sum = (Vec3::ZERO, Vec3::ZERO);
        for (x, w) in LAGUERRE {
            let (a, g) = imu_averaged(plan, subject, side, model.imu_along, h, t - tau * x);
            sum.0 += a * w as f32;
            sum.1 += g * w as f32;
        }
        sum
    } else {
        imu_averaged(plan, subject, side, model.imu_along, h, t)
    };
    let tilt = model.tilt();
    if tilt == Quat::IDENTITY {
        (acc, gyro)
    } else {
        let inv = tilt.inverse();
        (inv * acc, inv * gyro)
    }
}

/// World-frame angular velocity (rad/s) turning `a` into `b` over `dt` seconds.
pub fn angular_velocity(a: Quat, b: Quat, dt: f64) -> Vec3 {
    let mut d = b * a.inverse();
    if d.w < 0.0 {
        d = -d;
    }
    let (axis, angle) = d.to_axis_angle();
    if angle.abs() < 1e-9 {
        return Vec3::ZERO;
    }
    axis * angle / dt as f32
}

/// One insole's sensors for a take: noise generator and per-take biases.
pub struct InsoleSensor {
    pub side: Side,
    pub model: InsoleSensorModel,
    noise: InsoleNoise,
    acc_bias: Vec3,
    gyro_bias: Vec3,
    normal: Normal<f32>,
}

impl InsoleSensor {
    pub fn new(
        side: Side,
        model: &InsoleSensorModel,
        noise: &InsoleNoise,
        rng: &mut impl Rng,
    ) -> InsoleSensor {
        let normal = Normal::new(0.0f32, 1.0).expect("unit normal");
        let mut n3 =
            |s: f32| Vec3::new(normal.sample(rng), normal.sample(rng), normal.sample(rng)) * s;
        InsoleSensor {
            side,
            model: *model,
            acc_bias: n3(noise.acceleration_bias_std_g),
            gyro_bias: n3(noise.angular_rate_bias_std_dps),
            noise: noise.clone(),
            normal,
        }
    }

    /// The sample the insole records at suit time `t`, stamped `device_time_s`.
    #[allow(clippy::too_many_arguments)]
    pub fn measure(
        &self,
        rng: &mut impl Rng,
        plan: &Plan,
        subject: &SimSubject,
        patterns: &CellPatterns,
        cells_n: &[f32; CELL_COUNT],
        t: f64,
        device_time_s: f64,
    ) -> InsoleSample {
        let n = &self.noise;
        let mut pressure = [0.0f32; CELL_COUNT];
        for i in 0..CELL_COUNT {
            let p = cells_n[i] / patterns.areas_cm2[i] * self.model.pressure_gain;
            let std = n.pressure_std_n_cm2 + n.pressure_std_per_n_cm2 * p;
            let noisy = p + std * self.normal.sample(rng);
            pressure[i] = quantise(noisy.max(0.0), PRESSURE_STEP_N_CM2);
        }
        let (acc, gyro) = imu_reading(plan, subject, self.side, &self.model, t);
        let impact = self.impact(plan, t);
        let mut g = |s: f32| self.normal.sample(rng) * s;
        let m = &self.model;
        let acc = acc * m.acceleration_scale
            + Vec3::from(m.acceleration_bias_g)
            + self.acc_bias
            + Vec3::new(
                g(n.acceleration_std_g),
                g(n.acceleration_std_g),
                g(n.acceleration_std_g) + impact,
            );
        let gyro = gyro
            + self.gyro_bias
            + Vec3::new(
                g(n.angular_rate_std_dps),
                g(n.angular_rate_std_dps),
                g(n.angular_rate_std_dps),
            );
        let acceleration_g = acc
            .clamp(Vec3::splat(-16.0), Vec3::splat(16.0))
            .to_array()
            .map(|x| quantise(x, ACCELERATION_STEP_G));
        let gyro = if m.gyro == Gyro::Flat {
            Vec3::ZERO
        } else {
            gyro
        };
        let angular_rate_dps = gyro
            .clamp(Vec3::splat(-2000.0), Vec3::splat(2000.0))
            .to_array()
            .map(|x| quantise(x, ANGULAR_RATE_STEP_DPS));
        let total: f32 = pressure
            .iter()
            .zip(&patterns.areas_cm2)
            .map(|(p, a)| p * a)
            .sum();
        let cop = if total > COP_MIN_FORCE_N {
            let mut c = Vec2::ZERO;
            for i in 0..CELL_COUNT {
                c += pressure[i] * patterns.areas_cm2[i] * Vec2::from(CELL_CENTRES[i]);
            }
            c / total
        } else {
            Vec2::ZERO
        };
        InsoleSample {
            side: self.side,
            device_time_s,
            pressure_n_cm2: pressure,
            acceleration_g: Vec3::from(acceleration_g),
            angular_rate_dps: Vec3::from(angular_rate_dps),
            total_force_n: total.round(),
            cop,
        }
    }

    fn impact(&self, plan: &Plan, t: f64) -> f32 {
        if self.noise.impact_g == 0.0 {
            return 0.0;
        }
        let stances = plan.stances(self.side);
        let i = stances.partition_point(|s| s.t_on <= t);
        let Some(s) = i.checked_sub(1).map(|i| &stances[i]) else {
            return 0.0;
        };
        let dt = t - s.t_on;
        if !(0.0..0.06).contains(&dt) || s.pitch_on_rad == 0.0 {
            return 0.0;
        }
        self.noise.impact_g
            * (-(dt / 0.012)).exp() as f32
            * (2.0 * std::f64::consts::PI * 35.0 * dt).sin() as f32
    }
}
