//! The window source: which 240-frame windows of the training takes train and
//! which validate, the takes' skeletons for augmentation, and one window cut,
//! augmented and featurised for the network.

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use underfoot_dataset::Split;
use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::body::SEGMENT_COUNT;
use underfoot_drivers::skeleton::Skeleton;

use super::config::TrainConfig;
use crate::augment::{Augment, SkeletonBasis, Window};
use crate::data::{Data, ORIENTATION_CHANNELS, POSITION_CHANNELS, TakeData, VGRF_CHANNELS};
use crate::model::{ModelKind, network_input};

/// A training window: take index and start frame.
pub(super) type Slot = (usize, usize);

/// The frames of take `t` held out for validation, as (start, end) ranges:
/// what validation scores, `cfg.window` frames from each start (and at least
/// the split's window), clipped to the take.
pub(super) fn held_out(data: &Data, t: &TakeData, cfg: &TrainConfig) -> Vec<(usize, usize)> {
    data.validation
        .iter()
        .filter(|w| w.subject == t.subject && w.take == t.take)
        .map(|w| {
            let end = w.start_frame + w.frames.max(cfg.window);
            (w.start_frame.min(t.frames), end.min(t.frames))
        })
        .collect()
}

/// Whether a training window at `start` overlaps a held-out range.
pub(super) fn overlaps(held: &[(usize, usize)], start: usize, window: usize) -> bool {
    held.iter().any(|&(a, b)| start < b && a < start + window)
}

/// Validation windows and the training windows' grid, none overlapping a
/// validation window.
pub(super) fn windows(data: &Data, cfg: &TrainConfig) -> (Vec<Slot>, Vec<Slot>) {
    let mut val = Vec::new();
    for w in &data.validation {
        if let Some(i) = data
            .takes
            .iter()
            .position(|t| t.subject == w.subject && t.take == w.take && t.split == Split::Train)
            && w.start_frame + cfg.window <= data.takes[i].frames
        {
            val.push((i, w.start_frame));
        }
    }
    let mut train = Vec::new();
    for (i, t) in data.takes.iter().enumerate() {
        if t.split != Split::Train {
            continue;
        }
        let held = held_out(data, t, cfg);
        let mut s = 0;
        while s + cfg.window <= t.frames {
            if !overlaps(&held, s, cfg.window) {
                train.push((i, s));
            }
            s += cfg.stride.max(1);
        }
    }
    (train, val)
}

/// The skeleton of a take, from its first frame (rest offsets do not depend on
/// the pose), for new-skeleton augmentation.
fn take_skeleton(t: &TakeData) -> Option<Skeleton> {
    if t.orientations.len() < ORIENTATION_CHANNELS || t.positions.len() < POSITION_CHANNELS {
        return None;
    }
    let q: Vec<glam::Quat> = (0..SEGMENT_COUNT)
        .map(|s| {
            let o = &t.orientations[4 * s..4 * s + 4];
            glam::Quat::from_xyzw(o[1], o[2], o[3], o[0])
        })
        .collect();
    let p: Vec<glam::Vec3> = (0..SEGMENT_COUNT)
        .map(|s| glam::Vec3::from_slice(&t.positions[3 * s..3 * s + 3]))
        .collect();
    Skeleton::from_pose(&q, &p).ok()
}

/// Cuts, augments and featurises one window (also used for validation,
/// without augmentation).
#[allow(clippy::too_many_arguments)]
pub(super) fn prepare(
    kind: ModelKind,
    t: &TakeData,
    skeleton: Option<&Skeleton>,
    basis: Option<&SkeletonBasis>,
    start: usize,
    cfg: &TrainConfig,
    augment: &Augment,
    rng: &mut ChaCha8Rng,
) -> Prepared {
    let n = cfg.window;
    let mut w = Window {
        positions: t.positions[start * POSITION_CHANNELS..(start + n) * POSITION_CHANNELS].to_vec(),
        orientations: &t.orientations
            [start * ORIENTATION_CHANNELS..(start + n) * ORIENTATION_CHANNELS],
        skeleton,
        basis,
        vgrf: t.vgrf[start * VGRF_CHANNELS..(start + n) * VGRF_CHANNELS].to_vec(),
        contact: t.contact[start..start + n].to_vec(),
        measured: t.measured[start..start + n].to_vec(),
    };
    augment.apply(&mut w, rng);
    let (mut input, _) = network_input(kind, &w.positions, n, augment.placement.input());
    if kind.joints().is_none() {
        augment.translate(&mut input, rng);
    }
    let one = |b: bool| if b { 1.0 } else { 0.0 };
    let (target, mask) = if kind == ModelKind::Vgrf {
        let mask = w
            .measured
            .iter()
            .flat_map(|m| m.iter().flat_map(|&s| [one(s); CELL_COUNT]))
            .collect();
        (w.vgrf, mask)
    } else {
        (
            w.contact
                .iter()
                .flat_map(|c| c.iter().map(|&b| one(b)))
                .collect(),
            // A label rests on both feet within Γ's reach (see
            // `TakeData::label_mask`): the same for all four, so mirroring
            // leaves the mask as it is.
            t.label_mask(start..start + n)
                .iter()
                .flat_map(|m| m.map(one))
                .collect(),
        )
    };
    Prepared {
        input,
        target,
        mask,
    }
}

/// One window ready for the network: its input, target and target mask.
pub(super) struct Prepared {
    pub(super) input: Vec<f32>,
    pub(super) target: Vec<f32>,
    pub(super) mask: Vec<f32>,
}

/// The training takes' frames outside the validation windows, as (take,
/// frames) spans: what the thresholds baseline is fitted on.
pub(super) fn training_spans<'a>(
    data: &'a Data,
    cfg: &TrainConfig,
) -> Vec<(&'a TakeData, std::ops::Range<usize>)> {
    let mut spans = Vec::new();
    for t in data.split(Split::Train) {
        let mut held = held_out(data, t, cfg);
        held.sort_unstable();
        let mut at = 0;
        for (a, b) in held {
            if a > at {
                spans.push((t, at..a));
            }
            at = at.max(b);
        }
        if at < t.frames {
            spans.push((t, at..t.frames));
        }
    }
    spans
}

/// Every take's skeleton and the basis of new skeletons.
pub(super) type SkeletonSources = (Vec<Option<Skeleton>>, Option<SkeletonBasis>);

/// Every take's skeleton and the basis of new skeletons (from one skeleton
/// per training subject), for the augmentation.
pub(super) fn skeleton_sources(data: &Data) -> SkeletonSources {
    let skeletons: Vec<Option<Skeleton>> = data.takes.iter().map(take_skeleton).collect();
    let mut seen = std::collections::BTreeSet::new();
    let captured: Vec<Skeleton> = data
        .takes
        .iter()
        .zip(&skeletons)
        .filter(|(t, s)| t.split == Split::Train && s.is_some() && seen.insert(t.subject.clone()))
        .filter_map(|(_, s)| s.clone())
        .collect();
    let basis = SkeletonBasis::new(&captured);
    (skeletons, basis)
}

/// `count` augmented training windows drawn with their own seed (so that a
/// resumed run finds the same ones), for the statistics that set up a fresh
/// network: the whitening and the outputs' starting point.
pub(super) fn sample_windows(
    kind: ModelKind,
    data: &Data,
    train: &[Slot],
    cfg: &TrainConfig,
    (skeletons, basis): &SkeletonSources,
    count: usize,
) -> Vec<Vec<f32>> {
    let mut rng = ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x5748_4954_454e);
    let mut slots = train.to_vec();
    slots.shuffle(&mut rng);
    slots
        .iter()
        .take(count.max(1))
        .map(|&(i, s)| {
            let t = &data.takes[i];
            prepare(
                kind,
                t,
                skeletons[i].as_ref(),
                basis.as_ref(),
                s,
                cfg,
                &cfg.augment_for(kind),
                &mut rng,
            )
            .input
        })
        .collect()
}
