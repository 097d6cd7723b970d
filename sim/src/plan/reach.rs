//! The pelvis height within the legs' reach: the keyframes lowered where a
//! supporting foot would be out of reach, and the smoothing that keeps the
//! height below its keys.

use glam::Vec2;
use underfoot_drivers::{Segment, Side};

use super::FOREVER_S;
use super::types::Plan;
use crate::anthropometry::SimSubject;
use crate::curve::Curve;

impl Plan {
    /// Lowers the mean pelvis height by `dz` metres at each `(t, dz)`: where the
    /// integrated body would stretch a supporting leg beyond its reach.
    pub fn lower_pelvis(&mut self, fixes: &[(f64, f64)]) {
        // Lower a whole neighbourhood by the largest need in it: a violation at a
        // touchdown after a flight is fixed by pushing off less before it, and a
        // plateau keeps the flights ballistic with respect to the reference.
        const REACH_S: f64 = 0.5;
        const STEP_S: f64 = 0.05;
        let mut times: Vec<f64> = Vec::new();
        for &(t, _) in fixes {
            let mut k = ((t - REACH_S) / STEP_S).floor() as i64;
            while (k as f64) * STEP_S <= t + REACH_S {
                let x = k as f64 * STEP_S;
                if times.last().is_none_or(|l| x > *l + 1e-9) {
                    times.push(x);
                }
                k += 1;
            }
        }
        times.sort_by(f64::total_cmp);
        times.dedup_by(|a, b| (*a - *b).abs() < 1e-9);
        let lowered: Vec<(f64, f64)> = times
            .iter()
            .map(|&t| {
                let dz = fixes
                    .iter()
                    .filter(|(f, _)| (f - t).abs() <= REACH_S)
                    .map(|f| f.1)
                    .fold(0.0, f64::max)
                    .min(0.03);
                (t, self.pelvis_offset.at(t) - dz)
            })
            .collect();
        let mut keys = std::mem::take(&mut self.pelvis_offset_keys);
        keys.retain(|(t, _)| !lowered.iter().any(|(f, _)| (f - t).abs() < STEP_S / 2.0));
        keys.extend(lowered);
        keys.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.pelvis_offset = smooth_below(&keys);
        self.pelvis_offset_keys = keys;
    }
}

/// The mean pelvis height keyframes, lowered where a foot on the ground would
/// otherwise be out of the leg's reach: at every touchdown and lift-off the hips
/// must be within 97.5 % of the leg's length of each supporting ankle.
pub(super) fn reach_limited(
    plan: &Plan,
    subject: &SimSubject,
    mut keys: Vec<(f64, f64)>,
) -> Vec<(f64, f64)> {
    keys.sort_by(|a, b| a.0.total_cmp(&b.0));
    let nominal = Curve::new(keys.clone());
    let sk = &subject.skeleton;
    let reach = 0.975 * subject.leg_m();
    let mut events: Vec<f64> = plan
        .feet
        .iter()
        .flatten()
        .flat_map(|s| [s.t_on, s.t_off])
        .filter(|t| t.abs() < FOREVER_S / 2.0)
        .collect();
    events.sort_by(f64::total_cmp);
    let mut extra = Vec::new();
    for &t in &events {
        // Just before and just after the event: the supporting feet differ.
        let mut ceiling = f64::INFINITY;
        for probe in [t - 1e-4, t + 1e-4] {
            let osc: f64 = plan.oscillations.iter().map(|o| o.eval(probe).0).sum();
            let pelvis = plan.pelvis_xy(probe);
            let (s, c) = plan.facing_rad.sin_cos();
            for side in Side::BOTH {
                let f = plan.foot(subject, side, probe);
                if !f.on_ground {
                    continue;
                }
                let hip_local = sk.offsets_m[Segment::LeftUpperLeg.index()].y.abs()
                    * if side == Side::Left { 1.0 } else { -1.0 };
                let hip = pelvis + Vec2::new(-s * hip_local, c * hip_local);
                let d = (f.ankle_m.truncate() - hip).length();
                let up = (reach * reach - d * d).max(0.0).sqrt();
                let limit = f64::from(f.ankle_m.z + up) - osc;
                ceiling = ceiling.min(limit);
            }
        }
        if nominal.at(t) > ceiling {
            extra.push((t, ceiling));
        }
    }
    if extra.is_empty() {
        return keys;
    }
    // The lowest limit within 0.6 s holds: a gait's hips stay at one level
    // instead of bobbing from one event to the next.
    let extra: Vec<(f64, f64)> = extra
        .iter()
        .map(|&(t, _)| {
            let low = extra
                .iter()
                .filter(|(u, _)| (u - t).abs() <= 0.6)
                .map(|e| e.1)
                .fold(f64::INFINITY, f64::min);
            (t, low)
        })
        .collect();
    // Nominal keyframes near a limit obey it too, so that the limited stretch is
    // a plateau rather than a dip at every event.
    let limits = extra.clone();
    keys.retain(|(t, _)| !limits.iter().any(|(e, _)| (e - t).abs() < 0.05));
    for (t, z) in keys.iter_mut() {
        let low = limits
            .iter()
            .filter(|(e, _)| (e - *t).abs() <= 0.6)
            .map(|e| e.1)
            .fold(f64::INFINITY, f64::min);
        *z = z.min(low);
    }
    keys.extend(extra);
    keys.sort_by(|a, b| a.0.total_cmp(&b.0));
    keys
}

/// The mean pelvis height through keyframes, eroded then smoothed: never above
/// the keyed curve (so reach limits hold) and with accelerations of a few
/// hundredths of g (the height a person carries changes slowly; the gait's own
/// bounce comes from the oscillations).
pub(super) fn smooth_below(keys: &[(f64, f64)]) -> Curve {
    const DT: f64 = 0.05;
    const ERODE: usize = 10; // 0.5 s either side
    const SIGMA: f64 = 0.15;
    let raw = Curve::new(keys.to_vec());
    let finite: Vec<&(f64, f64)> = keys
        .iter()
        .filter(|k| k.0.abs() < FOREVER_S / 2.0)
        .collect();
    let (Some(first), Some(last)) = (finite.first(), finite.last()) else {
        return raw;
    };
    let t0 = first.0 - 2.0;
    let n = ((last.0 + 2.0 - t0) / DT).ceil() as usize + 1;
    let z: Vec<f64> = (0..n).map(|i| raw.at(t0 + i as f64 * DT)).collect();
    let eroded: Vec<f64> = (0..n)
        .map(|i| {
            let lo = i.saturating_sub(ERODE);
            let hi = (i + ERODE).min(n - 1);
            z[lo..=hi].iter().copied().fold(f64::INFINITY, f64::min)
        })
        .collect();
    let half = (3.0 * SIGMA / DT).floor() as isize;
    let weights: Vec<f64> = (-half..=half)
        .map(|k| (-0.5 * (k as f64 * DT / SIGMA).powi(2)).exp())
        .collect();
    let total: f64 = weights.iter().sum();
    let mut out = Vec::with_capacity(n + 2);
    out.push((-FOREVER_S, raw.at(-FOREVER_S)));
    for i in 0..n {
        let mut acc = 0.0;
        for (w, k) in weights.iter().zip(-half..=half) {
            let j = (i as isize + k).clamp(0, n as isize - 1) as usize;
            acc += w * eroded[j];
        }
        out.push((t0 + i as f64 * DT, acc / total));
    }
    out.push((FOREVER_S, raw.at(FOREVER_S)));
    Curve::new(out)
}

#[cfg(test)]
mod tests {
    use rand::SeedableRng;
    use rand_chacha::ChaCha8Rng;

    use super::*;
    use crate::activity::Activity;
    use crate::plan::PlanBuilder;
    use crate::session::session_subjects;

    #[test]
    fn smoothing_keeps_a_level_and_stays_below_a_dip() {
        let level = smooth_below(&[(0.0, 1.0), (10.0, 1.0)]);
        for t in [-5.0, 0.0, 5.0, 10.0, 50.0] {
            assert!((level.at(t) - 1.0).abs() < 1e-12);
        }
        // A 0.9 s dip of 10 cm: the erosion (0.5 s either side) and the kernel
        // (0.45 s either side) leave it whole in its middle.
        let keys = [
            (0.0, 1.0),
            (5.0, 1.0),
            (5.1, 0.9),
            (6.0, 0.9),
            (6.1, 1.0),
            (12.0, 1.0),
        ];
        let raw = Curve::new(keys.to_vec());
        let smooth = smooth_below(&keys);
        assert!((smooth.at(5.55) - 0.9).abs() < 1e-9);
        // Never above the keyed curve on the smoothing's 50 ms grid.
        for i in 0..=320 {
            let t = -2.0 + 0.05 * f64::from(i);
            assert!(smooth.at(t) <= raw.at(t) + 1e-12, "{t}");
        }
        assert!((smooth.at(20.0) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn lowering_the_pelvis_takes_the_largest_need_up_to_3_cm() {
        let subject = &session_subjects(1, 4)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        let mut b = PlanBuilder::new(subject, 0.0, Vec2::ZERO, 0.0, 0.0);
        // Standing keyframes every second: the lowering reaches the next ones.
        for _ in 0..20 {
            b.stand(1.0, &mut rng);
        }
        let mut plan = b.finish();
        let z = plan.pelvis_z(5.0);
        plan.lower_pelvis(&[(5.0, 0.02), (5.2, 0.01)]);
        assert!((plan.pelvis_z(5.0) - (z - 0.02)).abs() < 1e-9);
        assert!(
            (plan.pelvis_z(15.0) - z).abs() < 1e-12,
            "far away it keeps its height"
        );
        plan.lower_pelvis(&[(12.0, 0.05)]);
        assert!((plan.pelvis_z(12.0) - (z - 0.03)).abs() < 1e-9);
    }

    #[test]
    fn at_every_touchdown_and_lift_off_the_supporting_ankles_are_within_reach() {
        let subject = &session_subjects(1, 4)[0];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let mut b = PlanBuilder::new(subject, 0.0, Vec2::ZERO, 0.0, 0.0);
        b.stand(1.0, &mut rng);
        // Running strides: the nominal height would overreach.
        let gait = Activity::Run.gait().expect("a gait");
        b.locomotion(&gait, 8.0, &mut rng);
        let nominal = b.keys.z.clone();
        let plan = b.finish();
        let keys = reach_limited(&plan, subject, nominal.clone());
        let (limited, nominal) = (Curve::new(keys), {
            let mut n = nominal;
            n.sort_by(|a, b| a.0.total_cmp(&b.0));
            Curve::new(n)
        });
        let reach = f64::from(0.975 * subject.leg_m());
        let hip_y = subject.skeleton.offsets_m[Segment::LeftUpperLeg.index()]
            .y
            .abs();
        let mut lowered = 0;
        for st in plan.feet.iter().flatten() {
            for t in [st.t_on, st.t_off] {
                if t.abs() > FOREVER_S / 2.0 {
                    continue;
                }
                lowered += usize::from(limited.at(t) < nominal.at(t) - 1e-6);
                for probe in [t - 1e-4, t + 1e-4] {
                    let osc: f64 = plan.oscillations.iter().map(|o| o.eval(probe).0).sum();
                    let z = limited.at(probe) + osc;
                    for (side, sign) in [(Side::Left, 1.0f32), (Side::Right, -1.0)] {
                        let f = plan.foot(subject, side, probe);
                        if !f.on_ground {
                            continue;
                        }
                        // Facing +X: the hip is the hip half-width to the side.
                        let hip = plan.pelvis_xy(probe) + Vec2::new(0.0, sign * hip_y);
                        let d = f64::from((f.ankle_m.truncate() - hip).length());
                        let up = z - f64::from(f.ankle_m.z);
                        // The limit is set exactly at the event; 0.1 ms away
                        // the body moves by well under a millimetre.
                        let dist = (d * d + up * up).sqrt();
                        assert!(dist <= reach + 1e-3, "t {probe}: {dist} > {reach}");
                    }
                }
            }
        }
        assert!(lowered > 0, "running strides should need lowering");
    }
}
