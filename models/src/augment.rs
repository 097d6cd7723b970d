//! vGRF-invariant augmentation, regenerated for every window of every epoch:
//! random skeletons animated by forward kinematics from the captured
//! orientations, left-right mirroring, rotation about the vertical axis,
//! scaling and horizontal translation. Body-weight-normalised vGRFs do not change
//! under any of these, except that mirroring swaps the two insoles.

use glam::{Quat, Vec3};
use rand::Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};
use underfoot_drivers::body::{SEGMENT_COUNT, Segment};
use underfoot_drivers::skeleton::Skeleton;

use crate::data::{CONTACT_CHANNELS, ORIENTATION_CHANNELS, POSITION_CHANNELS, VGRF_CHANNELS};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct Augment {
    /// Rotate each window by a uniform angle about Z.
    pub rotate: bool,
    /// Standard deviation of the horizontal translation, metres.
    pub translate_m: f32,
    /// Scaling factor 1 + `scale_std` N(0, 1), at least `scale_min`.
    pub scale_std: f32,
    pub scale_min: f32,
    /// Mirror half the windows left-right.
    pub mirror: bool,
    /// Draw a new skeleton per window (bone-length and joint-offset noise),
    /// animated with the captured orientations.
    pub skeletons: bool,
    /// Relative bone-length noise (standard deviation).
    pub bone_length_std: f32,
    /// Joint-offset noise, metres (standard deviation per axis).
    pub joint_offset_std_m: f32,
}

impl Default for Augment {
    fn default() -> Self {
        // UnderPressure's figures.
        Augment {
            rotate: true,
            translate_m: 1.0,
            scale_std: 0.25,
            scale_min: 0.1,
            mirror: true,
            skeletons: true,
            bone_length_std: 0.015,
            joint_offset_std_m: 0.0075,
        }
    }
}

impl Augment {
    pub fn none() -> Augment {
        Augment {
            rotate: false,
            translate_m: 0.0,
            scale_std: 0.0,
            scale_min: 1.0,
            mirror: false,
            skeletons: false,
            bone_length_std: 0.0,
            joint_offset_std_m: 0.0,
        }
    }
}

/// One window being prepared: positions (frames x 69), orientations (frames x
/// 92, used for new skeletons), vGRFs (frames x 32) and contacts (frames x 4).
pub struct Window<'a> {
    pub positions: Vec<f32>,
    pub orientations: &'a [f32],
    pub skeleton: Option<&'a Skeleton>,
    pub vgrf: Vec<f32>,
    pub contact: Vec<[bool; CONTACT_CHANNELS]>,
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
            let mut new = sk.clone();
            for s in Segment::ALL.iter().skip(1) {
                let i = s.index();
                let jitter = Vec3::new(
                    normal(rng, self.joint_offset_std_m),
                    normal(rng, self.joint_offset_std_m),
                    normal(rng, self.joint_offset_std_m),
                );
                new.offsets_m[i] =
                    sk.offsets_m[i] * (1.0 + normal(rng, self.bone_length_std)) + jitter;
            }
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
        if self.mirror && rng.random_bool(0.5) {
            mirror(w, frames);
        }
        let angle = if self.rotate {
            rng.random_range(0.0..std::f32::consts::TAU)
        } else {
            0.0
        };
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
}

impl Augment {
    /// Moves a window horizontally by N(0, `translate_m`) per axis. Applied to
    /// the network's input after centring, so that the network does not rely
    /// on the centring being exact.
    pub fn translate(&self, positions: &mut [f32], rng: &mut impl Rng) {
        let shift = [normal(rng, self.translate_m), normal(rng, self.translate_m)];
        for p in positions.chunks_exact_mut(3) {
            p[0] += shift[0];
            p[1] += shift[1];
        }
    }
}

/// Mirrors the lateral (world Y) axis, swaps left and right segments, the two
/// insoles' vGRFs and the feet's contact labels.
fn mirror(w: &mut Window, frames: usize) {
    let old = w.positions.clone();
    for k in 0..frames {
        for s in Segment::ALL {
            let (to, from) = (
                k * POSITION_CHANNELS + 3 * s.index(),
                k * POSITION_CHANNELS + 3 * s.mirror().index(),
            );
            w.positions[to] = old[from];
            w.positions[to + 1] = -old[from + 1];
            w.positions[to + 2] = old[from + 2];
        }
        let v = &mut w.vgrf[k * VGRF_CHANNELS..(k + 1) * VGRF_CHANNELS];
        let (l, r) = v.split_at_mut(VGRF_CHANNELS / 2);
        l.swap_with_slice(r);
        let c = &mut w.contact[k];
        *c = [c[2], c[3], c[0], c[1]];
    }
    // New skeletons need orientations mirrored too; mirroring comes after them.
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;
    use underfoot_drivers::body::Side;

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
            vgrf: vgrf.clone(),
            contact: contact.clone(),
        };
        mirror(&mut w, frames);
        assert_eq!(w.contact[0], [false, true, true, false]);
        assert_eq!(w.vgrf[0], 16.0);
        let lf = Segment::foot(Side::Left).index();
        let rf = Segment::foot(Side::Right).index();
        assert_eq!(w.positions[3 * lf], positions[3 * rf]);
        assert_eq!(w.positions[3 * lf + 1], -positions[3 * rf + 1]);
        mirror(&mut w, frames);
        assert_eq!((w.positions, w.vgrf, w.contact), (positions, vgrf, contact));
    }

    #[test]
    fn rotation_scale_and_translation_keep_shape() {
        let frames = 2;
        let positions: Vec<f32> = (0..frames * POSITION_CHANNELS)
            .map(|i| (i % 7) as f32 * 0.1)
            .collect();
        let mut w = Window {
            positions: positions.clone(),
            orientations: &[],
            skeleton: None,
            vgrf: vec![0.0; frames * VGRF_CHANNELS],
            contact: vec![[false; 4]; frames],
        };
        let a = Augment {
            scale_std: 0.0,
            mirror: false,
            skeletons: false,
            ..Augment::default()
        };
        a.apply(&mut w, &mut ChaCha8Rng::seed_from_u64(1));
        // Distances between segments survive a rigid motion.
        let d = |p: &[f32], i: usize, j: usize| {
            ((p[3 * i] - p[3 * j]).powi(2)
                + (p[3 * i + 1] - p[3 * j + 1]).powi(2)
                + (p[3 * i + 2] - p[3 * j + 2]).powi(2))
            .sqrt()
        };
        for (i, j) in [(0, 5), (3, 22), (10, 17)] {
            assert!((d(&w.positions, i, j) - d(&positions, i, j)).abs() < 1e-4);
        }
        // Heights are untouched without scaling.
        for k in 0..frames * 23 {
            assert!((w.positions[3 * k + 2] - positions[3 * k + 2]).abs() < 1e-6);
        }
    }
}
