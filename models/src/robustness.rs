//! Robustness of contact detection to footskate (the thesis's Figure 5.10):
//! pairs of 80-frame test chunks whose labels of one foot are identical are
//! blended with a random weight ramp, which makes that foot skate while its
//! labels stay true; every model's F1 on that foot is then read against the
//! blended chunk's footskate (mean horizontal speed of the foot's contact
//! points while in contact, m/s, `footskate::footskate`).
//!
//! Why a ramp. Blending A and B (B rigidly aligned onto A at frame 0) with
//! weight w(t) puts a contact point at p(t) = (1 - w) p_A(t) + w p_B(t). Its
//! velocity is (1 - w) v_A + w v_B + w'(t) (p_B - p_A): two planted feet
//! (v_A = v_B = 0) blend to a planted foot under a constant weight, however far
//! apart they are. A ramp from w0 to w1 over the chunk's T = 0.79 s gives
//! w' = (w1 - w0) / T, so the foot slides at |w1 - w0| |p_B - p_A| / T: in
//! proportion to the weights' difference and to how far the two feet are
//! apart once the bodies are aligned (different foot placements relative to
//! the pelvis, and the two pelvises' diverging paths).
//!
//! Placement. Aligned pelvis on pelvis, two chunks of standing or of the
//! same gait put their feet within centimetres of each other, and a ramp alone
//! makes a few mm/s of footskate (a median of 0.005 m/s on the demo's test
//! subjects): too little to read a curve from. So B's frame-0 pelvis is placed
//! at a random horizontal offset from A's, of a length uniform in
//! [0, `MAX_OFFSET_M`] in a uniform direction; the foot then slides at up to
//! |w1 - w0| (`MAX_OFFSET_M` + the feet's own distance) / T, about 0.6 m/s, the
//! range of a blend whose root motions disagree.
//!
//! Chunks and pairs: every 80-frame window (step 20 frames) of every take,
//! kept where every label of the window counts (`TakeData::label_mask`: both
//! insoles measured within Γ's reach of every frame). A pair of chunks from
//! different takes qualifies for foot s when its heel and toe labels are
//! identical on all 80 frames and contain at least one step (two consecutive
//! frames) in contact on that foot, so that the blended chunk's footskate is
//! defined. Distinct (pair, foot) combinations are drawn uniformly without
//! replacement; when fewer exist than chunks requested, they are reused with
//! fresh weights (`FootskateRobustness::distinct_pairs` says how many).
//! Only foot s is scored: the other foot's labels were not kept by the blend.

use std::collections::{BTreeMap, HashSet};

use burn::tensor::Device;
use glam::{Quat, Vec3};
use rand::seq::SliceRandom;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::Serialize;
use underfoot_dataset::ContactParams;
use underfoot_drivers::body::Segment;
use underfoot_drivers::motion::{quat_wxyz, wxyz};
use underfoot_drivers::quantile::Sorted;

use crate::data::{ORIENTATION_CHANNELS, POSITION_CHANNELS, TakeData};
use crate::error::ModelError;
use crate::footskate::{FootHeights, contact_points, footskate};
use crate::metrics::{Confusion, confusion};
use crate::model::{ESTIMATE_BATCH, Trained};

/// Frames per blended chunk (0.8 s at 100 Hz): one whole sequence for the models.
pub const CHUNK_FRAMES: usize = 80;
/// Step between the starts of candidate chunks of a take, frames.
pub const CHUNK_STEP_FRAMES: usize = 20;
/// The dataset's frame rate.
pub const RATE_HZ: f64 = 100.0;
/// Equal-count footskate bins of the table.
pub const BINS: usize = 10;
/// The moving average's window, as a fraction of the chunks.
pub const CURVE_WINDOW_FRACTION: f64 = 0.05;
/// Points of the moving-average curve (at most).
pub const CURVE_POINTS: usize = 200;

/// An 80-frame window of a take: index into the takes given, first frame.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize)]
pub struct Chunk {
    pub take: usize,
    pub start: usize,
}

/// One blended chunk to make: B aligned onto A, weight of B ramping from `w0`
/// at frame 0 to `w1` at frame 79, labels of `foot` (0 left, 1 right) kept.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct BlendSpec {
    pub a: Chunk,
    pub b: Chunk,
    pub foot: usize,
    pub w0: f32,
    pub w1: f32,
    /// Where B's frame-0 pelvis goes relative to A's, metres (x, y).
    pub offset_m: [f32; 2],
}

/// The longest placement offset of B from A, metres (see the module's doc).
pub const MAX_OFFSET_M: f32 = 0.5;

/// The chunks to blend and how many distinct pairs they come from.
#[derive(Clone, Debug, PartialEq)]
pub struct Selection {
    pub specs: Vec<BlendSpec>,
    /// Distinct (pair, foot) combinations among `specs`.
    pub distinct_pairs: usize,
    /// Every qualifying (pair, foot) combination of the takes.
    pub qualifying_pairs: u64,
    /// Candidate chunks (every label counted).
    pub candidate_chunks: usize,
}

/// Every window of `CHUNK_FRAMES` frames at a step of `CHUNK_STEP_FRAMES`
/// whose labels all count (both insoles measured within Γ's reach).
pub fn candidate_chunks(takes: &[&TakeData]) -> Vec<Chunk> {
    let mut out = Vec::new();
    for (i, t) in takes.iter().enumerate() {
        let mut start = 0;
        while start + CHUNK_FRAMES <= t.frames {
            let mask = t.label_mask(start..start + CHUNK_FRAMES);
            if mask.iter().all(|m| m.iter().all(|&c| c)) {
                out.push(Chunk { take: i, start });
            }
            start += CHUNK_STEP_FRAMES;
        }
    }
    out
}

/// The heel and toe labels of `foot` over a chunk as two 80-bit masks; None
/// without a step (two consecutive frames) in contact on either, as such a
/// chunk has no footskate to measure.
fn foot_pattern(take: &TakeData, start: usize, foot: usize) -> Option<(u128, u128)> {
    let labels = &take.contact[start..start + CHUNK_FRAMES];
    let bits = |l: usize| -> u128 {
        labels
            .iter()
            .enumerate()
            .fold(0, |acc, (k, c)| acc | (u128::from(c[2 * foot + l]) << k))
    };
    let (heel, toe) = (bits(0), bits(1));
    let steps = (heel & (heel >> 1)) | (toe & (toe >> 1));
    (steps != 0).then_some((heel, toe))
}

/// Chunks grouped by (foot, heel pattern, toe pattern), in a fixed order.
type Groups = BTreeMap<(usize, u128, u128), Vec<Chunk>>;

fn groups(takes: &[&TakeData], chunks: &[Chunk]) -> Groups {
    let mut g = Groups::new();
    for &c in chunks {
        for foot in 0..2 {
            if let Some((h, t)) = foot_pattern(takes[c.take], c.start, foot) {
                g.entry((foot, h, t)).or_default().push(c);
            }
        }
    }
    g
}

/// Unordered pairs of a group's chunks from different takes.
fn pairs_in(group: &[Chunk]) -> u64 {
    let n = group.len() as u64;
    let mut per_take: BTreeMap<usize, u64> = BTreeMap::new();
    for c in group {
        *per_take.entry(c.take).or_default() += 1;
    }
    n * n.saturating_sub(1) / 2 - per_take.values().map(|m| m * (m - 1) / 2).sum::<u64>()
}

/// Draws `count` blended chunks from the qualifying pairs of `takes`, seeded.
pub fn select(takes: &[&TakeData], count: usize, seed: u64) -> Selection {
    let chunks = candidate_chunks(takes);
    let groups: Vec<(usize, Vec<Chunk>)> = groups(takes, &chunks)
        .into_iter()
        .map(|((foot, _, _), g)| (foot, g))
        .filter(|(_, g)| pairs_in(g) > 0)
        .collect();
    let counts: Vec<u64> = groups.iter().map(|(_, g)| pairs_in(g)).collect();
    let total: u64 = counts.iter().sum();
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // (foot, first chunk, second chunk), first < second.
    let mut pairs: Vec<(usize, Chunk, Chunk)> = Vec::new();
    if total <= 2 * count as u64 {
        // Few enough to list: all of them, in random order.
        for (foot, g) in &groups {
            for (i, &a) in g.iter().enumerate() {
                pairs.extend(
                    g[i + 1..]
                        .iter()
                        .filter(|b| b.take != a.take)
                        .map(|&b| (*foot, a, b)),
                );
            }
        }
        pairs.shuffle(&mut rng);
        pairs.truncate(count);
    } else {
        // Many more than needed: draw by rejection, uniform over pairs (a
        // group by its pair count, then two of its chunks from different takes).
        let mut seen = HashSet::new();
        while pairs.len() < count {
            let mut r = rng.random_range(0..total);
            let gi = counts
                .iter()
                .position(|&c| {
                    let here = r < c;
                    r = r.saturating_sub(c);
                    here
                })
                .expect("r < total");
            let (foot, g) = &groups[gi];
            let (i, j) = (rng.random_range(0..g.len()), rng.random_range(0..g.len()));
            let (a, b) = (g[i.min(j)], g[i.max(j)]);
            if a.take != b.take && seen.insert((gi, a, b)) {
                pairs.push((*foot, a, b));
            }
        }
    }
    let distinct_pairs = pairs.len();
    let mut specs = Vec::with_capacity(count);
    let wanted = if distinct_pairs == 0 { 0 } else { count };
    for k in 0..wanted {
        let (foot, a, b) = if k < distinct_pairs {
            pairs[k]
        } else {
            pairs[rng.random_range(0..distinct_pairs)]
        };
        // Which chunk is aligned onto which: random, as the pairs are unordered.
        let (a, b) = if rng.random_bool(0.5) { (a, b) } else { (b, a) };
        specs.push(BlendSpec {
            a,
            b,
            foot,
            w0: rng.random::<f32>(),
            w1: rng.random::<f32>(),
            offset_m: {
                let (r, a) = (
                    MAX_OFFSET_M * rng.random::<f32>(),
                    std::f32::consts::TAU * rng.random::<f32>(),
                );
                [r * a.cos(), r * a.sin()]
            },
        });
    }
    Selection {
        specs,
        distinct_pairs,
        qualifying_pairs: total,
        candidate_chunks: chunks.len(),
    }
}

fn segment_position(frame: &[f32], s: Segment) -> Vec3 {
    Vec3::from_slice(&frame[3 * s.index()..3 * s.index() + 3])
}

/// The body's heading about Z in a frame of positions (69 values), radians:
/// the direction of the hips' axis from the right hip to the left (the upper
/// legs' origins), which needs no convention of the pelvis segment's axes.
pub fn heading_rad(frame: &[f32]) -> f32 {
    let d = segment_position(frame, Segment::LeftUpperLeg)
        - segment_position(frame, Segment::RightUpperLeg);
    d.y.atan2(d.x)
}

/// `b` (positions frames x 69, orientations frames x 92, w x y z) moved
/// rigidly onto `a_first` (frame 0 of A's positions): rotated about the
/// vertical through its frame-0 pelvis so that its heading matches A's, then
/// translated horizontally so that its frame-0 pelvis is at A's plus
/// `offset_m` (x, y). Heights are untouched (both stand on the same floor).
pub fn align(
    a_first: &[f32],
    b_positions: &[f32],
    b_orientations: &[f32],
    offset_m: [f32; 2],
) -> (Vec<f32>, Vec<f32>) {
    let turn = Quat::from_rotation_z(heading_rad(a_first) - heading_rad(b_positions));
    let pa = segment_position(a_first, Segment::Pelvis);
    let pb = segment_position(b_positions, Segment::Pelvis);
    let positions = b_positions
        .chunks_exact(3)
        .flat_map(|p| {
            let v = turn * Vec3::new(p[0] - pb.x, p[1] - pb.y, 0.0);
            [v.x + pa.x + offset_m[0], v.y + pa.y + offset_m[1], p[2]]
        })
        .collect();
    let orientations = b_orientations
        .chunks_exact(4)
        .flat_map(|q| wxyz(turn * quat_wxyz(q[0], q[1], q[2], q[3])))
        .collect();
    (positions, orientations)
}

/// Blends two motions of `frames` frames with B's weight ramping linearly
/// from `w0` (frame 0) to `w1` (last frame): positions linearly, orientations
/// by slerp on the nearer hemisphere (q and -q are one rotation).
pub fn blend(
    a: (&[f32], &[f32]),
    b: (&[f32], &[f32]),
    frames: usize,
    w0: f32,
    w1: f32,
) -> (Vec<f32>, Vec<f32>) {
    let weight = |k: usize| w0 + (w1 - w0) * k as f32 / (frames.max(2) - 1) as f32;
    let mut positions = Vec::with_capacity(frames * POSITION_CHANNELS);
    let mut orientations = Vec::with_capacity(frames * ORIENTATION_CHANNELS);
    for k in 0..frames {
        let w = weight(k);
        let (pa, pb) = (
            &a.0[k * POSITION_CHANNELS..(k + 1) * POSITION_CHANNELS],
            &b.0[k * POSITION_CHANNELS..(k + 1) * POSITION_CHANNELS],
        );
        positions.extend(pa.iter().zip(pb).map(|(x, y)| (1.0 - w) * x + w * y));
        let (qa, qb) = (
            &a.1[k * ORIENTATION_CHANNELS..(k + 1) * ORIENTATION_CHANNELS],
            &b.1[k * ORIENTATION_CHANNELS..(k + 1) * ORIENTATION_CHANNELS],
        );
        for (x, y) in qa.chunks_exact(4).zip(qb.chunks_exact(4)) {
            let qa = quat_wxyz(x[0], x[1], x[2], x[3]).normalize();
            let mut qb = quat_wxyz(y[0], y[1], y[2], y[3]).normalize();
            if qa.dot(qb) < 0.0 {
                qb = -qb;
            }
            orientations.extend(wxyz(qa.slerp(qb, w)));
        }
    }
    (positions, orientations)
}

/// A blended chunk with the labels it keeps and its footskate.
#[derive(Clone, Debug, PartialEq)]
pub struct Blended {
    pub positions: Vec<f32>,
    pub orientations: Vec<f32>,
    /// The blended foot's heel and toe labels (A's, equal to B's).
    pub labels: Vec<[bool; 2]>,
    pub foot: usize,
    /// Mean horizontal speed of the foot's contact points in contact, m/s.
    pub footskate_m_s: f64,
}

/// Footskate (m/s) of one foot's labels on a motion, heights of the contact
/// points regressed from its own positions; 0 without a step in contact.
pub fn foot_footskate_m_s(
    positions: &[f32],
    orientations: &[f32],
    labels: &[[bool; 2]],
    foot: usize,
) -> f64 {
    let frames = labels.len();
    let heights = FootHeights::regressed_from_positions(positions);
    let points = contact_points(positions, orientations, frames, &heights);
    let contacts: Vec<[bool; 4]> = labels
        .iter()
        .map(|l| {
            let mut c = [false; 4];
            c[2 * foot] = l[0];
            c[2 * foot + 1] = l[1];
            c
        })
        .collect();
    footskate(&points, &contacts, RATE_HZ)
        .overall_m_s
        .unwrap_or(0.0)
}

/// Makes the blended chunk `spec` says from `takes`.
pub fn blend_chunk(takes: &[&TakeData], spec: &BlendSpec) -> Blended {
    let window = |c: Chunk| {
        let t = takes[c.take];
        (
            &t.positions[c.start * POSITION_CHANNELS..(c.start + CHUNK_FRAMES) * POSITION_CHANNELS],
            &t.orientations
                [c.start * ORIENTATION_CHANNELS..(c.start + CHUNK_FRAMES) * ORIENTATION_CHANNELS],
        )
    };
    let (a, b) = (window(spec.a), window(spec.b));
    let (bp, bo) = align(a.0, b.0, b.1, spec.offset_m);
    let (positions, orientations) = blend(a, (&bp[..], &bo[..]), CHUNK_FRAMES, spec.w0, spec.w1);
    let f = spec.foot;
    let labels: Vec<[bool; 2]> = takes[spec.a.take].contact
        [spec.a.start..spec.a.start + CHUNK_FRAMES]
        .iter()
        .map(|c| [c[2 * f], c[2 * f + 1]])
        .collect();
    let footskate_m_s = foot_footskate_m_s(&positions, &orientations, &labels, f);
    Blended {
        positions,
        orientations,
        labels,
        foot: f,
        footskate_m_s,
    }
}

/// Settings of the footskate evaluation.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub struct FootskateConfig {
    /// Blended chunks to evaluate (the paper used about 40,000).
    pub chunks: usize,
    pub seed: u64,
}

impl Default for FootskateConfig {
    fn default() -> Self {
        FootskateConfig {
            chunks: 10_000,
            seed: 0,
        }
    }
}

/// Quantiles of the blended chunks' footskate, m/s.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Quantiles {
    pub min: f64,
    pub p10: f64,
    pub p25: f64,
    pub median: f64,
    pub p75: f64,
    pub p90: f64,
    pub max: f64,
    pub mean: f64,
}

/// F1 over the chunks of one footskate bin.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootskateBin {
    pub footskate_lo_m_s: f64,
    pub footskate_hi_m_s: f64,
    pub chunks: usize,
    pub f1: f64,
}

/// One model's F1 against footskate.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ModelFootskate {
    pub model: String,
    /// F1 pooled over every blended chunk (the blended foot's labels).
    pub f1_overall: f64,
    /// `BINS` equal-count bins, ascending footskate.
    pub bins: Vec<FootskateBin>,
    /// Moving average: (mean footskate m/s, pooled F1) of a window of
    /// `CURVE_WINDOW_FRACTION` of the chunks sorted by footskate.
    pub curve: Vec<(f64, f64)>,
}

/// The whole footskate evaluation.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct FootskateRobustness {
    pub chunks: usize,
    pub distinct_pairs: usize,
    pub qualifying_pairs: u64,
    pub candidate_chunks: usize,
    pub seed: u64,
    pub chunk_frames: usize,
    pub chunk_step_frames: usize,
    /// The longest placement offset of B from A, metres.
    pub max_offset_m: f32,
    pub footskate_m_s: Option<Quantiles>,
    pub models: Vec<ModelFootskate>,
}

/// Blends `config.chunks` chunks of `takes` and scores every model on them,
/// `ESTIMATE_BATCH` chunks at a time (blended chunks are not kept: 10,000 of
/// them would be half a gigabyte).
pub fn evaluate_footskate(
    models: &[(&str, &Trained)],
    takes: &[&TakeData],
    params: &ContactParams,
    device: &Device,
    config: &FootskateConfig,
) -> Result<FootskateRobustness, ModelError> {
    let selection = select(takes, config.chunks, config.seed);
    let mut skate = Vec::with_capacity(selection.specs.len());
    let mut counts: Vec<Vec<Confusion>> = vec![Vec::new(); models.len()];
    for batch in selection.specs.chunks(ESTIMATE_BATCH) {
        let blended: Vec<Blended> = batch.iter().map(|s| blend_chunk(takes, s)).collect();
        skate.extend(blended.iter().map(|b| b.footskate_m_s));
        let inputs: Vec<&[f32]> = blended.iter().map(|b| b.positions.as_slice()).collect();
        for (m, (_, model)) in models.iter().enumerate() {
            let estimates = model.estimate_batch(&inputs, CHUNK_FRAMES, params, device)?;
            for (e, b) in estimates.iter().zip(&blended) {
                let f = b.foot;
                let est: Vec<[bool; 2]> =
                    e.contact.iter().map(|c| [c[2 * f], c[2 * f + 1]]).collect();
                counts[m].push(confusion(&est, &b.labels, 0, None));
            }
        }
    }
    Ok(FootskateRobustness {
        chunks: skate.len(),
        distinct_pairs: selection.distinct_pairs,
        qualifying_pairs: selection.qualifying_pairs,
        candidate_chunks: selection.candidate_chunks,
        seed: config.seed,
        chunk_frames: CHUNK_FRAMES,
        chunk_step_frames: CHUNK_STEP_FRAMES,
        max_offset_m: MAX_OFFSET_M,
        footskate_m_s: quantiles(&skate),
        models: models
            .iter()
            .zip(&counts)
            .map(|((name, _), c)| summarise(name, &skate, c))
            .collect(),
    })
}

/// By the workspace's one definition ([`underfoot_drivers::quantile`]).
fn quantiles(values: &[f64]) -> Option<Quantiles> {
    let v = Sorted::new(values.iter().copied());
    Some(Quantiles {
        min: v.quantile(0.0)?,
        p10: v.quantile(0.1)?,
        p25: v.quantile(0.25)?,
        median: v.quantile(0.5)?,
        p75: v.quantile(0.75)?,
        p90: v.quantile(0.9)?,
        max: v.quantile(1.0)?,
        mean: v.values().iter().sum::<f64>() / v.len() as f64,
    })
}

/// F1 of `counts` (one per chunk) pooled overall, per equal-count footskate
/// bin and over a sliding window. Pooled, because a chunk's own F1 is
/// undefined when it has neither a positive label nor a positive estimate.
pub fn summarise(model: &str, footskate_m_s: &[f64], counts: &[Confusion]) -> ModelFootskate {
    let n = footskate_m_s.len().min(counts.len());
    let mut order: Vec<usize> = (0..n).collect();
    order.sort_by(|&a, &b| footskate_m_s[a].total_cmp(&footskate_m_s[b]));
    // Prefix sums of the counts in footskate order: any run's pooled F1 in O(1).
    let mut prefix = vec![Confusion::default(); n + 1];
    for (k, &i) in order.iter().enumerate() {
        prefix[k + 1] = prefix[k];
        prefix[k + 1].add(counts[i]);
    }
    let pooled = |a: usize, b: usize| {
        let (hi, lo) = (prefix[b], prefix[a]);
        Confusion {
            true_positive: hi.true_positive - lo.true_positive,
            false_positive: hi.false_positive - lo.false_positive,
            false_negative: hi.false_negative - lo.false_negative,
            true_negative: hi.true_negative - lo.true_negative,
        }
        .f1()
    };
    let sorted = |k: usize| footskate_m_s[order[k]];
    let bins = (0..BINS)
        .map(|b| (b * n / BINS, (b + 1) * n / BINS))
        .filter(|(a, b)| b > a)
        .map(|(a, b)| FootskateBin {
            footskate_lo_m_s: sorted(a),
            footskate_hi_m_s: sorted(b - 1),
            chunks: b - a,
            f1: pooled(a, b),
        })
        .collect();
    let window = ((n as f64 * CURVE_WINDOW_FRACTION).round() as usize).clamp(1, n.max(1));
    let starts = (n + 1).saturating_sub(window);
    let stride = starts.div_ceil(CURVE_POINTS).max(1);
    let curve = (0..starts)
        .step_by(stride)
        .map(|a| {
            let mean = (a..a + window).map(sorted).sum::<f64>() / window as f64;
            (mean, pooled(a, a + window))
        })
        .collect();
    ModelFootskate {
        model: model.to_string(),
        f1_overall: pooled(0, n),
        bins,
        curve,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use underfoot_drivers::body::SEGMENT_COUNT;

    /// numpy.percentile([0.4, 0.1, 0.3, 0.2], [0, 10, 25, 50, 75, 90, 100])
    /// (its default, linear): 0.1, 0.13, 0.175, 0.25, 0.325, 0.37, 0.4.
    #[test]
    fn footskate_quantiles_are_the_workspace_definition() {
        let q = quantiles(&[0.4, 0.1, 0.3, 0.2]).unwrap();
        let got = [q.min, q.p10, q.p25, q.median, q.p75, q.p90, q.max, q.mean];
        let want = [0.1, 0.13, 0.175, 0.25, 0.325, 0.37, 0.4, 0.25];
        for (g, w) in got.iter().zip(want) {
            assert!((g - w).abs() < 1e-12, "{got:?}");
        }
        assert_eq!(quantiles(&[]), None);
        assert_eq!(
            quantiles(&[0.02]).map(|q| (q.p10, q.p90)),
            Some((0.02, 0.02))
        );
    }

    /// A still standing body (positions 69 values): pelvis at (x, y, 1),
    /// hips 0.1 m either side in y, ankles 0.1 m and balls 0.02 m up, balls
    /// 0.15 m ahead of the ankles; the left foot `left_ahead_m` further ahead.
    fn body(left_ahead_m: f32) -> Vec<f32> {
        let mut p = vec![0.0f32; POSITION_CHANNELS];
        for s in 0..SEGMENT_COUNT {
            p[3 * s + 2] = 1.0;
        }
        let mut put =
            |s: Segment, v: [f32; 3]| p[3 * s.index()..3 * s.index() + 3].copy_from_slice(&v);
        put(Segment::LeftUpperLeg, [0.0, 0.1, 0.9]);
        put(Segment::RightUpperLeg, [0.0, -0.1, 0.9]);
        put(Segment::LeftFoot, [left_ahead_m, 0.1, 0.1]);
        put(Segment::LeftToe, [left_ahead_m + 0.15, 0.1, 0.02]);
        put(Segment::RightFoot, [0.0, -0.1, 0.1]);
        put(Segment::RightToe, [0.15, -0.1, 0.02]);
        p
    }

    /// `frame` repeated, moved by a turn about Z then a horizontal shift.
    fn still(frame: &[f32], frames: usize, turn_rad: f32, shift: [f32; 2]) -> (Vec<f32>, Vec<f32>) {
        let q = Quat::from_rotation_z(turn_rad);
        let one: Vec<f32> = frame
            .chunks_exact(3)
            .flat_map(|p| {
                let v = q * Vec3::new(p[0], p[1], 0.0);
                [v.x + shift[0], v.y + shift[1], p[2]]
            })
            .collect();
        let ori = wxyz(q);
        (
            (0..frames).flat_map(|_| one.clone()).collect(),
            (0..frames * SEGMENT_COUNT).flat_map(|_| ori).collect(),
        )
    }

    fn take(motion: (Vec<f32>, Vec<f32>), contact: Vec<[bool; 4]>) -> TakeData {
        let frames = contact.len();
        TakeData {
            subject: "S1".into(),
            take: "t".into(),
            activity: "idle".into(),
            split: underfoot_dataset::Split::Test,
            insole_size: 4,
            weight_kg: 70.0,
            frames,
            positions: motion.0,
            orientations: motion.1,
            vgrf: vec![0.0; frames * 32],
            contact,
            cop_mm: vec![[[0.0; 2]; 2]; frames],
            measured: vec![[true; 2]; frames],
        }
    }

    /// A planted body A and a body B whose left foot stands 0.5 m further
    /// ahead, B placed 3 m away and turned by 1.2 rad; left foot in contact.
    fn planted_pair() -> [TakeData; 2] {
        let c = vec![[true, true, false, false]; CHUNK_FRAMES];
        [
            take(still(&body(0.0), CHUNK_FRAMES, 0.0, [0.0, 0.0]), c.clone()),
            take(still(&body(0.5), CHUNK_FRAMES, 1.2, [3.0, -2.0]), c),
        ]
    }

    fn spec(w0: f32, w1: f32) -> BlendSpec {
        BlendSpec {
            a: Chunk { take: 0, start: 0 },
            b: Chunk { take: 1, start: 0 },
            foot: 0,
            w0,
            w1,
            offset_m: [0.0, 0.0],
        }
    }

    #[test]
    fn alignment_makes_frame_0_pelvis_and_heading_coincide_heights_untouched() {
        let [a, b] = planted_pair();
        let (p, _) = align(
            &a.positions[..69],
            &b.positions,
            &b.orientations,
            [0.0, 0.0],
        );
        // Pelvis (segment 0) at A's (0, 0); heights as B's.
        assert!(p[0].abs() < 1e-5 && p[1].abs() < 1e-5, "{:?}", &p[..3]);
        assert!((heading_rad(&p[..69]) - heading_rad(&a.positions[..69])).abs() < 1e-5);
        for (x, y) in p.chunks_exact(3).zip(b.positions.chunks_exact(3)) {
            assert_eq!(x[2], y[2]);
        }
        // B's left ankle lands 0.5 m ahead of A's.
        let s = 3 * Segment::LeftFoot.index();
        assert!((p[s] - 0.5).abs() < 1e-5 && (p[s + 1] - 0.1).abs() < 1e-5);
    }

    #[test]
    fn a_constant_weight_keeps_a_planted_foot_planted_a_ramp_makes_it_skate() {
        let [a, b] = planted_pair();
        let takes = [&a, &b];
        // w0 = w1: the two planted feet blend to a planted foot.
        let constant = blend_chunk(&takes, &spec(0.3, 0.3));
        assert!(constant.footskate_m_s < 1e-4, "{}", constant.footskate_m_s);
        // Ramp 0 -> 1 over 80 frames (0.79 s): the left foot's points travel
        // the 0.5 m between the two feet, 0.5 / 0.79 = 0.63291 m/s.
        let ramp = blend_chunk(&takes, &spec(0.0, 1.0));
        assert!(
            (ramp.footskate_m_s - 0.632_91).abs() < 1e-3,
            "{}",
            ramp.footskate_m_s
        );
        // Half the weight difference, half the speed; either direction.
        let half = blend_chunk(&takes, &spec(0.7, 0.2));
        assert!(
            (half.footskate_m_s - 0.316_46).abs() < 1e-3,
            "{}",
            half.footskate_m_s
        );
        assert_eq!(ramp.labels, vec![[true, true]; CHUNK_FRAMES]);
        // The placement offset adds to the feet's distance: B 0.3 m further
        // along the feet's 0.5 m (x here), 0.8 / 0.79 = 1.01266 m/s.
        let placed = blend_chunk(
            &takes,
            &BlendSpec {
                offset_m: [0.3, 0.0],
                ..spec(0.0, 1.0)
            },
        );
        assert!(
            (placed.footskate_m_s - 1.012_66).abs() < 2e-3,
            "{}",
            placed.footskate_m_s
        );
        // The right foot stands in the same place in both: no skate there.
        let right = foot_footskate_m_s(&ramp.positions, &ramp.orientations, &ramp.labels, 1);
        assert!(right < 1e-4, "{right}");
    }

    #[test]
    fn slerp_takes_the_near_hemisphere() {
        let q = Quat::from_rotation_z(0.4);
        let frame_a = vec![0.0f32; 69];
        let oa: Vec<f32> = (0..23).flat_map(|_| wxyz(q)).collect();
        // -q is the same rotation: the blend must stay at q.
        let ob: Vec<f32> = (0..23).flat_map(|_| wxyz(-q)).collect();
        let (_, o) = blend(
            (&frame_a[..], &oa[..]),
            (&frame_a[..], &ob[..]),
            1,
            0.5,
            0.5,
        );
        let r = quat_wxyz(o[0], o[1], o[2], o[3]);
        assert!(r.dot(q).abs() > 1.0 - 1e-6, "{r:?}");
    }

    /// Four takes of 100 frames (chunks at frames 0 and 20): takes 0 and 1
    /// stand on the left foot only, takes 2 and 3 step on the right foot
    /// with a 20-frame period, and take 3's heel differs on one frame.
    fn pattern_takes() -> Vec<TakeData> {
        let body = still(&body(0.0), 100, 0.0, [0.0, 0.0]);
        let stand = vec![[true, true, false, false]; 100];
        let step = |k: usize| (k / 10).is_multiple_of(2);
        let steps: Vec<[bool; 4]> = (0..100).map(|k| [false, false, step(k), step(k)]).collect();
        let mut odd = steps.clone();
        odd[95][2] = !odd[95][2];
        vec![
            take(body.clone(), stand.clone()),
            take(body.clone(), stand),
            take(body.clone(), steps.clone()),
            take(body.clone(), steps),
            take(body, odd),
        ]
    }

    #[test]
    fn only_identical_patterns_from_different_takes_are_paired() {
        let data = pattern_takes();
        let takes: Vec<&TakeData> = data.iter().collect();
        // Left standing: takes 0 and 1, 2 x 2 pairs. Right steps: takes 2, 3
        // and 4's first chunk (its second differs at frame 95): 2 x 2 + 2 x 1
        // + 2 x 1 pairs. Chunks without a step in contact (the other feet) never.
        let many = select(&takes, 100, 1);
        assert_eq!(many.candidate_chunks, 10);
        assert_eq!(many.qualifying_pairs, 4 + 8);
        assert_eq!(many.distinct_pairs, 12);
        assert_eq!(many.specs.len(), 100);
        for s in &many.specs {
            assert_ne!(s.a.take, s.b.take);
            let label = |c: Chunk| -> Vec<[bool; 2]> {
                data[c.take].contact[c.start..c.start + CHUNK_FRAMES]
                    .iter()
                    .map(|l| [l[2 * s.foot], l[2 * s.foot + 1]])
                    .collect()
            };
            assert_eq!(label(s.a), label(s.b), "{s:?}");
            assert!(label(s.a).iter().any(|l| l[0] || l[1]));
            assert!((0.0..1.0).contains(&s.w0) && (0.0..1.0).contains(&s.w1));
        }
        assert!(!many.specs.iter().any(|s| s.a == Chunk { take: 4, start: 20 }
            || s.b == Chunk { take: 4, start: 20 }));
        // Fewer requested than exist: distinct pairs, by listing (12 <= 2 x 7)
        // and by rejection (12 > 2 x 5).
        for count in [7, 5] {
            let few = select(&takes, count, 2);
            assert_eq!((few.specs.len(), few.distinct_pairs), (count, count));
            let keys: HashSet<_> = few
                .specs
                .iter()
                .map(|s| (s.foot, s.a.min(s.b), s.a.max(s.b)))
                .collect();
            assert_eq!(keys.len(), count);
        }
    }

    #[test]
    fn the_same_seed_gives_the_same_chunks() {
        let data = pattern_takes();
        let takes: Vec<&TakeData> = data.iter().collect();
        assert_eq!(select(&takes, 50, 9), select(&takes, 50, 9));
        assert_ne!(select(&takes, 50, 9).specs, select(&takes, 50, 10).specs);
    }

    #[test]
    fn f1_is_pooled_over_chunks_in_footskate_order() {
        let c = |tp, fp, fn_| Confusion {
            true_positive: tp,
            false_positive: fp,
            false_negative: fn_,
            true_negative: 0,
        };
        // Chunk 1 has no positive label nor estimate: its own F1 is undefined.
        let counts = [c(2, 0, 2), c(0, 0, 0), c(4, 2, 0)];
        let r = summarise("m", &[0.3, 0.1, 0.2], &counts);
        // Pooled: 2 x 6 / (2 x 6 + 2 + 2) = 0.75.
        assert!((r.f1_overall - 0.75).abs() < 1e-12);
        let bins: Vec<(f64, usize, f64)> = r
            .bins
            .iter()
            .map(|b| (b.footskate_lo_m_s, b.chunks, b.f1))
            .collect();
        // Ascending footskate: 0.1 (nothing to find: 1), 0.2 (8/10), 0.3 (4/6).
        assert_eq!(bins.len(), 3);
        assert_eq!((bins[0].0, bins[0].1, bins[0].2), (0.1, 1, 1.0));
        assert!((bins[1].2 - 0.8).abs() < 1e-12 && (bins[2].2 - 4.0 / 6.0).abs() < 1e-12);
        // A window of 5 % of 3 chunks is one chunk.
        assert_eq!(r.curve.len(), 3);
        assert!((r.curve[2].0 - 0.3).abs() < 1e-12 && (r.curve[2].1 - 4.0 / 6.0).abs() < 1e-12);
        // 40 chunks: a window of 2, pooled.
        let skate: Vec<f64> = (0..40).map(|k| k as f64).collect();
        let many: Vec<Confusion> = (0..40)
            .map(|k| if k < 20 { c(1, 0, 0) } else { c(0, 1, 0) })
            .collect();
        let r = summarise("m", &skate, &many);
        assert_eq!(r.curve.len(), 39);
        assert_eq!(r.curve[19], (19.5, 2.0 / 3.0));
        assert_eq!(r.bins.len(), 10);
        assert!(
            r.bins
                .windows(2)
                .all(|w| w[0].footskate_hi_m_s <= w[1].footskate_lo_m_s)
        );
    }
}
