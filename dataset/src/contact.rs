//! The contact function Γ of UnderPressure: heel and toe contact labels from
//! per-cell vGRFs (body-weight fractions) of both feet. One implementation, used
//! on measured vGRFs by the dataset and on estimated ones by the models.

use serde::{Deserialize, Serialize};
use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::insole::{HEEL_CELLS, TOE_CELLS};

/// The total that a foot's heel and toe forces are rescaled to before their
/// threshold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum LocationRescale {
    /// Both feet's total vGRF: what the published code (`Contacts.from_forces`)
    /// does, so that in double support a lightly loaded location of one foot is
    /// lifted by the other foot's load. The default.
    #[default]
    BothFeet,
    /// The foot's own total: a reading of the thesis text, kept for comparison.
    OwnFoot,
}

/// Γ's parameters, UnderPressure's values by default.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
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
    /// What heel and toe forces are rescaled to.
    #[serde(default)]
    pub location_rescale: LocationRescale,
}

impl Default for ContactParams {
    fn default() -> Self {
        ContactParams {
            smoothing_taps: 5,
            smoothing_sigma_frames: 1.667,
            foot_threshold_bw: 0.10,
            location_threshold_bw: 0.05,
            majority_window: 11,
            location_rescale: LocationRescale::BothFeet,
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

/// One foot's smoothed total, heel and toe vGRFs per frame.
fn smoothed_sums(vgrf: &[[f32; CELL_COUNT]], w: &[f32]) -> Vec<[f32; 3]> {
    let n = vgrf.len();
    let half = (w.len() / 2) as isize;
    (0..n as isize)
        .map(|i| {
            let mut cells = [0.0f32; CELL_COUNT];
            for (k, wk) in w.iter().enumerate() {
                let j = (i + k as isize - half).clamp(0, n as isize - 1) as usize;
                for c in 0..CELL_COUNT {
                    cells[c] += wk * vgrf[j][c];
                }
            }
            [
                cells.iter().sum(),
                cells[HEEL_CELLS].iter().sum(),
                cells[TOE_CELLS].iter().sum(),
            ]
        })
        .collect()
}

/// Γ on both feet's per-cell vGRFs (left, right), frames in time order; the
/// two feet must have the same number of frames (the shorter one bounds both).
///
/// 1. each cell is smoothed over time with the normalised Gaussian (edges
///    replicated);
/// 2. per foot: total `F` = its 16 cells, heel `H` = cells 1–4, toes `T` =
///    cells 9–16, rescaled so that `H + T` equals the total of both feet (or
///    the foot's own `F`, see `LocationRescale`), 0 when `H + T = 0`;
/// 3. a location touches where its foot's `F >= foot_threshold` and its
///    rescaled force `>= location_threshold`;
/// 4. the centred majority filter (window mean > 0.5, edges replicated) is
///    applied until the labels stop changing.
pub fn contacts(feet: [&[[f32; CELL_COUNT]]; 2], params: &ContactParams) -> [FootContacts; 2] {
    let w = gaussian(
        params.smoothing_taps.max(1) | 1,
        params.smoothing_sigma_frames,
    );
    let n = feet[0].len().min(feet[1].len());
    let sums = feet.map(|f| smoothed_sums(&f[..n], &w));
    let mut raw: [[Vec<bool>; 2]; 2] = Default::default();
    for i in 0..n {
        let both = sums[0][i][0] + sums[1][i][0];
        for (s, foot) in sums.iter().enumerate() {
            let [f, h, t] = foot[i];
            let target = match params.location_rescale {
                LocationRescale::BothFeet => both,
                LocationRescale::OwnFoot => f,
            };
            let (h, t) = if h + t > 0.0 {
                {
                    // The ratio first, as the published code multiplies by it.
                    let r = target / (h + t);
                    (h * r, t * r)
                }
            } else {
                (0.0, 0.0)
            };
            let touches = f >= params.foot_threshold_bw;
            raw[s][0].push(touches && h >= params.location_threshold_bw);
            raw[s][1].push(touches && t >= params.location_threshold_bw);
        }
    }
    raw.map(|[heel, toe]| FootContacts {
        heel: majority(heel, params.majority_window),
        toe: majority(toe, params.majority_window),
    })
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
        // (Single support: the other foot carries nothing.)
        let frames = vec![foot(0.02, 0.08, 0.2); 30];
        let none = vec![foot(0.0, 0.0, 0.0); 30];
        let [c, _] = contacts([&frames, &none], &ContactParams::default());
        assert!(c.heel.iter().all(|x| *x) && c.toe.iter().all(|x| *x));
        // F below 0.10: nothing touches, whatever the locations carry, even
        // with the other foot loaded.
        let light = vec![foot(0.04, 0.05, 0.0); 30];
        let heavy = vec![foot(0.4, 0.5, 0.0); 30];
        let [c, _] = contacts([&light, &heavy], &ContactParams::default());
        assert!(!c.heel.iter().any(|x| *x) && !c.toe.iter().any(|x| *x));
    }

    #[test]
    fn double_support_rescales_to_both_feet_as_published() {
        // Each foot carries 0.5 BW; the left one 0.02 on the heel, 0.30 on the
        // toes and 0.18 on the midfoot. Published Γ: the heel becomes
        // 0.02 * (0.5 + 0.5) / 0.32 = 0.0625 BW >= 0.05, a contact; rescaled to
        // its own foot it would be 0.02 * 0.5 / 0.32 = 0.03125 BW, none.
        let left = vec![foot(0.02, 0.30, 0.18); 40];
        let right = vec![foot(0.25, 0.25, 0.0); 40];
        let published = contacts([&left, &right], &ContactParams::default());
        assert!(published[0].heel.iter().all(|x| *x));
        assert!(published[0].toe.iter().all(|x| *x));
        assert!(published[1].heel.iter().all(|x| *x) && published[1].toe.iter().all(|x| *x));
        let own = ContactParams {
            location_rescale: LocationRescale::OwnFoot,
            ..ContactParams::default()
        };
        let per_foot = contacts([&left, &right], &own);
        assert!(!per_foot[0].heel.iter().any(|x| *x));
        assert!(per_foot[0].toe.iter().all(|x| *x));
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
        let none = vec![foot(0.0, 0.0, 0.0); 60];
        let [c, _] = contacts([&frames, &none], &ContactParams::default());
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
