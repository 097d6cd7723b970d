//! vGRF-invariant augmentation, regenerated for every window of every epoch:
//! random skeletons drawn in the SVD basis of the training subjects' skeletons
//! and animated by forward kinematics from the captured orientations,
//! left-right mirroring, rotation about the vertical axis, scaling and
//! translation. Body-weight-normalised vGRFs do not change under any of these,
//! except that mirroring swaps the two insoles.
//!
//! Two placements: the published one (`train.py`: the window centred on its
//! mean position in 3-D, rotated, scaled isotropically, translated by 10 m in
//! 3-D, half the windows with left and right swapped), whose networks read raw
//! positions; and a local one (rotation and scaling about the first pelvis
//! position, 1 m horizontal translation after horizontal centring), whose
//! networks read centred positions.

use glam::{Quat, Vec3};
use nalgebra::DMatrix;
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use underfoot_drivers::body::{SEGMENT_COUNT, Segment};
use underfoot_drivers::skeleton::Skeleton;

use crate::data::{CONTACT_CHANNELS, ORIENTATION_CHANNELS, POSITION_CHANNELS, VGRF_CHANNELS};
use crate::network::InputConvention;

/// Where an augmented window is put, and so what its network reads.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Placement {
    /// `train.py`'s `rnd_transform`: centre on the mean of all positions of
    /// the window (3-D), rotate about Z, scale by the same factor on all three
    /// axes, translate by N(0, `translate_m`) on each axis; mirroring swaps
    /// left and right segments and insoles without reflecting the lateral
    /// axis, as the published code does. Networks read raw positions.
    #[default]
    Published,
    /// Rotation and scaling about the window's first pelvis position (heights
    /// scaled from the floor), a true mirror (lateral axis reflected), and a
    /// horizontal N(0, `translate_m`) shift after horizontal centring.
    /// Networks read centred positions.
    Local,
}

impl Placement {
    /// The input convention of networks trained with this placement.
    pub fn input(self) -> InputConvention {
        match self {
            Placement::Published => InputConvention::Raw,
            Placement::Local => InputConvention::Centred,
        }
    }
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Augment {
    pub placement: Placement,
    /// Rotate each window by a uniform angle about Z.
    pub rotate: bool,
    /// Standard deviation of the translation per axis, metres (3-D for the
    /// published placement, horizontal for the local one).
    pub translate_m: f32,
    /// Scaling factor 1 + `scale_std` N(0, 1), at least `scale_min`.
    pub scale_std: f32,
    pub scale_min: f32,
    /// Mirror half the windows left-right.
    pub mirror: bool,
    /// Draw a new skeleton per window (bone-length and joint-offset noise),
    /// animated with the captured orientations.
    pub skeletons: bool,
    /// New skeletons are drawn in the SVD basis of the training subjects'
    /// skeletons with this standard deviation in basis units (one unit: the
    /// captured skeletons' spread along that direction).
    pub skeleton_basis_std: f32,
    /// Relative bone-length noise (standard deviation).
    pub bone_length_std: f32,
    /// Joint-offset noise, metres (standard deviation per axis).
    pub joint_offset_std_m: f32,
}

impl Default for Augment {
    fn default() -> Self {
        // UnderPressure's figures.
        Augment {
            placement: Placement::Published,
            rotate: true,
            translate_m: 10.0,
            scale_std: 0.25,
            scale_min: 0.1,
            mirror: true,
            skeletons: true,
            skeleton_basis_std: 2.0,
            bone_length_std: 0.015,
            joint_offset_std_m: 0.0075,
        }
    }
}

impl Augment {
    /// Windows as captured: the local placement with nothing drawn (the
    /// published placement would still centre each window on its mean).
    pub fn none() -> Augment {
        Augment {
            placement: Placement::Local,
            rotate: false,
            translate_m: 0.0,
            scale_std: 0.0,
            scale_min: 1.0,
            mirror: false,
            skeletons: false,
            skeleton_basis_std: 0.0,
            bone_length_std: 0.0,
            joint_offset_std_m: 0.0,
        }
    }
}

/// The captured skeletons' mean and principal directions (an SVD of the
/// centred offsets, through the eigenvectors of their Gram matrix).
#[derive(Clone, Debug)]
pub struct SkeletonBasis {
    pub mean: Skeleton,
    /// (spread in metres along the direction, unit direction over the 22
    /// non-root offsets x 3), largest spread first, each direction's largest
    /// component positive (a decomposition fixes them only up to sign).
    pub directions: Vec<(f32, Vec<f32>)>,
}

const OFFSETS: usize = 3 * (SEGMENT_COUNT - 1);

/// Gram eigenvalues (squared singular values, m²) at or below this are the
/// centring's lost dimension and rounding, not a direction of the skeletons.
const GRAM_FLOOR_M2: f64 = 1e-12;

/// Sweeps of the eigensolver's implicit QR before it gives up (a few per
/// eigenvalue; NaN input would otherwise never converge).
const EIGEN_ITERATIONS: usize = 10_000;

fn flat(s: &Skeleton) -> Vec<f32> {
    s.offsets_m[1..].iter().flat_map(|v| v.to_array()).collect()
}

impl SkeletonBasis {
    pub fn new(skeletons: &[Skeleton]) -> Option<SkeletonBasis> {
        let n = skeletons.len();
        if n == 0 {
            return None;
        }
        let rows: Vec<Vec<f64>> = skeletons
            .iter()
            .map(|s| flat(s).into_iter().map(f64::from).collect())
            .collect();
        let mean: Vec<f64> = (0..OFFSETS)
            .map(|j| rows.iter().map(|r| r[j]).sum::<f64>() / n as f64)
            .collect();
        let centred = DMatrix::from_fn(n, OFFSETS, |i, j| rows[i][j] - mean[j]);
        // Through the eigenvectors of the Gram matrix X Xᵀ (as small as the
        // number of subjects): X's singular values are the roots of its
        // eigenvalues and its directions Xᵀ u / σ. nalgebra 0.35's own SVD
        // is unreliable next to the zero singular value that centring always
        // leaves: at tolerance ε it put a spread of 3 skeletons at 0.0094577 m
        // where this (and LAPACK) give 0.0094281 m.
        let gram = &centred * centred.transpose();
        let eigen = gram.try_symmetric_eigen(f64::EPSILON, EIGEN_ITERATIONS)?;
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&a, &b| eigen.eigenvalues[b].total_cmp(&eigen.eigenvalues[a]));
        let directions = order
            .into_iter()
            .filter(|&k| eigen.eigenvalues[k] > GRAM_FLOOR_M2)
            .map(|k| {
                let sv = eigen.eigenvalues[k].sqrt();
                let dir = centred.tr_mul(&eigen.eigenvectors.column(k)) / sv;
                let largest = dir
                    .iter()
                    .fold(0.0f64, |m, &x| if x.abs() > m.abs() { x } else { m });
                let sign = if largest < 0.0 { -1.0 } else { 1.0 };
                let dir = dir.iter().map(|x| (sign * x) as f32).collect();
                ((sv / (n as f64).sqrt()) as f32, dir)
            })
            .collect();
        let mut m = skeletons[0].clone();
        for (i, o) in m.offsets_m.iter_mut().enumerate().skip(1) {
            let b = 3 * (i - 1);
            *o = Vec3::new(mean[b] as f32, mean[b + 1] as f32, mean[b + 2] as f32);
        }
        Some(SkeletonBasis {
            mean: m,
            directions,
        })
    }

    /// A skeleton at N(0, `std`) units along every direction from the mean.
    pub fn sample(&self, std: f32, rng: &mut impl Rng) -> Skeleton {
        let mut s = self.mean.clone();
        for (spread, dir) in &self.directions {
            let c = normal(rng, std) * spread;
            for (i, o) in s.offsets_m.iter_mut().enumerate().skip(1) {
                let b = 3 * (i - 1);
                *o += Vec3::new(dir[b], dir[b + 1], dir[b + 2]) * c;
            }
        }
        s
    }
}

/// One window being prepared: positions (frames x 69), orientations (frames x
/// 92, used for new skeletons), vGRFs (frames x 32) and contacts (frames x 4).
pub struct Window<'a> {
    pub positions: Vec<f32>,
    pub orientations: &'a [f32],
    pub skeleton: Option<&'a Skeleton>,
    pub basis: Option<&'a SkeletonBasis>,
    pub vgrf: Vec<f32>,
    pub contact: Vec<[bool; CONTACT_CHANNELS]>,
    /// Per frame (left, right): the insole measured it (see `TakeData::measured`).
    pub measured: Vec<[bool; 2]>,
}

fn normal(rng: &mut impl Rng, std: f32) -> f32 {
    if std <= 0.0 {
        return 0.0;
    }
    Normal::new(0.0, std).map_or(0.0, |n| n.sample(rng))
}

impl Augment {
    pub fn apply(&self, w: &mut Window, rng: &mut impl Rng) {
        let frames = w.positions.len() / POSITION_CHANNELS;
        if self.skeletons
            && let Some(sk) = w.skeleton
        {
            self.new_skeleton(w, sk, frames, rng);
        }
        match self.placement {
            Placement::Published => self.place_published(w, frames, rng),
            Placement::Local => self.place_local(w, frames, rng),
        }
    }

    /// A skeleton for this window: drawn in the basis of the training
    /// subjects' skeletons where there is one (else the window's own), then
    /// bone-length and joint-offset noise.
    pub fn draw_skeleton(
        &self,
        own: &Skeleton,
        basis: Option<&SkeletonBasis>,
        rng: &mut impl Rng,
    ) -> Skeleton {
        let base = match basis {
            Some(b) if self.skeleton_basis_std > 0.0 => b.sample(self.skeleton_basis_std, rng),
            _ => own.clone(),
        };
        let mut new = base.clone();
        for s in Segment::ALL.iter().skip(1) {
            let i = s.index();
            let jitter = Vec3::new(
                normal(rng, self.joint_offset_std_m),
                normal(rng, self.joint_offset_std_m),
                normal(rng, self.joint_offset_std_m),
            );
            new.offsets_m[i] =
                base.offsets_m[i] * (1.0 + normal(rng, self.bone_length_std)) + jitter;
        }
        new
    }

    fn new_skeleton(&self, w: &mut Window, sk: &Skeleton, frames: usize, rng: &mut impl Rng) {
        let new = self.draw_skeleton(sk, w.basis, rng);
        // Longer legs lift the pelvis: keep the feet near the floor.
        let leg = |k: &Skeleton| {
            [Segment::LeftLowerLeg, Segment::LeftFoot]
                .iter()
                .map(|s| k.offsets_m[s.index()].length())
                .sum::<f32>()
        };
        let lift = leg(&new) - leg(sk);
        for k in 0..frames {
            let q: [Quat; SEGMENT_COUNT] = std::array::from_fn(|s| {
                let o = k * ORIENTATION_CHANNELS + 4 * s;
                let o = &w.orientations[o..o + 4];
                Quat::from_xyzw(o[1], o[2], o[3], o[0]).normalize()
            });
            let base = k * POSITION_CHANNELS;
            let root = Vec3::new(
                w.positions[base],
                w.positions[base + 1],
                w.positions[base + 2] + lift,
            );
            for (s, p) in new.forward_kinematics(root, &q).iter().enumerate() {
                w.positions[base + 3 * s..base + 3 * s + 3].copy_from_slice(&p.to_array());
            }
        }
    }

    fn angle(&self, rng: &mut impl Rng) -> f32 {
        if self.rotate {
            rng.random_range(0.0..std::f32::consts::TAU)
        } else {
            0.0
        }
    }

    fn place_published(&self, w: &mut Window, frames: usize, rng: &mut impl Rng) {
        let points = (frames * SEGMENT_COUNT).max(1) as f64;
        let mut mean = [0.0f64; 3];
        for p in w.positions.chunks_exact(3) {
            for a in 0..3 {
                mean[a] += f64::from(p[a]);
            }
        }
        let mean = mean.map(|m| (m / points) as f32);
        let (sin, cos) = self.angle(rng).sin_cos();
        let scale = (1.0 + normal(rng, self.scale_std)).max(self.scale_min);
        let shift = [(); 3].map(|_| normal(rng, self.translate_m));
        for p in w.positions.chunks_exact_mut(3) {
            let (x, y, z) = (p[0] - mean[0], p[1] - mean[1], p[2] - mean[2]);
            p[0] = scale * (cos * x - sin * y) + shift[0];
            p[1] = scale * (sin * x + cos * y) + shift[1];
            p[2] = scale * z + shift[2];
        }
        if self.mirror && rng.random_bool(0.5) {
            mirror(w, frames, false);
        }
    }

    fn place_local(&self, w: &mut Window, frames: usize, rng: &mut impl Rng) {
        if self.mirror && rng.random_bool(0.5) {
            mirror(w, frames, true);
        }
        let angle = self.angle(rng);
        let scale = (1.0 + normal(rng, self.scale_std)).max(self.scale_min);
        let (sin, cos) = angle.sin_cos();
        // About the window's first pelvis position: the body turns in place.
        let centre = [w.positions[0], w.positions[1]];
        for p in w.positions.chunks_exact_mut(3) {
            let (x, y) = (p[0] - centre[0], p[1] - centre[1]);
            p[0] = scale * (cos * x - sin * y) + centre[0];
            p[1] = scale * (sin * x + cos * y) + centre[1];
            p[2] *= scale;
        }
    }

    /// Moves a window horizontally by N(0, `translate_m`) per axis (local
    /// placement only; the published one translates in `apply`). Applied to
    /// the network's input after centring, so that the network does not rely
    /// on the centring being exact.
    pub fn translate(&self, positions: &mut [f32], rng: &mut impl Rng) {
        if self.placement != Placement::Local {
            return;
        }
        let shift = [normal(rng, self.translate_m), normal(rng, self.translate_m)];
        for p in positions.chunks_exact_mut(3) {
            p[0] += shift[0];
            p[1] += shift[1];
        }
    }
}

/// Swaps left and right segments, the two insoles' vGRFs and the feet's
/// contact labels, and reflects the lateral (world Y) axis when `reflect`.
fn mirror(w: &mut Window, frames: usize, reflect: bool) {
    let sign = if reflect { -1.0 } else { 1.0 };
    let old = w.positions.clone();
    for k in 0..frames {
        for s in Segment::ALL {
            let (to, from) = (
                k * POSITION_CHANNELS + 3 * s.index(),
                k * POSITION_CHANNELS + 3 * s.mirror().index(),
            );
            w.positions[to] = old[from];
            w.positions[to + 1] = sign * old[from + 1];
            w.positions[to + 2] = old[from + 2];
        }
        let v = &mut w.vgrf[k * VGRF_CHANNELS..(k + 1) * VGRF_CHANNELS];
        let (l, r) = v.split_at_mut(VGRF_CHANNELS / 2);
        l.swap_with_slice(r);
        let c = &mut w.contact[k];
        *c = [c[2], c[3], c[0], c[1]];
        if let Some(m) = w.measured.get_mut(k) {
            m.swap(0, 1);
        }
    }
    // New skeletons need orientations mirrored too; mirroring comes after them.
}

/// The windows the tests augment and what they measure on them.
#[cfg(test)]
mod windows {
    use super::*;

    /// A window of `positions` (m, whole frames): no orientations, skeleton,
    /// load or contact, both feet measured.
    pub(super) fn window_of(positions: Vec<f32>) -> Window<'static> {
        let frames = positions.len() / POSITION_CHANNELS;
        Window {
            positions,
            orientations: &[],
            skeleton: None,
            basis: None,
            vgrf: vec![0.0; frames * VGRF_CHANNELS],
            contact: vec![[false; 4]; frames],
            measured: vec![[true; 2]; frames],
        }
    }

    /// The distance between points `i` and `j` (x, y, z triples) of `p`, m.
    pub(super) fn dist(p: &[f32], i: usize, j: usize) -> f32 {
        (0..3)
            .map(|a| (p[3 * i + a] - p[3 * j + a]).powi(2))
            .sum::<f32>()
            .sqrt()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use underfoot_drivers::body::Side;
    use windows::{dist, window_of};

    #[test]
    fn mirroring_twice_is_the_identity_and_swaps_the_feet() {
        let frames = 3;
        let positions: Vec<f32> = (0..frames * POSITION_CHANNELS)
            .map(|i| i as f32 * 0.01)
            .collect();
        let vgrf: Vec<f32> = (0..frames * VGRF_CHANNELS).map(|i| i as f32).collect();
        let contact = vec![[true, false, false, true]; frames];
        let mut w = Window {
            positions: positions.clone(),
            orientations: &[],
            skeleton: None,
            basis: None,
            vgrf: vgrf.clone(),
            contact: contact.clone(),
            measured: vec![[true, false]; frames],
        };
        mirror(&mut w, frames, true);
        assert_eq!(w.contact[0], [false, true, true, false]);
        assert_eq!(w.measured[0], [false, true]);
        assert_eq!(w.vgrf[0], 16.0);
        let lf = Segment::foot(Side::Left).index();
        let rf = Segment::foot(Side::Right).index();
        assert_eq!(w.positions[3 * lf], positions[3 * rf]);
        assert_eq!(w.positions[3 * lf + 1], -positions[3 * rf + 1]);
        mirror(&mut w, frames, true);
        assert_eq!(
            (w.positions.clone(), w.vgrf.clone(), w.contact.clone()),
            (positions.clone(), vgrf, contact)
        );
        // The published swap keeps the lateral coordinate.
        mirror(&mut w, frames, false);
        assert_eq!(w.positions[3 * lf + 1], positions[3 * rf + 1]);
    }

    #[test]
    fn rotation_scale_and_translation_keep_shape() {
        let frames = 2;
        let positions: Vec<f32> = (0..frames * POSITION_CHANNELS)
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let mut w = window_of(positions.clone());
        let a = Augment {
            placement: Placement::Local,
            scale_std: 0.0,
            mirror: false,
            skeletons: false,
            ..Augment::default()
        };
        a.apply(&mut w, &mut ChaCha8Rng::seed_from_u64(1));
        // Distances between segments survive a rigid motion.
        for (i, j) in [(0, 5), (3, 22), (10, 17)] {
            assert!((dist(&w.positions, i, j) - dist(&positions, i, j)).abs() < 1e-4);
        }
        // Heights are untouched without scaling.
        for k in 0..frames * 23 {
            assert!((w.positions[3 * k + 2] - positions[3 * k + 2]).abs() < 1e-6);
        }
    }
}

#[cfg(test)]
mod basis_tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn skeleton(scale: f32, arm: f32) -> Skeleton {
        let mut s = Skeleton {
            offsets_m: [Vec3::new(0.0, 0.0, 1.0); SEGMENT_COUNT],
        };
        for (i, o) in s.offsets_m.iter_mut().enumerate().skip(1) {
            *o = Vec3::new(0.01 * i as f32, 0.0, -0.1) * scale;
        }
        s.offsets_m[Segment::RightUpperArm.index()].x += arm;
        s
    }

    /// The first `n` (at most 5) of a few captured skeletons: scaled, and with
    /// a longer or shorter right upper arm.
    fn captured(n: usize) -> Vec<Skeleton> {
        [
            (1.0, 0.0),
            (1.1, 0.02),
            (0.9, -0.02),
            (1.0, 0.04),
            (1.05, -0.01),
        ][..n]
            .iter()
            .map(|&(scale, arm)| skeleton(scale, arm))
            .collect()
    }

    #[test]
    fn the_basis_spans_the_captured_skeletons() {
        let caps = captured(4);
        let b = SkeletonBasis::new(&caps).unwrap();
        assert!(b.directions.len() <= 3 && !b.directions.is_empty());
        for (_, d) in &b.directions {
            let norm: f32 = d.iter().map(|x| x * x).sum::<f32>().sqrt();
            assert!((norm - 1.0).abs() < 1e-4, "{norm}");
        }
        // Total spread equals the captured variance (trace of the covariance).
        let var: f32 = b.directions.iter().map(|(s, _)| s * s).sum();
        let mean = flat(&b.mean);
        let want: f32 = caps
            .iter()
            .map(|c| {
                flat(c)
                    .iter()
                    .zip(&mean)
                    .map(|(a, m)| (a - m).powi(2))
                    .sum::<f32>()
            })
            .sum::<f32>()
            / caps.len() as f32;
        assert!(
            (var - want).abs() < 1e-5 * want.max(1e-6) + 1e-9,
            "{var} vs {want}"
        );
        // Zero spread gives the mean back; samples stay in the span.
        let same = b.sample(0.0, &mut ChaCha8Rng::seed_from_u64(3));
        assert_eq!(flat(&same), mean);
        let drawn = b.sample(2.0, &mut ChaCha8Rng::seed_from_u64(3));
        assert_ne!(flat(&drawn), mean);
    }

    #[test]
    fn drawn_skeletons_vary_along_the_basis_with_the_configured_spread() {
        let caps = captured(5);
        let b = SkeletonBasis::new(&caps).unwrap();
        let a = Augment {
            skeleton_basis_std: 2.0,
            bone_length_std: 0.0,
            joint_offset_std_m: 0.0,
            ..Augment::default()
        };
        let mean = flat(&b.mean);
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let draws = 4000;
        let mut sums = vec![0.0f64; b.directions.len()];
        let mut residual = 0.0f64;
        for _ in 0..draws {
            // The window's own skeleton must not matter: the basis decides.
            let s = a.draw_skeleton(&caps[3], Some(&b), &mut rng);
            let d: Vec<f32> = flat(&s).iter().zip(&mean).map(|(x, m)| x - m).collect();
            let mut rest = d.clone();
            for (k, (_, dir)) in b.directions.iter().enumerate() {
                let c: f32 = d.iter().zip(dir).map(|(x, y)| x * y).sum();
                sums[k] += f64::from(c * c);
                for (r, y) in rest.iter_mut().zip(dir) {
                    *r -= c * y;
                }
            }
            residual += rest.iter().map(|r| f64::from(r * r)).sum::<f64>();
        }
        // Along each direction: std = 2 x the captured spread (to 5 %, the
        // sampling error of 4000 draws is 1.1 %); nothing outside the span.
        for ((spread, _), s2) in b.directions.iter().zip(&sums) {
            let std = (s2 / draws as f64).sqrt();
            let want = 2.0 * f64::from(*spread);
            assert!((std - want).abs() < 0.05 * want, "{std} vs {want}");
        }
        assert!(residual / (draws as f64) < 1e-10, "{residual}");
        // The noise comes on top: with it, the skeleton leaves the span.
        let noisy = Augment {
            joint_offset_std_m: 0.0075,
            ..a.clone()
        };
        let s = noisy.draw_skeleton(&caps[3], Some(&b), &mut rng);
        let d: Vec<f32> = flat(&s).iter().zip(&mean).map(|(x, m)| x - m).collect();
        let inside: f32 = b
            .directions
            .iter()
            .map(|(_, dir)| d.iter().zip(dir).map(|(x, y)| x * y).sum::<f32>().powi(2))
            .sum();
        let total: f32 = d.iter().map(|x| x * x).sum();
        assert!(total - inside > 1e-5, "{total} {inside}");
    }
}

#[cfg(test)]
mod placement_tests {
    use super::windows::{dist, window_of};
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    fn window(frames: usize) -> Window<'static> {
        window_of(
            (0..frames * POSITION_CHANNELS)
                .map(|i| ((i * 37) % 101) as f32 * 0.01 + if i % 3 == 2 { 0.5 } else { 2.0 })
                .collect(),
        )
    }

    fn mean(p: &[f32]) -> [f64; 3] {
        let n = (p.len() / 3) as f64;
        let mut m = [0.0; 3];
        for q in p.chunks_exact(3) {
            for a in 0..3 {
                m[a] += f64::from(q[a]) / n;
            }
        }
        m
    }

    #[test]
    fn the_published_placement_centres_rotates_and_scales_in_3d() {
        let frames = 4;
        let original = window(frames).positions;
        // No translation: the window's mean over all frames and segments goes
        // to the origin, in 3-D.
        let a = Augment {
            translate_m: 0.0,
            mirror: false,
            skeletons: false,
            ..Augment::default()
        };
        let mut w = window(frames);
        a.apply(&mut w, &mut ChaCha8Rng::seed_from_u64(5));
        for m in mean(&w.positions) {
            assert!(m.abs() < 1e-5, "{m}");
        }
        // One isotropic scale: every distance, vertical ones included, grows
        // by the same factor.
        let ratio = dist(&w.positions, 0, 40) / dist(&original, 0, 40);
        for (i, j) in [(0, 1), (5, 77), (12, 90), (3, 3 + 23)] {
            let r = dist(&w.positions, i, j) / dist(&original, i, j);
            assert!((r - ratio).abs() < 1e-4 * ratio, "{r} vs {ratio}");
        }
        // A rotation about Z keeps each point's height above the mean, times
        // the scale.
        let m0 = mean(&original);
        for k in [0, 17, 50] {
            let want = ratio as f64 * (f64::from(original[3 * k + 2]) - m0[2]);
            assert!((f64::from(w.positions[3 * k + 2]) - want).abs() < 1e-4);
        }
        // Translation by 10 m per axis: the means of many windows spread so.
        let b = Augment {
            scale_std: 0.0,
            ..a.clone()
        };
        let b = Augment {
            translate_m: 10.0,
            ..b
        };
        let mut rng = ChaCha8Rng::seed_from_u64(6);
        let n = 2000;
        let mut s2 = [0.0f64; 3];
        for _ in 0..n {
            let mut w = window(1);
            b.apply(&mut w, &mut rng);
            let m = mean(&w.positions);
            for a in 0..3 {
                s2[a] += m[a] * m[a] / n as f64;
            }
        }
        for v in s2 {
            assert!((v.sqrt() - 10.0).abs() < 0.5, "{}", v.sqrt());
        }
    }
}
