//! Footskate cleanup with vGRF invariance (thesis section 5.6): inverse
//! kinematics by gradient descent on the global orientations and the pelvis
//! trajectory, with Ψ's contacts as constraints and Ψ itself in the loss, so
//! that the cleaned motion keeps the vGRFs of the original.
//!
//! The steps and defaults are those of the published `footskate.py`
//! (InterDigitalInc/UnderPressure), written anew: F̃ = Ψ(FK(Q̃, S, P̃)),
//! C = Γ(F̃); four contact points under the feet; each contact range's target
//! is its point's horizontal position at the range's middle frame, at height
//! 0, weighted by a smoothed rectangle; Adam (lr 1e-2) for N iterations on
//! ω_q Σ(‖Q‖ - 1)² + ω_t (pelvis velocity deviation) + ω_c (weighted squared
//! target distances) + ω_v MSLE(Ψ(FK(Q/‖Q‖, S, P)), F̃); then the quaternions
//! are normalised and the published smoothing pass runs.

pub mod adam;
pub mod files;
pub mod options;
pub mod psi;
pub mod ranges;
pub mod rig;
pub mod smooth;
pub mod summary;

use std::time::Instant;

use burn::module::Module;
use burn::nn::DropoutConfig;
use burn::tensor::{Device, Tensor, TensorData};
use glam::{Quat, Vec3};
use underfoot_dataset::ContactParams;
use underfoot_drivers::body::{SEGMENT_COUNT, Segment};
use underfoot_drivers::motion::quat_wxyz;
use underfoot_drivers::skeleton::Skeleton;

use crate::error::ModelError;
use crate::footskate::{FootHeights, Footskate, footskate};
use crate::model::{ModelKind, Network, Trained, vgrf_contacts};
use crate::network::{ConvNet, InputConvention, values};
use adam::Adam;
pub use files::{MotionInput, write_cleaned};
pub use options::{CleanupOverrides, ContactsFrom};
use psi::psi_vgrf;
use ranges::{ContactTargets, contact_ranges, contact_targets};
use rig::{RIG_JOINTS, Rig};
use smooth::Smoothing;

/// Frame rate of every motion here, Hz (Ψ's).
pub const RATE_HZ: f64 = 100.0;

/// A motion as the cleanup sees it: global orientations, the pelvis
/// trajectory and the skeleton; positions follow by forward kinematics.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    pub frames: usize,
    /// frames x 23 x (w, x, y, z), global.
    pub orientations: Vec<f32>,
    /// frames x 3, metres, Z up.
    pub pelvis_m: Vec<f32>,
    pub skeleton: Skeleton,
}

impl Motion {
    /// Segment positions, frames x 69 (metres), by forward kinematics.
    pub fn positions(&self) -> Vec<f32> {
        let mut out = Vec::with_capacity(self.frames * SEGMENT_COUNT * 3);
        for f in 0..self.frames {
            let q: [Quat; SEGMENT_COUNT] = std::array::from_fn(|s| {
                let q = &self.orientations[(f * SEGMENT_COUNT + s) * 4..][..4];
                quat_wxyz(q[0], q[1], q[2], q[3])
            });
            let p = Vec3::from_slice(&self.pelvis_m[f * 3..f * 3 + 3]);
            out.extend(
                self.skeleton
                    .forward_kinematics(p, &q)
                    .iter()
                    .flat_map(|v| v.to_array()),
            );
        }
        out
    }

    /// A motion from recorded poses (positions frames x 69, orientations
    /// frames x 92), e.g. a dataset take: each rest offset is the mean over
    /// the frames of the child's position in its parent's frame; the root's
    /// is the first frame's pelvis (a take has no rest pose).
    pub fn from_poses(
        positions: &[f32],
        orientations: &[f32],
        frames: usize,
    ) -> Result<Motion, ModelError> {
        if frames == 0
            || positions.len() < frames * SEGMENT_COUNT * 3
            || orientations.len() < frames * SEGMENT_COUNT * 4
        {
            return Err(ModelError::Config(format!(
                "a motion needs frames x 69 positions and frames x 92 orientations; got {} and {} values for {frames} frames",
                positions.len(),
                orientations.len()
            )));
        }
        let mut offsets_m = [Vec3::ZERO; SEGMENT_COUNT];
        offsets_m[0] = Vec3::from_slice(&positions[..3]);
        for s in Segment::ALL {
            let Some(parent) = s.parent() else { continue };
            let (i, p) = (s.index(), parent.index());
            let mut sum = Vec3::ZERO;
            for f in 0..frames {
                let q = &orientations[(f * SEGMENT_COUNT + p) * 4..][..4];
                let q = quat_wxyz(q[0], q[1], q[2], q[3]).normalize();
                let at =
                    |j: usize| Vec3::from_slice(&positions[(f * SEGMENT_COUNT + j) * 3..][..3]);
                sum += q.inverse() * (at(i) - at(p));
            }
            offsets_m[i] = sum / frames as f32;
        }
        Ok(Motion {
            frames,
            orientations: orientations[..frames * SEGMENT_COUNT * 4].to_vec(),
            pelvis_m: (0..frames)
                .flat_map(|f| positions[f * SEGMENT_COUNT * 3..][..3].to_vec())
                .collect(),
            skeleton: Skeleton { offsets_m },
        })
    }
}

/// The cleanup's settings; the defaults are the published ones
/// (`demo.py`'s `Cleaner(iterations=100, qweight=1e-3, tweight=1e2,
/// cweight=1e-5, fweight=5e-5, margin=5)`).
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CleanupConfig {
    pub iterations: usize,
    pub learning_rate: f64,
    /// ω_q: quaternion norms.
    pub quaternion_weight: f64,
    /// ω_t: pelvis velocity deviation.
    pub trajectory_weight: f64,
    /// ω_c: contact points to their targets.
    pub contact_weight: f64,
    /// ω_v: MSLE of Ψ's vGRFs to the original's (0: the IK-only variant).
    pub vgrf_weight: f64,
    /// Frames of each contact range's smoothed edges.
    pub margin: usize,
    /// The final smoothing pass (None: skipped).
    pub smoothing: Option<Smoothing>,
    /// Γ, from Ψ's vGRFs to contacts.
    pub contact: ContactParams,
}

impl Default for CleanupConfig {
    fn default() -> CleanupConfig {
        CleanupConfig {
            iterations: 100,
            learning_rate: 1e-2,
            quaternion_weight: 1e-3,
            trajectory_weight: 1e2,
            contact_weight: 1e-5,
            vgrf_weight: 5e-5,
            margin: 5,
            smoothing: Some(Smoothing::default()),
            contact: ContactParams::default(),
        }
    }
}

/// The four loss terms, unweighted.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize)]
pub struct LossTerms {
    pub quaternion: f64,
    pub trajectory: f64,
    pub contact: f64,
    pub vgrf: f64,
    pub total: f64,
}

/// What a cleanup did, with the measure before and after.
/// [`CleanupReport::nothing_done`] is the report of a cleanup that did
/// nothing, for a report filled in field by field.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct CleanupReport {
    /// Footskate (mean horizontal contact-point speed in contact, m/s) of
    /// the input and of the output, under Ψ's contacts of the input.
    pub footskate_before_m_s: Option<f64>,
    pub footskate_after_m_s: Option<f64>,
    pub footskate_before: Footskate,
    pub footskate_after: Footskate,
    /// The output has more footskate than the input (under the same
    /// contacts): the cleanup made the motion worse, as it can on a motion
    /// that was clean to begin with. `underfoot cleanup` fails on it unless
    /// told `--allow-worse`.
    pub worse: bool,
    /// MSLE of Ψ's vGRFs of the output to those of the input.
    pub vgrf_msle: f64,
    /// Largest displacement of a segment origin, metres.
    pub max_joint_displacement_m: f64,
    /// Mean displacement of the segment origins, metres.
    pub mean_joint_displacement_m: f64,
    /// Frames with at least one location in contact.
    pub contact_frames: usize,
    /// Contact ranges (targets).
    pub contact_ranges: usize,
    pub iterations: usize,
    pub seconds: f64,
    pub heights: FootHeights,
    /// Loss terms at the first and the last iteration.
    pub loss_first: LossTerms,
    pub loss_last: LossTerms,
}

impl CleanupReport {
    /// The report of a cleanup of contact points at `heights` that did
    /// nothing and measured nothing: no iteration, no contact, no step in
    /// contact before or after (each footskate None), no displacement, a
    /// vGRF MSLE and loss terms of 0, not worse, 0 s. The heights are the
    /// caller's: a report never claims heights nobody measured or regressed.
    pub fn nothing_done(heights: FootHeights) -> CleanupReport {
        CleanupReport {
            footskate_before_m_s: None,
            footskate_after_m_s: None,
            footskate_before: Footskate::default(),
            footskate_after: Footskate::default(),
            worse: false,
            vgrf_msle: 0.0,
            max_joint_displacement_m: 0.0,
            mean_joint_displacement_m: 0.0,
            contact_frames: 0,
            contact_ranges: 0,
            iterations: 0,
            seconds: 0.0,
            heights,
            loss_first: LossTerms::default(),
            loss_last: LossTerms::default(),
        }
    }
}

/// A cleaned motion, the contacts it was cleaned under and its report.
#[derive(Clone, Debug)]
pub struct Cleaned {
    pub motion: Motion,
    /// Γ(Ψ) of the input, frames x 4.
    pub contacts: Vec<[bool; 4]>,
    /// Ψ's vGRFs of the input and of the output, frames x 32 (body weights).
    pub vgrf_before: Vec<f32>,
    pub vgrf_after: Vec<f32>,
    pub report: CleanupReport,
}

/// Ψ from a trained model, ready to run inside the cleanup's loss: no
/// dropout, no weight gradients. Its device must be an autodiff device.
pub fn psi_network(trained: Trained) -> Result<(ConvNet, InputConvention), ModelError> {
    match trained {
        Trained::Network(ModelKind::Vgrf, Network::Conv(mut net), input) => {
            net.dropout = DropoutConfig::new(0.0).init();
            Ok((net.no_grad(), input))
        }
        other => Err(ModelError::Config(format!(
            "the cleanup needs Ψ (a vgrf checkpoint), not {}",
            other.kind().name()
        ))),
    }
}

/// Everything the loss needs besides the parameters, on the autodiff device.
struct Problem<'a> {
    rig: Rig,
    net: &'a ConvNet,
    input: InputConvention,
    cfg: &'a CleanupConfig,
    frames: usize,
    /// [frames, 4, 1] and [frames, 4, 3].
    weights: Tensor<3>,
    targets: Tensor<3>,
    /// [frames - 1, 3], m/s.
    velocity0: Option<Tensor<2>>,
    /// ln(1 + F̃), [1, frames, 32].
    log_vgrf0: Tensor<3>,
}

/// Body positions `[1, frames, 69]` of rig positions `[frames, 27, 3]`.
fn body_positions(rig_positions: Tensor<3>, frames: usize) -> Tensor<3> {
    rig_positions
        .narrow(1, 0, SEGMENT_COUNT)
        .reshape([1, frames, SEGMENT_COUNT * 3])
}

fn velocity(pelvis: Tensor<2>, frames: usize) -> Option<Tensor<2>> {
    (frames >= 2).then(|| {
        (pelvis.clone().narrow(0, 1, frames - 1) - pelvis.narrow(0, 0, frames - 1)) * RATE_HZ
    })
}

fn scalar(t: &Tensor<1>) -> f64 {
    f64::from(t.clone().into_scalar::<f32>())
}

impl Problem<'_> {
    /// The weighted loss and its terms; terms with weight 0 are not computed.
    fn loss(&self, q: Tensor<3>, p: Tensor<2>) -> (Tensor<1>, LossTerms) {
        let cfg = self.cfg;
        let f = self.frames;
        let device = q.device();
        let mut total = Tensor::<1>::zeros([1], &device);
        let mut terms = LossTerms::default();
        if cfg.quaternion_weight > 0.0 {
            // The published mean runs over the extended body's 27 joints; the
            // contact points' own orientations never change and add nothing.
            let n = q.clone().square().sum_dim(2).sqrt().sub_scalar(1.0);
            let l = n.square().sum() / (f * RIG_JOINTS) as f64;
            terms.quaternion = scalar(&l);
            total = total + l * cfg.quaternion_weight;
        }
        if let (true, Some(v0)) = (cfg.trajectory_weight > 0.0, &self.velocity0) {
            let v = velocity(p.clone(), f).expect("two frames");
            let l = (v - v0.clone()).square().sum() / (f - 1) as f64;
            terms.trajectory = scalar(&l);
            total = total + l * cfg.trajectory_weight;
        }
        if cfg.contact_weight > 0.0 || cfg.vgrf_weight > 0.0 {
            let unit = q.clone() / q.square().sum_dim(2).sqrt();
            let positions = self.rig.forward(unit, p);
            if cfg.contact_weight > 0.0 {
                let points = positions.clone().narrow(1, SEGMENT_COUNT, 4);
                let d2 = (points - self.targets.clone()).square().sum_dim(2);
                let l = (d2 * self.weights.clone()).sum();
                terms.contact = scalar(&l);
                total = total + l * cfg.contact_weight;
            }
            if cfg.vgrf_weight > 0.0 {
                let v = psi_vgrf(self.net, body_positions(positions, f), self.input);
                let l = (v.log1p() - self.log_vgrf0.clone()).square().mean();
                terms.vgrf = scalar(&l);
                total = total + l * cfg.vgrf_weight;
            }
        }
        terms.total = scalar(&total);
        (total, terms)
    }
}

fn tensor3(v: Vec<f32>, shape: [usize; 3], device: &Device) -> Tensor<3> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

fn tensor2(v: Vec<f32>, shape: [usize; 2], device: &Device) -> Tensor<2> {
    Tensor::from_data(TensorData::new(v, shape), device)
}

/// Rig positions (frames x 27 x 3, flat) of a motion's orientations and pelvis.
fn rig_positions(
    rig: &Rig,
    q: &[f32],
    p: &[f32],
    frames: usize,
    device: &Device,
) -> Result<Vec<f32>, ModelError> {
    values(&rig.forward(
        tensor3(q.to_vec(), [frames, SEGMENT_COUNT, 4], device),
        tensor2(p.to_vec(), [frames, 3], device),
    ))
}

/// The contact points (frames x 4) of flat rig positions.
fn points_of(rig_positions: &[f32], frames: usize) -> Vec<[Vec3; 4]> {
    (0..frames)
        .map(|f| {
            std::array::from_fn(|l| {
                Vec3::from_slice(&rig_positions[(f * RIG_JOINTS + SEGMENT_COUNT + l) * 3..][..3])
            })
        })
        .collect()
}

/// Ψ's vGRFs (frames x 32) of the body in flat rig positions.
fn vgrf_of(
    net: &ConvNet,
    input: InputConvention,
    rig_positions: &[f32],
    frames: usize,
    device: &Device,
) -> Result<Vec<f32>, ModelError> {
    let body = (0..frames)
        .flat_map(|t| rig_positions[t * RIG_JOINTS * 3..][..SEGMENT_COUNT * 3].to_vec())
        .collect();
    values(&psi_vgrf(
        net,
        tensor3(body, [1, frames, SEGMENT_COUNT * 3], device),
        input,
    ))
}

/// The largest and the mean displacement of the segment origins between two
/// flat rig positions, metres.
fn displacement(before: &[f32], after: &[f32], frames: usize) -> (f64, f64) {
    let (mut max_d, mut sum_d) = (0.0f64, 0.0f64);
    for t in 0..frames {
        for j in 0..SEGMENT_COUNT {
            let k = (t * RIG_JOINTS + j) * 3;
            let d = f64::from(
                (Vec3::from_slice(&after[k..k + 3]) - Vec3::from_slice(&before[k..k + 3])).length(),
            );
            max_d = max_d.max(d);
            sum_d += d;
        }
    }
    (max_d, sum_d / (frames * SEGMENT_COUNT) as f64)
}

/// Whether footskate `after` exceeds `before` (m/s). Both are measured under
/// the same contacts, so one is absent only when no location is ever in
/// contact, and then there is nothing to be worse at.
pub fn is_worse(before_m_s: Option<f64>, after_m_s: Option<f64>) -> bool {
    matches!((before_m_s, after_m_s), (Some(b), Some(a)) if a > b)
}

/// Cleans `motion` (at 100 Hz) with Ψ (`net`, from [`psi_network`], on the
/// autodiff device `device`), under Γ(Ψ)'s contacts or, when given, under
/// `given` contacts (frames x 4, e.g. a dataset's measured labels).
pub fn cleanup(
    net: &ConvNet,
    input: InputConvention,
    motion: &Motion,
    heights: FootHeights,
    given: Option<&[[bool; 4]]>,
    cfg: &CleanupConfig,
    device: &Device,
) -> Result<Cleaned, ModelError> {
    let started = Instant::now();
    let f = motion.frames;
    if f == 0 {
        return Err(ModelError::Config("the motion has no frames".into()));
    }
    let rig = Rig::new(&motion.skeleton, &heights, device);
    let before = rig_positions(&rig, &motion.orientations, &motion.pelvis_m, f, device)?;
    let vgrf_before = vgrf_of(net, input, &before, f, device)?;
    let contacts = match given {
        Some(c) if c.len() != f => {
            return Err(ModelError::Config(format!(
                "{} contact frames for a motion of {f} frames",
                c.len()
            )));
        }
        Some(c) => c.to_vec(),
        None => vgrf_contacts(&vgrf_before, f, &cfg.contact),
    };
    let points_before = points_of(&before, f);
    let ContactTargets {
        weights,
        targets,
        ranges,
    } = contact_targets(contact_ranges(&contacts), &points_before, cfg.margin);
    let problem = Problem {
        rig: rig.clone(),
        net,
        input,
        cfg,
        frames: f,
        weights: tensor3(weights, [f, 4, 1], device),
        targets: tensor3(targets, [f, 4, 3], device),
        velocity0: velocity(tensor2(motion.pelvis_m.clone(), [f, 3], device), f),
        log_vgrf0: tensor3(vgrf_before.clone(), [1, f, 32], device).log1p(),
    };
    let (mut q, mut p) = (motion.orientations.clone(), motion.pelvis_m.clone());
    let (mut aq, mut ap) = (
        Adam::new(q.len(), cfg.learning_rate),
        Adam::new(p.len(), cfg.learning_rate),
    );
    let (mut first, mut last) = (LossTerms::default(), LossTerms::default());
    for i in 0..cfg.iterations {
        let qt = tensor3(q.clone(), [f, SEGMENT_COUNT, 4], device).require_grad();
        let pt = tensor2(p.clone(), [f, 3], device).require_grad();
        let (loss, terms) = problem.loss(qt.clone(), pt.clone());
        if i == 0 {
            first = terms;
        }
        last = terms;
        let grads = loss.backward();
        if let Some(g) = qt.grad(&grads) {
            aq.step(&mut q, &values(&g)?);
        }
        if let Some(g) = pt.grad(&grads) {
            ap.step(&mut p, &values(&g)?);
        }
    }
    smooth::normalise(&mut q);
    if let Some(s) = &cfg.smoothing {
        smooth::smooth(&rig, &mut q, &mut p, s, device)?;
    }
    let after = rig_positions(&rig, &q, &p, f, device)?;
    let vgrf_after = vgrf_of(net, input, &after, f, device)?;
    let vgrf_msle = vgrf_before
        .iter()
        .zip(&vgrf_after)
        .map(|(a, b)| (f64::from(*a).ln_1p() - f64::from(*b).ln_1p()).powi(2))
        .sum::<f64>()
        / vgrf_before.len() as f64;
    let (max_d, mean_d) = displacement(&before, &after, f);
    let fs_before = footskate(&points_before, &contacts, RATE_HZ);
    let fs_after = footskate(&points_of(&after, f), &contacts, RATE_HZ);
    let worse = is_worse(fs_before.overall_m_s, fs_after.overall_m_s);
    let report = CleanupReport {
        worse,
        footskate_before_m_s: fs_before.overall_m_s,
        footskate_after_m_s: fs_after.overall_m_s,
        footskate_before: fs_before,
        footskate_after: fs_after,
        vgrf_msle,
        max_joint_displacement_m: max_d,
        mean_joint_displacement_m: mean_d,
        contact_frames: contacts.iter().filter(|c| c.iter().any(|&b| b)).count(),
        contact_ranges: ranges.len(),
        iterations: cfg.iterations,
        seconds: started.elapsed().as_secs_f64(),
        heights,
        loss_first: first,
        loss_last: last,
    };
    Ok(Cleaned {
        motion: Motion {
            frames: f,
            orientations: q,
            pelvis_m: p,
            skeleton: motion.skeleton.clone(),
        },
        contacts,
        vgrf_before,
        vgrf_after,
        report,
    })
}

#[cfg(test)]
mod tests;
