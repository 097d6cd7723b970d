//! The whole body at one instant: feet from the plan, pelvis over the centre of
//! mass, trunk, arms, and the legs solved to reach the feet.

use glam::{Mat3, Quat, Vec2, Vec3};
use underfoot_drivers::{SEGMENT_COUNT, Segment, Side};

use crate::anthropometry::SimSubject;
use crate::feet::FootState;
use crate::plan::Plan;
use crate::vertical::Vertical;

/// A body pose in the world frame (metres, Z up).
#[derive(Clone, Debug, PartialEq)]
pub struct Pose {
    pub orientations: [Quat; SEGMENT_COUNT],
    pub positions_m: [Vec3; SEGMENT_COUNT],
    pub com_m: Vec3,
    /// Left, right.
    pub feet: [FootState; 2],
}

/// The rotation that takes a rest frame (bone direction `rest_dir`, lateral axis
/// `rest_side`) onto a target frame (`dir`, `side`). The lateral axis of a leg is
/// the knee's hinge axis, perpendicular to both bones in every pose, so the frame
/// stays well conditioned even when a bone points along the foot (deep crouch).
fn frame_rotation(rest_dir: Vec3, rest_side: Vec3, dir: Vec3, side: Vec3) -> Quat {
    let basis = |a: Vec3, l: Vec3| {
        let a = a.normalize();
        let mut l = l - l.dot(a) * a;
        if l.length_squared() < 1e-10 {
            l = a.any_orthonormal_vector();
        }
        let l = l.normalize();
        Mat3::from_cols(a, l, a.cross(l))
    };
    let r = basis(dir, side) * basis(rest_dir, rest_side).transpose();
    Quat::from_mat3(&r).normalize()
}

/// Knee position of a two-bone leg from hip to ankle, bending toward `hint`.
fn knee(hip: Vec3, ankle: Vec3, thigh: f32, shank: f32, hint: Vec3) -> Vec3 {
    let d = ankle - hip;
    let dist = d
        .length()
        .clamp((thigh - shank).abs() + 1e-4, thigh + shank - 1e-6);
    let u = d.normalize_or(Vec3::NEG_Z);
    let cos_a =
        ((thigh * thigh + dist * dist - shank * shank) / (2.0 * thigh * dist)).clamp(-1.0, 1.0);
    let mut h = hint - hint.dot(u) * u;
    if h.length_squared() < 1e-10 {
        h = u.any_orthonormal_vector();
    }
    hip + thigh * (cos_a * u + (1.0 - cos_a * cos_a).sqrt() * h.normalize())
}

const LEGS: [(Side, Segment, Segment, Segment, Segment); 2] = [
    (
        Side::Left,
        Segment::LeftUpperLeg,
        Segment::LeftLowerLeg,
        Segment::LeftFoot,
        Segment::LeftToe,
    ),
    (
        Side::Right,
        Segment::RightUpperLeg,
        Segment::RightLowerLeg,
        Segment::RightFoot,
        Segment::RightToe,
    ),
];

const ARMS: [(Side, Segment, Segment, Segment, Segment, f32); 2] = [
    (
        Side::Left,
        Segment::LeftShoulder,
        Segment::LeftUpperArm,
        Segment::LeftForeArm,
        Segment::LeftHand,
        -1.0,
    ),
    (
        Side::Right,
        Segment::RightShoulder,
        Segment::RightUpperArm,
        Segment::RightForeArm,
        Segment::RightHand,
        1.0,
    ),
];

/// The body with the pelvis at the given height.
pub fn body_at(plan: &Plan, subject: &SimSubject, t: f64, pelvis_z: f32) -> Pose {
    let sk = &subject.skeleton;
    let feet = [
        plan.foot(subject, Side::Left, t),
        plan.foot(subject, Side::Right, t),
    ];
    let psi = plan.facing_rad;
    let fwd = Vec3::new(psi.cos(), psi.sin(), 0.0);
    let pelvis_xy: Vec2 = plan.pelvis_xy(t);
    let pelvis = Vec3::new(pelvis_xy.x, pelvis_xy.y, pelvis_z);
    let ahead = |f: &FootState| (f.ankle_m - pelvis).dot(fwd);
    let stride = ahead(&feet[0]) - ahead(&feet[1]);
    let yaw_pelvis = psi - (0.15 * stride).clamp(-0.2, 0.2);
    let yaw_thorax = psi + 0.5 * (psi - yaw_pelvis);
    let lean = plan.lean.at(t) as f32;
    let mut q = [Quat::IDENTITY; SEGMENT_COUNT];
    let set = |q: &mut [Quat; SEGMENT_COUNT], s: Segment, r: Quat| q[s.index()] = r;
    let yp = |yaw: f32, pitch: f32| Quat::from_rotation_z(yaw) * Quat::from_rotation_y(pitch);
    set(&mut q, Segment::Pelvis, yp(yaw_pelvis, 0.4 * lean));
    for (s, k, f) in [
        (Segment::L5, 0.25, 0.55),
        (Segment::L3, 0.5, 0.7),
        (Segment::T12, 0.75, 0.85),
        (Segment::T8, 1.0, 1.0),
    ] {
        set(
            &mut q,
            s,
            yp(yaw_pelvis + k * (yaw_thorax - yaw_pelvis), f * lean),
        );
    }
    set(&mut q, Segment::Neck, yp(psi, 0.5 * lean));
    set(&mut q, Segment::Head, yp(psi, 0.2 * lean));
    let thorax = q[Segment::T8.index()];
    let arm_gain = plan.arm_gain.at(t) as f32;
    let arm_forward = plan.arm_forward.at(t) as f32;
    let elbow = plan.elbow.at(t) as f32;
    for (side, shoulder, upper, fore, hand, down) in ARMS {
        let leg = &feet[crate::plan::side_index(side)];
        let swing = (-arm_gain * ahead(leg)).clamp(-0.7, 0.7) + arm_forward;
        let hang = Quat::from_rotation_x(down * (std::f32::consts::FRAC_PI_2 - 0.1));
        let base = Quat::from_rotation_z(yaw_thorax);
        set(&mut q, shoulder, thorax);
        set(&mut q, upper, base * Quat::from_rotation_y(-swing) * hang);
        let lower = base * Quat::from_rotation_y(-(swing + elbow)) * hang;
        set(&mut q, fore, lower);
        set(&mut q, hand, lower);
    }
    let q_pelvis = q[Segment::Pelvis.index()];
    for (side, upper, lower, foot, toe) in LEGS {
        let f = &feet[crate::plan::side_index(side)];
        let hip = pelvis + q_pelvis * sk.offsets_m[upper.index()];
        let thigh_rest = sk.offsets_m[lower.index()];
        let shank_rest = sk.offsets_m[foot.index()];
        // The knee points where the foot heads, horizontally: the foot's own pitch
        // can line its axis up with the leg (a toe-first step down).
        let hint = Vec3::new(f.yaw_rad.cos(), f.yaw_rad.sin(), 0.0);
        let k = knee(
            hip,
            f.ankle_m,
            thigh_rest.length(),
            shank_rest.length(),
            hint,
        );
        // The knee's hinge: perpendicular to the plane of hip, knee and ankle.
        let hinge = (k - hip).cross(f.ankle_m - k);
        let hinge = if hinge.length_squared() > 1e-12 {
            -hinge.normalize()
        } else {
            (f.foot * Vec3::Y).normalize()
        };
        set(
            &mut q,
            upper,
            frame_rotation(thigh_rest, Vec3::Y, k - hip, hinge),
        );
        set(
            &mut q,
            lower,
            frame_rotation(shank_rest, Vec3::Y, f.ankle_m - k, hinge),
        );
        set(&mut q, foot, f.foot);
        set(&mut q, toe, f.toe);
    }
    let positions_m = sk.forward_kinematics(pelvis, &q);
    let com_m = subject.centre_of_mass(&q, &positions_m);
    Pose {
        orientations: q,
        positions_m,
        com_m,
        feet,
    }
}

/// The body at `t` with its centre of mass at the integrated height: the pelvis
/// height is found by fixed-point iteration (the legs' pose changes the centre of
/// mass a little as the pelvis moves).
pub fn pose(
    plan: &Plan,
    subject: &SimSubject,
    vertical: &Vertical,
    com_above_pelvis_m: f64,
    t: f64,
) -> Pose {
    let target = vertical.com_z(t);
    let mut z = (target - com_above_pelvis_m) as f32;
    let mut p = body_at(plan, subject, t, z);
    for _ in 0..3 {
        z += (target - f64::from(p.com_m.z)) as f32;
        p = body_at(plan, subject, t, z);
    }
    p
}

/// Height of the centre of mass above the pelvis in quiet standing, metres.
pub fn standing_com_above_pelvis(plan: &Plan, subject: &SimSubject) -> f64 {
    let t = -1e6;
    let z = plan.pelvis_z(t) as f32;
    let p = body_at(plan, subject, t, z);
    f64::from(p.com_m.z - z)
}

/// Where a supporting leg of the integrated body would be stretched beyond 99 %
/// of its length: `(t, dz)` with the pelvis lowering that brings it back to
/// 98.5 %, sampled every `step_s` over `[t0, t1]`.
pub fn reach_violations(
    plan: &Plan,
    subject: &SimSubject,
    vertical: &Vertical,
    com_above_pelvis_m: f64,
    (t0, t1): (f64, f64),
    step_s: f64,
) -> Vec<(f64, f64)> {
    let leg = subject.leg_m();
    let mut out = Vec::new();
    let n = ((t1 - t0) / step_s).ceil() as usize;
    for i in 0..=n {
        let t = t0 + i as f64 * step_s;
        if !plan.supported(t) {
            continue;
        }
        let p = pose(plan, subject, vertical, com_above_pelvis_m, t);
        let mut need = 0.0f32;
        for (side, upper, _, _, _) in LEGS {
            let f = &p.feet[crate::plan::side_index(side)];
            if !f.on_ground {
                continue;
            }
            let hip = p.positions_m[upper.index()];
            let d = f.ankle_m - hip;
            if d.length() > 0.99 * leg {
                let horizontal = d.truncate().length().min(0.98 * leg);
                let target = 0.985 * leg;
                let dz = (hip.z - f.ankle_m.z) - (target * target - horizontal * horizontal).sqrt();
                need = need.max(dz + 0.002);
            }
        }
        if need > 0.0 {
            out.push((t, f64::from(need)));
        }
    }
    out
}
