//! Physical checks on simulated takes of every activity: the kind of errors a toy
//! generator makes (footskate, feet through the floor, forces that do not balance
//! the weight, stretching bones) fail here.

use glam::Vec3;
use underfoot_drivers::Segment;
use underfoot_sim::session::session_subjects;
use underfoot_sim::suit::SUIT_RATE_HZ;
use underfoot_sim::{Activity, Take, TakeConfig};

fn take(activity: Activity, seconds: f64, seed: u64) -> Take {
    let subject = &session_subjects(3, seed)[(seed % 3) as usize];
    Take::new(
        subject,
        activity.name(),
        &TakeConfig::new(activity, seconds),
        seed,
    )
}

struct Metrics {
    mean_force_bw: f64,
    max_planted_speed_mps: f32,
    worst_planted: String,
    min_clearance_m: f32,
    worst_clearance: String,
    max_bone_error_m: f32,
    /// Fastest any segment origin moves from one frame to the next, m/s, and
    /// fastest any segment turns, rad/s: transitions have no jumps.
    max_speed_mps: f32,
    max_turn_rad_s: f32,
    worst_motion: String,
}

fn metrics(take: &Take) -> Metrics {
    let subject = &take.subject;
    let mass = f64::from(subject.mass_kg());
    let frames = take.truth_frames();
    let total: f64 = frames
        .iter()
        .map(|f| f64::from(f.force_bw[0] + f.force_bw[1] + f.chair_bw))
        .sum();
    let mean_force_bw = total / frames.len() as f64;
    let g = &subject.foot;
    let heel_local = Vec3::new(-g.heel_back_m, 0.0, -g.ankle_height_m);
    let h = 1.0 / SUIT_RATE_HZ;
    let mut max_speed = 0.0f32;
    let mut worst_planted = String::new();
    let mut min_clearance = f32::INFINITY;
    let mut worst_clearance = String::new();
    let mut max_bone = 0.0f32;
    let mut max_speed_mps = 0.0f32;
    let mut max_turn_rad_s = 0.0f32;
    let mut previous: Option<underfoot_sim::pose::Pose> = None;
    let mut worst_motion = String::new();
    let points = |p: &underfoot_sim::pose::Pose| {
        [
            [
                p.positions_m[Segment::LeftFoot.index()]
                    + p.orientations[Segment::LeftFoot.index()] * heel_local,
                p.positions_m[Segment::LeftToe.index()],
            ],
            [
                p.positions_m[Segment::RightFoot.index()]
                    + p.orientations[Segment::RightFoot.index()] * heel_local,
                p.positions_m[Segment::RightToe.index()],
            ],
        ]
    };
    let sk = &subject.skeleton;
    for i in 0..take.suit_frames {
        let t = i as f64 * h;
        let p = take.pose(t);
        let a = points(&take.pose(t - h));
        let b = points(&take.pose(t + h));
        let loads = take.loads(t);
        for side in 0..2 {
            let (heel, toe) = loads.contacts(side, mass);
            for (k, on) in [heel, toe].into_iter().enumerate() {
                if on {
                    // The slower of the two one-sided speeds: at touchdown the frame
                    // before is still in the air, at lift-off the frame after.
                    let here = points(&p)[side][k];
                    let back = (here - a[side][k]).length();
                    let ahead = (b[side][k] - here).length();
                    let v = back.min(ahead) / h as f32;
                    if v > max_speed {
                        max_speed = v;
                        worst_planted = format!("t={t:.3} side={side} point={k}");
                    }
                }
            }
        }
        for s in Segment::ALL {
            let q = p.positions_m[s.index()];
            let ground = take.plan.terrain.height_m(q.truncate());
            if q.z - ground < min_clearance {
                min_clearance = q.z - ground;
                worst_clearance = format!("t={t:.3} {s:?} z={} ground={ground}", q.z);
            }
            if let Some(parent) = s.parent() {
                let len = (q - p.positions_m[parent.index()]).length();
                max_bone = max_bone.max((len - sk.bone_length_m(s)).abs());
            }
        }
        for q in &p.orientations {
            assert!((q.length() - 1.0).abs() < 1e-4);
        }
        if let Some(prev) = &previous {
            for s in 0..p.positions_m.len() {
                let v = (p.positions_m[s] - prev.positions_m[s]).length() / h as f32;
                if v > max_speed_mps {
                    max_speed_mps = v;
                    worst_motion = format!("t={t:.3} {:?}", Segment::ALL[s]);
                }
                let turn = prev.orientations[s].angle_between(p.orientations[s]) / h as f32;
                max_turn_rad_s = max_turn_rad_s.max(turn);
            }
        }
        previous = Some(p);
    }
    Metrics {
        mean_force_bw,
        max_planted_speed_mps: max_speed,
        worst_planted,
        min_clearance_m: min_clearance,
        worst_clearance,
        max_bone_error_m: max_bone,
        max_speed_mps,
        max_turn_rad_s,
        worst_motion,
    }
}

#[test]
fn every_activity_is_physical() {
    let mut failures = Vec::new();
    for (i, activity) in Activity::ALL.into_iter().enumerate() {
        for seed in [100 + i as u64, 200 + i as u64] {
            let take = take(activity, 12.0, seed);
            let m = metrics(&take);
            println!(
                "{:14} mean vGRF {:.4} BW  planted {:.4} m/s ({})  clearance {:+.4} m ({})  bone {:.2e} m  fastest {:.1} m/s {:.1} rad/s",
                activity.name(),
                m.mean_force_bw,
                m.max_planted_speed_mps,
                m.worst_planted,
                m.min_clearance_m,
                m.worst_clearance,
                m.max_bone_error_m,
                m.max_speed_mps,
                m.max_turn_rad_s
            );
            // Tolerances: 2 % of body weight; 1 cm/s; 1 mm below the ground (the
            // files round to micrometres); bone lengths to 10 micrometres.
            if (m.mean_force_bw - 1.0).abs() > 0.02 {
                failures.push(format!("{activity}: mean vGRF {:.4} BW", m.mean_force_bw));
            }
            if m.max_planted_speed_mps > 0.01 {
                failures.push(format!(
                    "{activity}: planted foot at {:.4} m/s ({})",
                    m.max_planted_speed_mps, m.worst_planted
                ));
            }
            if m.min_clearance_m < -0.001 {
                failures.push(format!("{activity}: {}", m.worst_clearance));
            }
            // A hand or foot of a sprinting human moves at up to about 10 m/s and
            // turns at up to about 25 rad/s; a jump between frames is far beyond.
            if m.max_speed_mps > 12.0 || m.max_turn_rad_s > 30.0 {
                failures.push(format!(
                    "{activity}: {:.1} m/s, {:.1} rad/s between frames ({})",
                    m.max_speed_mps, m.max_turn_rad_s, m.worst_motion
                ));
            }
            if m.max_bone_error_m > 1e-5 {
                failures.push(format!(
                    "{activity}: bone length error {} m",
                    m.max_bone_error_m
                ));
            }
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
