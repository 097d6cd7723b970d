//! The insoles' IMU signals as magnitudes, independent of how the sensor is
//! mounted: the specific force (g), whose free fall marks a jump, and the
//! angular rate (dps).

use crate::track::InsoleTrack;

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
