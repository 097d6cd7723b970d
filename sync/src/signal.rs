//! The insoles' accelerometer as a magnitude, independent of how the sensor is
//! mounted: the specific force (g), whose free fall at a jump measures the IMU's
//! lag behind the pressures.

use crate::track::InsoleTrack;

/// |acceleration| in g of one insole per row; NaN where the row is missing.
pub fn insole_g(insole: &InsoleTrack) -> Vec<f32> {
    insole
        .acceleration_g
        .iter()
        .zip(&insole.present)
        .map(|(a, &p)| if p { a.length() } else { f32::NAN })
        .collect()
}
