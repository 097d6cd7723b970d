//! The data thread: every epoch's windows shuffled, augmented and sent as
//! batches ahead of the training loop, each from a seeded stream of its own so
//! that a resumed run draws what the uninterrupted one drew.

use std::sync::mpsc::{Receiver, sync_channel};

use rand::SeedableRng;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;

use super::config::TrainConfig;
use super::windows::{SkeletonSources, Slot, held_out, overlaps, prepare};
use crate::data::Data;
use crate::model::ModelKind;

pub(super) struct Batch {
    pub(super) input: Vec<f32>,
    pub(super) target: Vec<f32>,
    /// 1 where the target was measured, 0 where the insole's values were
    /// invented (same shape as `target`).
    pub(super) mask: Vec<f32>,
    pub(super) rows: usize,
    pub(super) epoch: usize,
}

/// The seed of one random stream of a run: the epoch's order (`batch` 0) or
/// one batch's augmentation (`batch` = index + 1), or the dropout of a step.
pub(super) fn stream_seed(seed: u64, epoch: usize, batch: usize) -> u64 {
    // SplitMix64's finaliser over the three numbers: nearby epochs and
    // batches get unrelated streams.
    let mut z = seed
        ^ (epoch as u64).wrapping_mul(0x9e37_79b9_7f4a_7c15)
        ^ (batch as u64).wrapping_mul(0xd1b5_4a32_d192_ed03);
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// Runs the data thread: every epoch shuffles the windows (seeded by the epoch)
/// and sends augmented batches; starts at (`epoch`, `batch`) when resuming.
pub(super) fn spawn_batches(
    kind: ModelKind,
    data: std::sync::Arc<Data>,
    train: Vec<Slot>,
    cfg: TrainConfig,
    (skeletons, basis): SkeletonSources,
    start: (usize, usize),
) -> Receiver<Batch> {
    let (tx, rx) = sync_channel(cfg.prefetch.max(1));
    std::thread::spawn(move || {
        let augment = cfg.augment_for(kind);
        let held: Vec<Vec<(usize, usize)>> = data
            .takes
            .iter()
            .map(|t| held_out(&data, t, &cfg))
            .collect();
        for epoch in start.0..cfg.max_epochs {
            let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(cfg.seed, epoch, 0));
            let mut order = train.clone();
            // A random phase of the window grid, then a random order.
            let phase = if cfg.stride > 1 {
                rand::Rng::random_range(&mut rng, 0..cfg.stride)
            } else {
                0
            };
            for slot in &mut order {
                let t = &data.takes[slot.0];
                let shifted = slot.1 + phase;
                // The phase must not move a window into a held-out one.
                if shifted + cfg.window <= t.frames && !overlaps(&held[slot.0], shifted, cfg.window)
                {
                    slot.1 = shifted;
                }
            }
            order.shuffle(&mut rng);
            for (index, chunk) in order.chunks(cfg.batch_size.max(1)).enumerate() {
                if epoch == start.0 && index < start.1 {
                    continue;
                }
                // Each batch has its own stream, so that a resumed run that
                // skips to batch `index` draws what the uninterrupted one drew.
                let mut rng = ChaCha8Rng::seed_from_u64(stream_seed(cfg.seed, epoch, index + 1));
                let mut batch = Batch {
                    input: Vec::new(),
                    target: Vec::new(),
                    mask: Vec::new(),
                    rows: chunk.len(),
                    epoch,
                };
                for &(i, s) in chunk {
                    let p = prepare(
                        kind,
                        &data.takes[i],
                        skeletons[i].as_ref(),
                        basis.as_ref(),
                        s,
                        &cfg,
                        &augment,
                        &mut rng,
                    );
                    batch.input.extend(p.input);
                    batch.target.extend(p.target);
                    batch.mask.extend(p.mask);
                }
                if tx.send(batch).is_err() {
                    return;
                }
            }
        }
    });
    rx
}
