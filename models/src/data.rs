//! A built dataset loaded for training and evaluation: each take's positions,
//! orientations, vGRFs, contacts and centres of pressure as frame-major arrays,
//! with its subject, activity and split, and the split's validation windows.

use std::path::Path;

use underfoot_dataset::split::ValidationWindow;
use underfoot_dataset::table::parquet_error;
use underfoot_dataset::{Dataset, Split, layout};
use underfoot_drivers::CELL_COUNT;

use crate::error::ModelError;
use crate::provenance::DatasetOrigin;

/// Position channels per frame (23 segments x 3).
pub const POSITION_CHANNELS: usize = 69;
/// Orientation channels per frame (23 segments x (w, x, y, z)).
pub const ORIENTATION_CHANNELS: usize = 92;
/// vGRF channels per frame: left cells 1..16, then right.
pub const VGRF_CHANNELS: usize = 2 * CELL_COUNT;
/// Contact labels per frame: left heel, left toe, right heel, right toe.
pub const CONTACT_CHANNELS: usize = 4;
/// Frames either side that a contact label of Γ depends on: the Gaussian's 2
/// and the majority filter's 5.
pub const GAMMA_REACH_FRAMES: usize = 7;

#[derive(Clone, Debug)]
pub struct TakeData {
    pub subject: String,
    pub take: String,
    pub activity: String,
    pub split: Split,
    pub insole_size: u8,
    pub weight_kg: f32,
    pub frames: usize,
    /// frames x 69, metres, Z up.
    pub positions: Vec<f32>,
    /// frames x 92, quaternions (w, x, y, z).
    pub orientations: Vec<f32>,
    /// frames x 32, body-weight fractions.
    pub vgrf: Vec<f32>,
    /// frames x 4.
    pub contact: Vec<[bool; CONTACT_CHANNELS]>,
    /// frames x 2 feet x (x, y), mm in the insole frame; NaN when unloaded.
    pub cop_mm: Vec<[[f32; 2]; 2]>,
    /// frames x (left, right): the insole measured this frame (its dataset
    /// `filled_*` is false). Invented values are never ground truth: losses,
    /// validation and every metric leave the other frames out.
    pub measured: Vec<[bool; 2]>,
}

impl TakeData {
    /// Which labels of frames `range` count: a contact label rests on both
    /// feet's vGRFs (Γ rescales by their sum) over ±`GAMMA_REACH_FRAMES`
    /// (its smoothing and majority filter), so it counts only where both
    /// insoles measured every frame of that reach.
    pub fn label_mask(&self, range: std::ops::Range<usize>) -> Vec<[bool; CONTACT_CHANNELS]> {
        // Prefix counts over the range and its reach only: this runs for
        // every training and validation window, not once per take.
        let n = self.measured.len();
        let lo = range.start.saturating_sub(GAMMA_REACH_FRAMES).min(n);
        let hi = (range.end + GAMMA_REACH_FRAMES).min(n);
        let mut invented = vec![0usize; hi - lo + 1];
        for (k, m) in self.measured[lo..hi].iter().enumerate() {
            invented[k + 1] = invented[k] + usize::from(!(m[0] && m[1]));
        }
        range
            .map(|k| {
                let a = k.saturating_sub(GAMMA_REACH_FRAMES).clamp(lo, hi);
                let b = (k + GAMMA_REACH_FRAMES + 1).clamp(lo, hi);
                [invented[b - lo] == invented[a - lo]; CONTACT_CHANNELS]
            })
            .collect()
    }

    /// Per-foot total vGRF at frame `k`, body weights.
    pub fn force(&self, k: usize) -> [f32; 2] {
        let v = &self.vgrf[k * VGRF_CHANNELS..(k + 1) * VGRF_CHANNELS];
        [v[..CELL_COUNT].iter().sum(), v[CELL_COUNT..].iter().sum()]
    }
}

#[derive(Clone, Debug, Default)]
pub struct Data {
    pub takes: Vec<TakeData>,
    pub validation: Vec<ValidationWindow>,
    /// The dataset the takes were read from (none for data built in memory):
    /// training records it in its checkpoints.
    pub origin: Option<DatasetOrigin>,
}

impl Data {
    pub fn split(&self, split: Split) -> impl Iterator<Item = &TakeData> + '_ {
        self.takes.iter().filter(move |t| t.split == split)
    }
}

/// Loads the takes of `splits` from a dataset folder, with its validation
/// windows.
pub fn load(dataset: &Path, splits: &[Split]) -> Result<Data, ModelError> {
    let d = Dataset::open(dataset)?;
    let mut out = Data {
        validation: d.validation_windows().to_vec(),
        origin: Some(DatasetOrigin::of(&d)?),
        ..Data::default()
    };
    for row in d.takes().iter().filter(|t| splits.contains(&t.split)) {
        let c = d.take(row)?;
        let person = d.subject(&row.subject).ok_or_else(|| {
            parquet_error(
                &dataset.join(layout::SUBJECTS),
                format!("subject {} is not in the table", row.subject),
            )
        })?;
        let n = c.frames;
        let mut vgrf = Vec::with_capacity(n * VGRF_CHANNELS);
        for k in 0..n {
            for side in &c.vgrf {
                vgrf.extend_from_slice(&side[k * CELL_COUNT..(k + 1) * CELL_COUNT]);
            }
        }
        out.takes.push(TakeData {
            subject: row.subject.clone(),
            take: row.take.clone(),
            activity: row.activity.clone(),
            split: row.split,
            insole_size: person.insole_size,
            weight_kg: person.weight_kg as f32,
            frames: n,
            contact: (0..n)
                .map(|k| std::array::from_fn(|l| c.contact[l][k]))
                .collect(),
            cop_mm: (0..n)
                .map(|k| std::array::from_fn(|s| [c.cop_mm[s][2 * k], c.cop_mm[s][2 * k + 1]]))
                .collect(),
            measured: (0..n).map(|k| [!c.filled[0][k], !c.filled[1][k]]).collect(),
            positions: c.position,
            orientations: c.orientation,
            vgrf,
        });
    }
    if out.takes.is_empty() {
        let names: Vec<&str> = splits.iter().map(|s| s.as_str()).collect();
        return Err(parquet_error(
            &dataset.join(layout::TAKES),
            format!("no take in split(s) {}", names.join(", ")),
        )
        .into());
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_label_counts_only_with_both_insoles_measured_within_gammas_reach() {
        let frames = 60;
        let mut measured = vec![[true; 2]; frames];
        // The right insole invented frame 20: every label within ±7 frames of
        // it rests on it through Γ's smoothing, rescaling and majority filter.
        measured[20][1] = false;
        let t = TakeData {
            subject: "S1".into(),
            take: "walk".into(),
            activity: "walk".into(),
            split: Split::Train,
            insole_size: 4,
            weight_kg: 70.0,
            frames,
            positions: vec![0.0; frames * POSITION_CHANNELS],
            orientations: vec![0.0; frames * ORIENTATION_CHANNELS],
            vgrf: vec![0.0; frames * VGRF_CHANNELS],
            contact: vec![[false; CONTACT_CHANNELS]; frames],
            cop_mm: vec![[[0.0; 2]; 2]; frames],
            measured,
        };
        let mask = t.label_mask(0..frames);
        for (k, m) in mask.iter().enumerate() {
            let counted = !(13..=27).contains(&k);
            assert_eq!(*m, [counted; CONTACT_CHANNELS], "frame {k}");
        }
        // A sub-range sees the take's context, not only its own frames.
        assert_eq!(t.label_mask(25..30)[0], [false; CONTACT_CHANNELS]);
        assert_eq!(t.label_mask(28..30)[0], [true; CONTACT_CHANNELS]);
    }
}
