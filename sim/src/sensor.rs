//! The sensor model of a take: what differs from one lab's recording to the
//! next while the body does the same thing. Where the insole's IMU sits and how
//! it is tilted, how it filters, whether its gyroscope reached the export, its
//! bias and scale; how much the pressure cells under-read; what the suit's
//! software wrote (rate, derived elements, centre of mass), its noise and its
//! dropped frames.
//!
//! [`SensorModels::Fixed`] is the model every earlier take was made with, so that
//! fixed-model takes stay byte for byte what they were; [`SensorModels::Random`]
//! draws a model per take from its seed (on a stream of its own, so the body and
//! the clocks do not change) and the truth records it.

use std::fmt;
use std::str::FromStr;

use glam::{Quat, Vec3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;

/// Which sensor model a take gets.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum SensorModels {
    /// The simulator's reference model (what [`SensorModel::fixed`] gives).
    #[default]
    Fixed,
    /// A model drawn per take from its seed.
    Random,
}

impl FromStr for SensorModels {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "fixed" => Ok(SensorModels::Fixed),
            "random" => Ok(SensorModels::Random),
            other => Err(format!(
                "unknown sensor models {other:?}: expected fixed or random"
            )),
        }
    }
}

impl fmt::Display for SensorModels {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            SensorModels::Fixed => "fixed",
            SensorModels::Random => "random",
        })
    }
}

/// What reached the export of the insole's angular rate.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Gyro {
    Present,
    /// The columns exist but every field is empty.
    Absent,
    /// The columns hold zeros (a disabled sensor, as some exports write it).
    Flat,
}

/// The insole IMU's filtering before it is read at 100 Hz.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct ImuFilter {
    /// Half-width of the symmetric (zero-phase) averaging, seconds: the
    /// acceleration is a second difference over ± this, the angular rate the
    /// rotation over the same span.
    pub averaging_half_width_s: f64,
    /// Time constant of a causal first-order low-pass after it, seconds (0:
    /// none). It delays the IMU against the pressure cells by about this much.
    pub causal_time_constant_s: f64,
}

/// One insole's sensors.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InsoleSensorModel {
    /// The IMU's position along the insole, in Moticon's normalised length
    /// (-0.5 heel edge, 0 centre, +0.5 toe edge); across the insole it is centred.
    pub imu_along: f32,
    /// The IMU frame's rotation against the insole's (w, x, y, z).
    pub imu_tilt_wxyz: [f32; 4],
    pub filter: ImuFilter,
    pub gyro: Gyro,
    /// Accelerometer reading = scale x truth + bias (g), per take.
    pub acceleration_scale: f32,
    pub acceleration_bias_g: [f32; 3],
    /// Pressure reading = gain x true pressure: insoles under-read the load.
    pub pressure_gain: f32,
}

impl InsoleSensorModel {
    pub fn tilt(&self) -> Quat {
        let [w, x, y, z] = self.imu_tilt_wxyz;
        Quat::from_xyzw(x, y, z, w)
    }
}

/// What the suit's software wrote.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SuitSensorModel {
    pub rate_hz: f64,
    /// MVN's velocity, acceleration and angular elements.
    pub derivatives: bool,
    /// MVN's `centerOfMass` element (position, velocity, acceleration).
    pub centre_of_mass: bool,
    /// Standard deviation of white noise on every written position, metres.
    pub position_noise_m: f32,
    /// Standard deviation per axis of the rotation vector of white noise on
    /// every written orientation, radians.
    pub orientation_noise_rad: f32,
    /// Frames left out of the file (lost by the network stream or the software),
    /// per minute, each a run of 1 to 3.
    pub dropped_runs_per_minute: f64,
}

/// A take's whole sensor model, recorded in its truth.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SensorModel {
    pub models: SensorModels,
    pub insoles: [InsoleSensorModel; 2],
    pub suit: SuitSensorModel,
}

/// The reference IMU averaging, seconds (see [`ImuFilter`]).
pub const REFERENCE_AVERAGING_S: f64 = 0.01;

impl SensorModel {
    /// The reference model: IMU at the insole's centre, untilted, averaging over
    /// ±10 ms with no delay, gyroscope present, exact pressures; a 240 Hz suit
    /// without noise or dropped frames.
    pub fn fixed(derivatives: bool) -> SensorModel {
        let insole = InsoleSensorModel {
            imu_along: 0.0,
            imu_tilt_wxyz: [1.0, 0.0, 0.0, 0.0],
            filter: ImuFilter {
                averaging_half_width_s: REFERENCE_AVERAGING_S,
                causal_time_constant_s: 0.0,
            },
            gyro: Gyro::Present,
            acceleration_scale: 1.0,
            acceleration_bias_g: [0.0; 3],
            pressure_gain: 1.0,
        };
        SensorModel {
            models: SensorModels::Fixed,
            insoles: [insole; 2],
            suit: SuitSensorModel {
                rate_hz: 240.0,
                derivatives,
                centre_of_mass: true,
                position_noise_m: 0.0,
                orientation_noise_rad: 0.0,
                dropped_runs_per_minute: 0.0,
            },
        }
    }

    /// A model drawn from `seed`: the two insoles are one product (same IMU
    /// position, filter and gyroscope state), each with its own tilt, bias,
    /// scale and pressure gain.
    pub fn random(seed: u64) -> SensorModel {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x5e45_0a0d_e150_0001);
        let imu_along = rng.random_range(-0.35f32..0.3);
        let filter = ImuFilter {
            averaging_half_width_s: rng.random_range(0.002..0.02),
            causal_time_constant_s: if rng.random_bool(0.6) {
                rng.random_range(0.0..0.02)
            } else {
                0.0
            },
        };
        let gyro = match rng.random_range(0..5) {
            0 => Gyro::Absent,
            1 => Gyro::Flat,
            _ => Gyro::Present,
        };
        let mut side = || {
            let axis = Vec3::new(
                rng.random_range(-1.0f32..1.0),
                rng.random_range(-1.0..1.0),
                rng.random_range(-1.0..1.0),
            )
            .try_normalize()
            .unwrap_or(Vec3::X);
            let tilt = Quat::from_axis_angle(axis, rng.random_range(0.0f32..10.0).to_radians());
            InsoleSensorModel {
                imu_along,
                imu_tilt_wxyz: [tilt.w, tilt.x, tilt.y, tilt.z],
                filter,
                gyro,
                acceleration_scale: rng.random_range(0.97..1.03),
                acceleration_bias_g: std::array::from_fn(|_| rng.random_range(-0.05..0.05)),
                pressure_gain: rng.random_range(0.7..1.05),
            }
        };
        let insoles = [side(), side()];
        let derivatives = rng.random_bool(0.5);
        SensorModel {
            models: SensorModels::Random,
            insoles,
            suit: SuitSensorModel {
                rate_hz: if rng.random_bool(0.25) { 60.0 } else { 240.0 },
                derivatives,
                centre_of_mass: rng.random_bool(0.5),
                position_noise_m: rng.random_range(0.0..0.0005),
                orientation_noise_rad: rng.random_range(0.0f32..0.5).to_radians(),
                dropped_runs_per_minute: rng.random_range(0.0..3.0),
            },
        }
    }

    pub fn draw(models: SensorModels, derivatives: bool, seed: u64) -> SensorModel {
        match models {
            SensorModels::Fixed => SensorModel::fixed(derivatives),
            SensorModels::Random => SensorModel::random(seed),
        }
    }

    /// The classes a benchmark reports figures by: (what, class) pairs.
    pub fn classes(&self) -> Vec<(&'static str, String)> {
        let i = &self.insoles[0];
        let s = &self.suit;
        let position = match i.imu_along {
            x if x < -0.15 => "heel",
            x if x < 0.1 => "midfoot",
            _ => "forefoot",
        };
        let filter = if i.filter.causal_time_constant_s > 0.0 {
            if i.filter.causal_time_constant_s < 0.01 {
                "causal < 10 ms"
            } else {
                "causal 10-20 ms"
            }
        } else {
            "zero-phase"
        };
        let gyro = match i.gyro {
            Gyro::Present => "present",
            Gyro::Absent => "absent",
            Gyro::Flat => "flat",
        };
        // In the order a sync would use them.
        let acceleration = match (s.centre_of_mass, s.derivatives) {
            (true, _) => "centre of mass element",
            (false, true) => "acceleration element",
            (false, false) => "positions only",
        };
        let noise = match s.position_noise_m {
            x if x < 1e-4 => "< 0.1 mm",
            x if x < 3e-4 => "0.1-0.3 mm",
            _ => "0.3-0.5 mm",
        };
        vec![
            ("IMU position", position.to_string()),
            ("IMU filter", filter.to_string()),
            ("gyroscope", gyro.to_string()),
            ("suit acceleration", acceleration.to_string()),
            ("position noise", noise.to_string()),
            ("suit rate", format!("{} Hz", s.rate_hz)),
        ]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn random_models_vary_within_their_ranges_and_repeat_by_seed() {
        let models: Vec<SensorModel> = (0..200).map(SensorModel::random).collect();
        assert_eq!(models[17], SensorModel::random(17));
        let count = |f: &dyn Fn(&SensorModel) -> bool| models.iter().filter(|m| f(m)).count();
        assert!(count(&|m| m.suit.rate_hz == 60.0) > 20);
        assert!(count(&|m| !m.suit.derivatives && !m.suit.centre_of_mass) > 20);
        assert!(count(&|m| m.insoles[0].gyro == Gyro::Absent) > 20);
        assert!(count(&|m| m.insoles[0].gyro == Gyro::Flat) > 20);
        assert!(count(&|m| m.insoles[0].filter.causal_time_constant_s > 0.01) > 20);
        for m in &models {
            let tilt = m.insoles[0].tilt();
            assert!(tilt.angle_between(Quat::IDENTITY) <= 10f32.to_radians() + 1e-5);
            assert!((-0.35..0.3).contains(&m.insoles[1].imu_along));
            assert!(m.suit.position_noise_m < 0.0005);
            assert!((0.7..1.05).contains(&m.insoles[0].pressure_gain));
        }
        assert_eq!("random".parse::<SensorModels>(), Ok(SensorModels::Random));
        assert!("other".parse::<SensorModels>().is_err());
    }
}
