//! Insole samples: one instant of one 16-cell pressure insole.

use glam::{Vec2, Vec3};

use crate::body::Side;

/// Number of pressure cells of a Moticon OpenGo insole.
pub const CELL_COUNT: usize = 16;

/// One sample of one insole, stamped with that insole's own clock.
#[derive(Clone, Debug, PartialEq)]
pub struct InsoleSample {
    pub side: Side,
    /// Seconds on the insole's clock as exported (the text export's `time` column).
    pub device_time_s: f64,
    /// Pressure of cells 1..16 (index 0..15), N/cm², multiples of 0.25.
    pub pressure_n_cm2: [f32; CELL_COUNT],
    /// Acceleration in g in the insole frame, gravity included.
    pub acceleration_g: Vec3,
    /// Angular rate in degrees per second in the insole frame.
    pub angular_rate_dps: Vec3,
    /// Total force in newtons, `round(sum A_i p_i)`.
    pub total_force_n: f32,
    /// Centre of pressure in the normalised insole frame, -0.5..+0.5: X along the
    /// foot (toe positive), Y across (medial positive on both feet).
    pub cop: Vec2,
}
