//! Vertical ground reaction forces from insole pressures, in body-weight
//! fractions: `f_i = p_i [N/cm²] * A_i [cm²] / (9.81 * m [kg])`.

use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::insole::cell_areas_cm2;

/// Standard gravity of UnderPressure's normalisation, m/s².
pub const G: f32 = 9.81;

#[derive(Debug, thiserror::Error, PartialEq)]
pub enum VgrfError {
    #[error("insole size {0} has no cell areas (OpenGo sizes are 1..=8)")]
    Size(u8),
    #[error("body mass must be a positive number of kilograms, got {0}")]
    Mass(f32),
}

/// Per-cell vGRF (body weights) from pressures (N/cm²); NaN stays NaN.
pub fn vgrf(
    pressure_n_cm2: &[f32; CELL_COUNT],
    insole_size: u8,
    mass_kg: f32,
) -> Result<[f32; CELL_COUNT], VgrfError> {
    let areas = cell_areas_cm2(insole_size).ok_or(VgrfError::Size(insole_size))?;
    if !(mass_kg.is_finite() && mass_kg > 0.0) {
        return Err(VgrfError::Mass(mass_kg));
    }
    let bw = G * mass_kg;
    Ok(std::array::from_fn(|i| pressure_n_cm2[i] * areas[i] / bw))
}

/// Centre of pressure of one foot's per-cell vGRFs (any non-negative weights:
/// measured or estimated), mm in the insole frame (x toward the toes, y medial),
/// from Moticon's normalised cell centres scaled by the insole's length and
/// width in metres; NaN when the foot carries nothing.
pub fn centre_of_pressure_mm(vgrf: &[f32; CELL_COUNT], length_m: f32, width_m: f32) -> [f32; 2] {
    let total: f32 = vgrf.iter().sum();
    if total <= 0.0 {
        return [f32::NAN; 2];
    }
    let (mut x, mut y) = (0.0, 0.0);
    for (f, c) in vgrf.iter().zip(underfoot_drivers::insole::CELL_CENTRES) {
        x += f * c[0];
        y += f * c[1];
    }
    [x / total * length_m * 1000.0, y / total * width_m * 1000.0]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hand_computed_cell() {
        // 4 N/cm² on cell 1 of a size-6 insole (11.304717 cm²), 70 kg:
        // 4 * 11.304717 / (9.81 * 70) = 45.218868 / 686.7 = 0.0658495.
        let mut p = [0.0; CELL_COUNT];
        p[0] = 4.0;
        let f = vgrf(&p, 6, 70.0).unwrap();
        assert!((f[0] - 0.065_849_5).abs() < 1e-6, "{}", f[0]);
        assert_eq!(vgrf(&p, 9, 70.0), Err(VgrfError::Size(9)));
        assert_eq!(vgrf(&p, 6, -3.0), Err(VgrfError::Mass(-3.0)));
    }
}
