//! The optimal-thresholds baseline (OT): a location is in contact where its
//! joint is lower than `h` metres and moved less than `v` metres since the last
//! frame (100 Hz); the heel follows the foot (ankle) segment, the toe the toe
//! segment. `h` and `v` maximise F1 on the training takes by a recursive grid
//! search that narrows around the best cell.

use serde::{Deserialize, Serialize};
use underfoot_drivers::body::{Segment, Side};

use crate::data::{POSITION_CHANNELS, TakeData};
use crate::metrics::Confusion;

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Thresholds {
    /// Joint height below which a location may be in contact, metres (Z up).
    pub height_m: f64,
    /// Displacement per 100 Hz frame below which it may be in contact, metres.
    pub displacement_m: f64,
}

/// The joints of the four labels: left heel, left toe, right heel, right toe.
pub fn label_segments() -> [Segment; 4] {
    [
        Segment::foot(Side::Left),
        Segment::toe(Side::Left),
        Segment::foot(Side::Right),
        Segment::toe(Side::Right),
    ]
}

/// Height and frame-to-frame displacement of each label's joint, frames x 4.
pub fn joint_features(positions: &[f32], frames: usize) -> Vec<[(f32, f32); 4]> {
    let segs = label_segments();
    let at = |k: usize, s: Segment| {
        let o = k * POSITION_CHANNELS + 3 * s.index();
        [positions[o], positions[o + 1], positions[o + 2]]
    };
    (0..frames)
        .map(|k| {
            // The first frame has no predecessor: it takes the next frame's motion.
            let (a, b) = if k == 0 {
                (0, 1.min(frames - 1))
            } else {
                (k - 1, k)
            };
            std::array::from_fn(|l| {
                let (p, q) = (at(a, segs[l]), at(b, segs[l]));
                let d =
                    ((q[0] - p[0]).powi(2) + (q[1] - p[1]).powi(2) + (q[2] - p[2]).powi(2)).sqrt();
                (at(k, segs[l])[2], d)
            })
        })
        .collect()
}

impl Thresholds {
    /// UnderPressure's optimum on its published data.
    pub const PUBLISHED: Thresholds = Thresholds {
        height_m: 0.1142,
        displacement_m: 0.00932,
    };

    pub fn contacts(&self, positions: &[f32], frames: usize) -> Vec<[bool; 4]> {
        joint_features(positions, frames)
            .iter()
            .map(|f| {
                std::array::from_fn(|l| {
                    f64::from(f[l].0) < self.height_m && f64::from(f[l].1) < self.displacement_m
                })
            })
            .collect()
    }

    /// Grid search on the frames `spans` of takes (training frames, outside
    /// the validation windows) for the F1-best thresholds: `levels` rounds of an
    /// `n` x `n` grid, each round centred on the previous best and a quarter as
    /// wide. Labels whose insole did not measure the frame do not count.
    pub fn fit(
        spans: &[(&TakeData, std::ops::Range<usize>)],
        n: usize,
        levels: usize,
    ) -> (Thresholds, f64) {
        let mut samples: Vec<(f32, f32, bool)> = Vec::new();
        for (t, range) in spans {
            let features = joint_features(&t.positions, t.frames);
            let counted = t.label_mask(range.clone());
            for (k, keep) in range.clone().zip(counted) {
                for (l, &(height, moved)) in features[k].iter().enumerate() {
                    if keep[l] {
                        samples.push((height, moved, t.contact[k][l]));
                    }
                }
            }
        }
        let score = |th: Thresholds| {
            let mut c = Confusion::default();
            for &(h, d, truth) in &samples {
                let est = f64::from(h) < th.height_m && f64::from(d) < th.displacement_m;
                match (est, truth) {
                    (true, true) => c.true_positive += 1,
                    (true, false) => c.false_positive += 1,
                    (false, true) => c.false_negative += 1,
                    (false, false) => c.true_negative += 1,
                }
            }
            c.f1()
        };
        let (mut h_range, mut v_range) = ((0.0f64, 0.4f64), (0.0f64, 0.05f64));
        let mut best = (Thresholds::PUBLISHED, score(Thresholds::PUBLISHED));
        let n = n.max(2);
        for _ in 0..levels.max(1) {
            for i in 0..n {
                for j in 0..n {
                    let th = Thresholds {
                        height_m: h_range.0 + (h_range.1 - h_range.0) * i as f64 / (n - 1) as f64,
                        displacement_m: v_range.0
                            + (v_range.1 - v_range.0) * j as f64 / (n - 1) as f64,
                    };
                    let s = score(th);
                    if s > best.1 {
                        best = (th, s);
                    }
                }
            }
            let (hw, vw) = ((h_range.1 - h_range.0) / 4.0, (v_range.1 - v_range.0) / 4.0);
            h_range = ((best.0.height_m - hw).max(0.0), best.0.height_m + hw);
            v_range = (
                (best.0.displacement_m - vw).max(0.0),
                best.0.displacement_m + vw,
            );
        }
        best
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn take_with(heights: &[f32], contact: &[bool]) -> TakeData {
        let frames = heights.len();
        let mut positions = vec![0.0; frames * POSITION_CHANNELS];
        for (k, h) in heights.iter().enumerate() {
            for s in label_segments() {
                positions[k * POSITION_CHANNELS + 3 * s.index() + 2] = *h;
            }
        }
        TakeData {
            subject: "S1".into(),
            take: "t".into(),
            activity: "walk".into(),
            split: underfoot_dataset::Split::Train,
            insole_size: 4,
            weight_kg: 70.0,
            frames,
            positions,
            orientations: vec![],
            vgrf: vec![0.0; frames * 32],
            contact: contact.iter().map(|&c| [c; 4]).collect(),
            cop_mm: vec![[[0.0; 2]; 2]; frames],
            measured: vec![[true; 2]; frames],
        }
    }

    #[test]
    fn the_search_finds_a_separating_height() {
        // Contact at 2 cm, swing at 20 cm, with slow vertical motion between.
        let heights: Vec<f32> = (0..200)
            .map(|k| if (k / 20) % 2 == 0 { 0.02 } else { 0.20 })
            .collect();
        let contact: Vec<bool> = heights.iter().map(|&h| h < 0.1).collect();
        let t = take_with(&heights, &contact);
        let (th, f1) = Thresholds::fit(&[(&t, 0..t.frames)], 9, 4);
        assert!(f1 > 0.97, "{f1} at {th:?}");
        assert!(th.height_m > 0.02 && th.height_m <= 0.2, "{th:?}");
        let est = th.contacts(&t.positions, t.frames);
        let agree = est
            .iter()
            .zip(&t.contact)
            .filter(|(a, b)| a[0] == b[0])
            .count();
        assert!(agree >= 190, "{agree}");
    }

    #[test]
    fn frames_outside_the_spans_or_unmeasured_do_not_count() {
        // Frames 0..200 separate at 10 cm; frames 200..400 call the feet in
        // contact 20 cm up (a held-out window, or invented insole values).
        let heights: Vec<f32> = (0..400)
            .map(|k| if (k / 20) % 2 == 0 { 0.02 } else { 0.20 })
            .collect();
        let contact: Vec<bool> = (0..400).map(|k| k >= 200 || heights[k] < 0.1).collect();
        let mut t = take_with(&heights, &contact);
        let (_, f1_all) = Thresholds::fit(&[(&t, 0..400)], 9, 4);
        let (th, f1) = Thresholds::fit(&[(&t, 0..200)], 9, 4);
        assert!(f1 > 0.97 && th.height_m < 0.2, "{f1} at {th:?}");
        assert!(f1_all < 0.9, "{f1_all}");
        for m in &mut t.measured[200..] {
            *m = [false, false];
        }
        let (th_masked, f1_masked) = Thresholds::fit(&[(&t, 0..400)], 9, 4);
        assert_eq!((th_masked, f1_masked), (th, f1));
    }
}
