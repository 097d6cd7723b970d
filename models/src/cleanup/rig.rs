//! Forward kinematics as tensor operations, for gradients: the 23-segment body
//! plus the four contact points, driven by global orientations and the pelvis
//! trajectory.
//!
//! With global orientations every joint's position is its parent's plus the
//! parent's rotation applied to a fixed rest offset, so positions are a fixed
//! linear map (ancestor sums) of the rotated offsets: one batched rotation and
//! one matrix product, whatever the chain depth. The rotation of a quaternion
//! (w, x, y, z) is the published `SU2.to_SO3` formula, which does not assume a
//! unit quaternion; for unit quaternions this is exactly the published FK.

use burn::tensor::{Device, Int, Tensor, TensorData};
use glam::Vec3;
use underfoot_drivers::body::{SEGMENT_COUNT, Segment};
use underfoot_drivers::skeleton::Skeleton;

use crate::footskate::{CONTACT_PARENTS, FootHeights};

/// Joints of the extended body: the 23 segments, then the four contact points
/// (left heel, left toe, right heel, right toe).
pub const RIG_JOINTS: usize = SEGMENT_COUNT + 4;

/// Joints with a parent: every joint but the pelvis.
const CHILDREN: usize = RIG_JOINTS - 1;

/// The extended body's fixed parts on a device.
#[derive(Clone, Debug)]
pub struct Rig {
    /// Each non-root joint's parent segment (joint j + 1's parent at j).
    parents: Tensor<1, Int>,
    /// Rest offsets of joints 1.., each in its parent's frame, metres: [1, 26, 1] per axis.
    offsets: [Tensor<3>; 3],
    /// [27, 26]: 1 where column c (joint c + 1) is joint r or one of its ancestors.
    ancestors: Tensor<2>,
}

/// Parent of each extended joint (None for the pelvis).
pub fn rig_parent(j: usize) -> Option<usize> {
    if j < SEGMENT_COUNT {
        Segment::ALL[j].parent().map(|p| p.index())
    } else {
        Some(CONTACT_PARENTS[j - SEGMENT_COUNT].index())
    }
}

/// Rest offsets of the extended joints in their parents' frames, metres.
pub fn rig_offsets(skeleton: &Skeleton, heights: &FootHeights) -> [Vec3; RIG_JOINTS] {
    std::array::from_fn(|j| {
        if j < SEGMENT_COUNT {
            skeleton.offsets_m[j]
        } else {
            Vec3::new(0.0, 0.0, -heights.of(j - SEGMENT_COUNT))
        }
    })
}

impl Rig {
    pub fn new(skeleton: &Skeleton, heights: &FootHeights, device: &Device) -> Rig {
        let offsets = rig_offsets(skeleton, heights);
        let parents: Vec<i64> = (1..RIG_JOINTS)
            .map(|j| rig_parent(j).expect("only the pelvis is a root") as i64)
            .collect();
        let axis = |a: usize| {
            let v: Vec<f32> = offsets[1..].iter().map(|o| o[a]).collect();
            Tensor::<3>::from_data(TensorData::new(v, [1, CHILDREN, 1]), device)
        };
        let mut anc = vec![0.0f32; RIG_JOINTS * CHILDREN];
        for r in 0..RIG_JOINTS {
            let mut j = r;
            while j > 0 {
                anc[r * CHILDREN + (j - 1)] = 1.0;
                j = rig_parent(j).expect("only the pelvis is a root");
            }
        }
        Rig {
            parents: Tensor::from_data(TensorData::new(parents, [CHILDREN]), device),
            offsets: [axis(0), axis(1), axis(2)],
            ancestors: Tensor::from_data(TensorData::new(anc, [RIG_JOINTS, CHILDREN]), device),
        }
    }

    /// Positions `[frames, 27, 3]` (metres) of global orientations
    /// `[frames, 23, 4]` (w, x, y, z) and pelvis positions `[frames, 3]`.
    pub fn forward(&self, orientations: Tensor<3>, pelvis: Tensor<2>) -> Tensor<3> {
        let [frames, _, _] = orientations.dims();
        let q = orientations.select(1, self.parents.clone());
        let c = |k: usize| q.clone().narrow(2, k, 1);
        let (w, x, y, z) = (c(0), c(1), c(2), c(3));
        let (x2, y2, z2) = (x.clone() * 2.0, y.clone() * 2.0, z.clone() * 2.0);
        let (wx, xx) = (w.clone() * x2.clone(), x.clone() * x2);
        let (wy, xy, yy) = (
            w.clone() * y2.clone(),
            x.clone() * y2.clone(),
            y.clone() * y2,
        );
        let (wz, xz, yz, zz) = (w * z2.clone(), x * z2.clone(), y * z2.clone(), z * z2);
        let [ox, oy, oz] = self.offsets.clone();
        let row = |a: Tensor<3>, b: Tensor<3>, c: Tensor<3>| {
            a * ox.clone() + b * oy.clone() + c * oz.clone()
        };
        let one = |t: Tensor<3>| t.neg().add_scalar(1.0);
        let dx = row(
            one(yy.clone() + zz.clone()),
            xy.clone() - wz.clone(),
            xz.clone() + wy.clone(),
        );
        let dy = row(xy + wz, one(xx.clone() + zz), yz.clone() - wx.clone());
        let dz = row(xz - wy, yz + wx, one(xx + yy));
        // [frames, 26, 3] -> [26, frames * 3] for the ancestor sums.
        let d = Tensor::cat(vec![dx, dy, dz], 2)
            .swap_dims(0, 1)
            .reshape([CHILDREN, frames * 3]);
        let p = self
            .ancestors
            .clone()
            .matmul(d)
            .reshape([RIG_JOINTS, frames, 3])
            .swap_dims(0, 1);
        p + pelvis.unsqueeze_dim::<3>(1)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::footskate::HeightSource;
    fn values<const D: usize>(t: &burn::tensor::Tensor<D>) -> Vec<f32> {
        crate::network::values(t).unwrap()
    }
    use glam::Quat;

    pub(crate) fn test_skeleton() -> Skeleton {
        let mut offsets_m = [Vec3::ZERO; SEGMENT_COUNT];
        for (i, o) in offsets_m.iter_mut().enumerate() {
            let f = i as f32;
            *o = Vec3::new(0.05 * f.sin(), 0.04 * f.cos(), -0.1 - 0.01 * f);
        }
        offsets_m[0] = Vec3::new(0.0, 0.0, 0.95);
        Skeleton { offsets_m }
    }

    #[test]
    fn rig_positions_are_the_skeletons_forward_kinematics_plus_the_contact_points() {
        let device = crate::Backend::Flex.device();
        let sk = test_skeleton();
        let heights = FootHeights {
            heel_m: 0.08,
            toe_m: 0.02,
            source: HeightSource::Regression,
        };
        let frames = 3;
        let qs: Vec<Quat> = (0..frames * SEGMENT_COUNT)
            .map(|i| Quat::from_axis_angle(Vec3::new(1.0, -2.0, 0.5).normalize(), 0.1 * i as f32))
            .collect();
        let pelvis: Vec<Vec3> = (0..frames).map(|f| Vec3::new(f as f32, 2.0, 0.9)).collect();
        let q: Vec<f32> = qs.iter().flat_map(|q| [q.w, q.x, q.y, q.z]).collect();
        let p: Vec<f32> = pelvis.iter().flat_map(|v| v.to_array()).collect();
        let rig = Rig::new(&sk, &heights, &device);
        let out = values(&rig.forward(
            Tensor::from_data(TensorData::new(q, [frames, SEGMENT_COUNT, 4]), &device),
            Tensor::from_data(TensorData::new(p, [frames, 3]), &device),
        ));
        for f in 0..frames {
            let fq: [Quat; SEGMENT_COUNT] = qs[f * SEGMENT_COUNT..(f + 1) * SEGMENT_COUNT]
                .try_into()
                .unwrap();
            let want = sk.forward_kinematics(pelvis[f], &fq);
            for j in 0..RIG_JOINTS {
                let w = if j < SEGMENT_COUNT {
                    want[j]
                } else {
                    let s = CONTACT_PARENTS[j - SEGMENT_COUNT].index();
                    want[s] + fq[s] * Vec3::new(0.0, 0.0, -heights.of(j - SEGMENT_COUNT))
                };
                let got = Vec3::from_slice(&out[(f * RIG_JOINTS + j) * 3..][..3]);
                assert!(
                    (got - w).length() < 1e-5,
                    "frame {f} joint {j}: {got} vs {w}"
                );
            }
        }
    }
}
