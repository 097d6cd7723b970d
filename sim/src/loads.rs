//! True ground reaction forces: the total from the vertical dynamics, shared
//! between the feet (and a chair), spread over each insole's 16 cells by a heel,
//! forefoot and toe pattern that moves the centre of pressure from heel to toes.

use glam::Vec2;
use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::insole::{CELL_CENTRES, HEEL_CELLS, TOE_CELLS, cell_areas_cm2};

use crate::feet::FootState;
use crate::plan::{G, Plan};

/// Contact thresholds of UnderPressure's labels, body-weight fractions: a foot
/// touches with at least 10 %, a location (heel, toes) with at least 5 %.
pub const FOOT_CONTACT_BW: f32 = 0.10;
pub const LOCATION_CONTACT_BW: f32 = 0.05;

/// Per-cell force fractions (each pattern sums to 1) of an insole size.
#[derive(Clone, Debug)]
pub struct CellPatterns {
    pub areas_cm2: [f32; CELL_COUNT],
    heel: [f32; CELL_COUNT],
    forefoot: [f32; CELL_COUNT],
    toes: [f32; CELL_COUNT],
}

impl CellPatterns {
    pub fn for_size(size: u8) -> CellPatterns {
        let areas_cm2 = cell_areas_cm2(size).unwrap_or_else(|| cell_areas_cm2(6).expect("size 6"));
        // Pressure falls off around each region's centre (normalised insole frame,
        // Y medial); a cell's force is its pressure times its area.
        // Each region loads only the cells under it: a lifted heel carries nothing.
        let pattern = |cx: f32, cy: f32, sx: f32, sy: f32, cells: std::ops::Range<usize>| {
            let mut w = [0.0f32; CELL_COUNT];
            for (i, c) in CELL_CENTRES.iter().enumerate() {
                if !cells.contains(&i) {
                    continue;
                }
                let dx = (c[0] - cx) / sx;
                let dy = (c[1] - cy) / sy;
                w[i] = areas_cm2[i] * (-0.5 * (dx * dx + dy * dy)).exp();
            }
            let sum: f32 = w.iter().sum();
            w.map(|x| x / sum)
        };
        CellPatterns {
            areas_cm2,
            heel: pattern(-0.37, 0.0, 0.09, 0.2, 0..6),
            forefoot: pattern(0.16, 0.05, 0.14, 0.3, 4..16),
            toes: pattern(0.40, 0.05, 0.07, 0.25, 8..16),
        }
    }

    /// Cell forces (N) of a foot carrying `force_n` in the given state.
    pub fn cells_n(&self, force_n: f32, foot: &FootState) -> [f32; CELL_COUNT] {
        let h = foot.heel_share;
        let f = (1.0 - h) * (1.0 - foot.toe_share);
        let t = (1.0 - h) * foot.toe_share;
        std::array::from_fn(|i| {
            force_n * (h * self.heel[i] + f * self.forefoot[i] + t * self.toes[i])
        })
    }
}

/// The true loads at one instant.
#[derive(Clone, Debug, PartialEq)]
pub struct Loads {
    /// Left, right: per-cell vertical force, newtons.
    pub cells_n: [[f32; CELL_COUNT]; 2],
    pub foot_n: [f32; 2],
    pub chair_n: f32,
}

impl Loads {
    /// Per-cell vGRF in body-weight fractions, `f / (9.81 m)`.
    pub fn vgrf(&self, side: usize, mass_kg: f64) -> [f32; CELL_COUNT] {
        let bw = (G * mass_kg) as f32;
        self.cells_n[side].map(|f| f / bw)
    }

    /// Centre of pressure in the normalised insole frame; (0, 0) when unloaded.
    pub fn cop(&self, side: usize) -> Vec2 {
        let total: f32 = self.cells_n[side].iter().sum();
        if total <= 0.0 {
            return Vec2::ZERO;
        }
        let mut c = Vec2::ZERO;
        for (f, xy) in self.cells_n[side].iter().zip(CELL_CENTRES) {
            c += *f * Vec2::from(xy);
        }
        c / total
    }

    /// Heel and toe contact of one foot: UnderPressure's thresholds on the true,
    /// noise-free loads (heel = cells 1–4, toes = cells 9–16, rescaled so that
    /// they add up to both feet's total, as the published contact function
    /// does). No smoothing and no majority filter: this is the instantaneous
    /// contact, against which labelling is measured.
    pub fn contacts(&self, side: usize, mass_kg: f64) -> (bool, bool) {
        let v = self.vgrf(side, mass_kg);
        let total: f32 = v.iter().sum();
        let both: f32 = total + self.vgrf(1 - side, mass_kg).iter().sum::<f32>();
        let heel: f32 = v[HEEL_CELLS].iter().sum();
        let toe: f32 = v[TOE_CELLS].iter().sum();
        if total < FOOT_CONTACT_BW || heel + toe <= 0.0 {
            return (false, false);
        }
        let k = both / (heel + toe);
        (
            heel * k >= LOCATION_CONTACT_BW,
            toe * k >= LOCATION_CONTACT_BW,
        )
    }
}

/// The loads at `t` given the total vertical force and both feet.
pub fn loads(
    plan: &Plan,
    patterns: &CellPatterns,
    total_n: f64,
    feet: &[FootState; 2],
    t: f64,
) -> Loads {
    let chair_n = (plan.chair.at(t).clamp(0.0, 1.0) * total_n) as f32;
    let on_feet = (total_n as f32 - chair_n).max(0.0);
    let bias = plan.left_bias.at(t).clamp(0.02, 0.98) as f32;
    let mut w = [
        if feet[0].on_ground {
            feet[0].loading * bias
        } else {
            0.0
        },
        if feet[1].on_ground {
            feet[1].loading * (1.0 - bias)
        } else {
            0.0
        },
    ];
    if w[0] + w[1] <= 1e-9 {
        w = [
            if feet[0].on_ground { 1.0 } else { 0.0 },
            if feet[1].on_ground { 1.0 } else { 0.0 },
        ];
    }
    let sum = w[0] + w[1];
    let foot_n = if sum > 0.0 {
        [on_feet * w[0] / sum, on_feet * w[1] / sum]
    } else {
        [0.0, 0.0]
    };
    Loads {
        cells_n: [
            patterns.cells_n(foot_n[0], &feet[0]),
            patterns.cells_n(foot_n[1], &feet[1]),
        ],
        foot_n,
        chair_n: if sum > 0.0 { chair_n } else { total_n as f32 },
    }
}
