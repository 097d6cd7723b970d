//! The contact function Γ of UnderPressure: heel and toe contact labels from
//! per-cell vGRFs (body-weight fractions). One implementation, used on measured
//! vGRFs by the dataset and on estimated ones by the models.

use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::insole::{HEEL_CELLS, TOE_CELLS};

/// Γ's parameters, UnderPressure's values by default.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ContactParams {
    /// Taps of the temporal Gaussian, centred, frames.
    pub smoothing_taps: usize,
    /// Its standard deviation, frames.
    pub smoothing_sigma_frames: f64,
    /// A foot touches with at least this total vGRF, body weights.
    pub foot_threshold_bw: f32,
    /// A location (heel, toes) with at least this rescaled vGRF, body weights.
    pub location_threshold_bw: f32,
    /// The centred majority filter's window, frames (odd).
    pub majority_window: usize,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            smoothing_taps: 5,
            smoothing_sigma_frames: 1.667,
            foot_threshold_bw: 0.10,
            location_threshold_bw: 0.05,
            majority_window: 11,
        }
    }
}

/// Heel and toe contact of one foot per frame.
#[derive(Clone, Debug, PartialEq)]
pub struct FootContacts {
    pub heel: Vec<bool>,
    pub toe: Vec<bool>,
}

fn gaussian(taps: usize, sigma: f64) -> Vec<f32> {
    let half = (taps / 2) as isize;
    let w: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 / sigma).powi(2)).exp())
        .collect();
    let sum: f64 = w.iter().sum();
    w.iter().map(|x| (x / sum) as f32).collect()
}

/// Γ on one foot's per-cell vGRFs, frames in time order.
///
/// 1. each cell is smoothed over time with the normalised Gaussian (edges
///    replicated);
/// 2. total `F` = all 16 cells, heel `H` = cells 1–4, toes `T` = cells 9–16,
///    rescaled so that `H + T = F` (0 when `H + T = 0`);
/// 3. a location touches where `F >= foot_threshold` and its rescaled force
///    `>= location_threshold`;
/// 4. the centred majority filter (window mean > 0.5, edges replicated) is
///    applied until the labels stop changing.
pub fn contacts(vgrf: &[[f32; CELL_COUNT]], params: &ContactParams) -> FootContacts {
    let n = vgrf.len();
    let w = gaussian(
        params.smoothing_taps.max(1) | 1,
        params.smoothing_sigma_frames,
    );
    let half = (w.len() / 2) as isize;
    let mut heel = Vec::with_capacity(n);
    let mut toe = Vec::with_capacity(n);
    for i in 0..n as isize {
        let mut cells = [0.0f32; CELL_COUNT];
        for (k, wk) in w.iter().enumerate() {
            let j = (i + k as isize - half).clamp(0, n as isize - 1) as usize;
            for c in 0..CELL_COUNT {
                cells[c] += wk * vgrf[j][c];
            }
        }
        let f: f32 = cells.iter().sum();
        let h: f32 = cells[HEEL_CELLS].iter().sum();
        let t: f32 = cells[TOE_CELLS].iter().sum();
        let (h, t) = if h + t > 0.0 {
            (h * f / (h + t), t * f / (h + t))
        } else {
            (0.0, 0.0)
        };
        let foot = f >= params.foot_threshold_bw;
        heel.push(foot && h >= params.location_threshold_bw);
        toe.push(foot && t >= params.location_threshold_bw);
    }
    FootContacts {
        heel: majority(heel, params.majority_window),
        toe: majority(toe, params.majority_window),
    }
}

/// The centred majority filter repeated until nothing changes.
pub fn majority(mut labels: Vec<bool>, window: usize) -> Vec<bool> {
    let n = labels.len();
    let half = (window / 2) as isize;
    let size = (2 * half + 1) as usize;
    // Each pass can only shrink the set of frames that disagree with their
    // neighbourhood; n passes bound the loop.
    for _ in 0..n.max(1) {
        let next: Vec<bool> = (0..n as isize)
            .map(|i| {
                let on = (-half..=half)
                    .filter(|k| labels[(i + k).clamp(0, n as isize - 1) as usize])
                    .count();
                on * 2 > size
            })
            .collect();
        if next == labels {
            break;
        }
        labels = next;
    }
    labels
}

#[cfg(test)]
mod tests {
    use super::*;

    fn foot(heel: f32, toe: f32, mid: f32) -> [f32; CELL_COUNT] {
        let mut c = [0.0; CELL_COUNT];
        for i in HEEL_CELLS {
            c[i] = heel / 4.0;
        }
        for i in TOE_CELLS {
            c[i] = toe / 8.0;
        }
        c[4..8].iter_mut().for_each(|x| *x = mid / 4.0);
        c
    }

    #[test]
    fn gaussian_taps_are_underpressures() {
        let w = gaussian(5, 1.667);
        // exp(-k^2 / (2 * 1.667^2)) for k = 0, 1, 2, normalised.
        let raw = [0.48694f32, 0.83549, 1.0, 0.83549, 0.48694];
        let s: f32 = raw.iter().sum();
        for (a, b) in w.iter().zip(raw) {
            assert!((a - b / s).abs() < 1e-4, "{a} vs {}", b / s);
        }
    }

    #[test]
    fn rescaling_gives_midfoot_load_to_heel_and_toes() {
        // F = 0.3 with 0.2 on the midfoot: H = 0.02 and T = 0.08 rescale to 0.06
        // and 0.24, so both touch although the raw heel is under 0.05.
        let frames = vec![foot(0.02, 0.08, 0.2); 30];
        let c = contacts(&frames, &ContactParams::default());
        assert!(c.heel.iter().all(|x| *x) && c.toe.iter().all(|x| *x));
        // F below 0.10: nothing touches, whatever the locations carry.
        let light = vec![foot(0.04, 0.05, 0.0); 30];
        let c = contacts(&light, &ContactParams::default());
        assert!(!c.heel.iter().any(|x| *x) && !c.toe.iter().any(|x| *x));
    }

    #[test]
    fn majority_removes_runs_of_five_frames_and_keeps_runs_of_six() {
        // Window 11: a frame stays on with at least 6 of 11 neighbours on.
        let mut labels = vec![false; 60];
        labels[10..15].iter_mut().for_each(|x| *x = true);
        labels[30..36].iter_mut().for_each(|x| *x = true);
        let out = majority(labels, 11);
        assert!(!out[..29].iter().any(|x| *x));
        assert!(out[30..36].iter().all(|x| *x) && !out[36..].iter().any(|x| *x));
    }

    #[test]
    fn a_long_contact_is_kept_with_its_edges() {
        let mut frames = vec![foot(0.0, 0.0, 0.0); 60];
        for f in frames.iter_mut().skip(20).take(20) {
            *f = foot(0.5, 0.5, 0.0);
        }
        let c = contacts(&frames, &ContactParams::default());
        // The smoothing moves each edge by at most two frames.
        assert!(c.heel[22..38].iter().all(|x| *x) && c.toe[22..38].iter().all(|x| *x));
        assert!(!c.heel[..17].iter().any(|x| *x) && !c.heel[43..].iter().any(|x| *x));
    }

    #[test]
    fn majority_filter_converges_on_alternating_labels() {
        let labels: Vec<bool> = (0..40).map(|i| i % 2 == 0).collect();
        let out = majority(labels, 11);
        assert_eq!(out, majority(out.clone(), 11));
    }
}
