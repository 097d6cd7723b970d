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

/// Cell areas in cm² of the two insole sizes Moticon publishes exactly (cells 1..16).
const AREAS_SIZE_4_CM2: [f32; CELL_COUNT] = [
    9.461907, 8.415483, 10.215211, 10.031301, 10.039822, 9.951157, 13.936636, 13.902281, 11.974284,
    9.510015, 9.57705, 9.693796, 7.969558, 7.80254, 9.645974, 5.00963,
];
const AREAS_SIZE_6_CM2: [f32; CELL_COUNT] = [
    11.304717, 10.080913, 12.20827, 11.987248, 11.995275, 11.900034, 16.46554, 16.648794,
    14.309171, 11.364369, 11.437859, 11.578979, 9.409321, 9.276507, 11.459961, 5.939791,
];

/// Outline growth per size step: length x1.05, width x1.04 (Moticon's size chart),
/// so areas grow by their product.
const LENGTH_STEP: f32 = 1.05;
const WIDTH_STEP: f32 = 1.04;

/// Cell centres (X, Y) in Moticon's normalised insole frame, -0.5..+0.5: X along the
/// foot (heel negative), Y across (medial positive on both feet). Cells 1..16.
pub const CELL_CENTRES: [[f32; 2]; CELL_COUNT] = [
    [-0.404, 0.109],
    [-0.416, -0.166],
    [-0.266, 0.089],
    [-0.288, -0.225],
    [-0.125, 0.061],
    [-0.152, -0.273],
    [0.080, 0.242],
    [-0.012, -0.392],
    [0.256, 0.274],
    [0.241, 0.064],
    [0.226, -0.116],
    [0.207, -0.294],
    [0.170, -0.462],
    [0.413, 0.178],
    [0.408, -0.082],
    [0.359, -0.313],
];

/// Heel contact group (cells 1–4, 0-based indices) and toe group (cells 9–16).
pub const HEEL_CELLS: std::ops::Range<usize> = 0..4;
pub const TOE_CELLS: std::ops::Range<usize> = 8..16;

/// Whether `size`'s cell areas are Moticon's published figures (4 and 6) rather than
/// derived by the outline scaling.
pub fn areas_are_published(size: u8) -> bool {
    matches!(size, 4 | 6)
}

/// Cell areas in cm² for an OpenGo insole size (1..=8). Sizes 4 and 6 are Moticon's
/// figures; the others are scaled from the nearer of the two by x1.05 x 1.04 per
/// size step (the outline chart), which reproduces the fitted size-3 and size-7
/// areas within 0.5 %.
pub fn cell_areas_cm2(size: u8) -> Option<[f32; CELL_COUNT]> {
    let (base, from) = match size {
        1..=4 => (AREAS_SIZE_4_CM2, 4),
        5..=8 => (AREAS_SIZE_6_CM2, 6),
        _ => return None,
    };
    let factor = (LENGTH_STEP * WIDTH_STEP).powi(i32::from(size) - from);
    Some(base.map(|a| a * factor))
}

/// Insole outline (length along the foot, width across), metres: size 4 is
/// 0.2486 x 0.0902, size 6 is 0.2742 x 0.0975, scaled per size step otherwise.
pub fn outline_m(size: u8) -> Option<(f32, f32)> {
    let (length, width, from) = match size {
        1..=4 => (0.2486, 0.0902, 4),
        5..=8 => (0.2742, 0.0975, 6),
        _ => return None,
    };
    let steps = i32::from(size) - from;
    Some((
        length * LENGTH_STEP.powi(steps),
        width * WIDTH_STEP.powi(steps),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn derived_areas_match_the_fitted_sizes() {
        // moticon.md's fits to sample exports: size 3 cell 1 = 8.67, size 7 cell 1 = 12.37.
        let a3 = cell_areas_cm2(3).unwrap();
        let a7 = cell_areas_cm2(7).unwrap();
        assert!((a3[0] - 8.67).abs() < 0.05, "{}", a3[0]);
        assert!((a7[0] - 12.37).abs() < 0.06, "{}", a7[0]);
        assert_eq!(cell_areas_cm2(6).unwrap()[15], 5.939791);
        assert!(cell_areas_cm2(0).is_none() && cell_areas_cm2(9).is_none());
        assert!(areas_are_published(4) && !areas_are_published(5));
    }

    #[test]
    fn outline_steps_between_published_sizes() {
        let (l5, w5) = outline_m(5).unwrap();
        assert!((l5 - 0.2742 / 1.05).abs() < 1e-4 && (w5 - 0.0975 / 1.04).abs() < 1e-4);
        assert_eq!(outline_m(4), Some((0.2486, 0.0902)));
    }
}
