#![allow(clippy::needless_range_loop)] // index loops over parallel arrays read clearer here
use super::*;

/// A tensor's values; in tests a failed read is a failure.
fn values<const D: usize>(t: &Tensor<D>) -> Vec<f32> {
    crate::network::values(t).unwrap()
}
use crate::footskate::{HeightSource, contact_points};
use crate::network::ConvNet;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use underfoot_sim::activity::Activity;
use underfoot_sim::session::session_subjects;
use underfoot_sim::take::{Take, TakeConfig};

fn ad() -> Device {
    crate::Backend::Flex.device().autodiff()
}

fn heights() -> FootHeights {
    FootHeights {
        heel_m: 0.08,
        toe_m: 0.02,
        source: HeightSource::Regression,
    }
}

fn test_skeleton() -> Skeleton {
    let mut offsets_m = [Vec3::ZERO; SEGMENT_COUNT];
    for (i, o) in offsets_m.iter_mut().enumerate() {
        let f = i as f32;
        *o = Vec3::new(0.05 * f.sin(), 0.04 * f.cos(), -0.1 - 0.01 * f);
    }
    offsets_m[0] = Vec3::new(0.0, 0.0, 0.95);
    Skeleton { offsets_m }
}

/// The published `SU2.to_SO3` rotation of `v` by a not necessarily unit
/// quaternion (w, x, y, z), in f64: the reference for the tensor rig.
fn rotate(q: &[f64], v: Vec3) -> [f64; 3] {
    let (w, x, y, z) = (q[0], q[1], q[2], q[3]);
    let (x2, y2, z2) = (2.0 * x, 2.0 * y, 2.0 * z);
    let (wx, xx, wy, xy, yy) = (w * x2, x * x2, w * y2, x * y2, y * y2);
    let (wz, xz, yz, zz) = (w * z2, x * z2, y * z2, z * z2);
    let r = [
        [1.0 - (yy + zz), xy - wz, xz + wy],
        [xy + wz, 1.0 - (xx + zz), yz - wx],
        [xz - wy, yz + wx, 1.0 - (xx + yy)],
    ];
    let v = [f64::from(v.x), f64::from(v.y), f64::from(v.z)];
    std::array::from_fn(|i| (0..3).map(|k| r[i][k] * v[k]).sum())
}

/// Forward kinematics of the extended body in f64, joint by joint down the
/// chains: frames x 27 x 3.
fn fk64(q: &[f64], p: &[f64], offsets: &[Vec3; RIG_JOINTS], frames: usize) -> Vec<f64> {
    let mut out = vec![0.0; frames * RIG_JOINTS * 3];
    for f in 0..frames {
        for j in 0..RIG_JOINTS {
            let at = (f * RIG_JOINTS + j) * 3;
            match rig::rig_parent(j) {
                None => out[at..at + 3].copy_from_slice(&p[f * 3..f * 3 + 3]),
                Some(par) => {
                    let d = rotate(&q[(f * SEGMENT_COUNT + par) * 4..][..4], offsets[j]);
                    for a in 0..3 {
                        out[at + a] = out[(f * RIG_JOINTS + par) * 3 + a] + d[a];
                    }
                }
            }
        }
    }
    out
}

fn random_params(frames: usize, rng: &mut ChaCha8Rng) -> (Vec<f32>, Vec<f32>) {
    let q = (0..frames * SEGMENT_COUNT * 4)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    let p = (0..frames * 3)
        .map(|i| if i % 3 == 2 { 0.9 } else { 0.0 } + rng.random_range(-0.1f32..0.1))
        .collect();
    (q, p)
}

#[test]
fn the_rigs_gradients_match_finite_differences_of_an_independent_fk() {
    // L = Σ c · positions with random c; quaternions far from unit norm so
    // that the formula's non-unit terms are exercised. The reference FK is
    // f64 and joint by joint: central differences with h = 1e-6 are exact to
    // about 1e-9; the tensor gradient is f32, so the bound is 1e-4 of the
    // largest component.
    let device = ad();
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let frames = 4;
    let (q, p) = random_params(frames, &mut rng);
    let sk = test_skeleton();
    let offsets = rig::rig_offsets(&sk, &heights());
    let coef: Vec<f32> = (0..frames * RIG_JOINTS * 3)
        .map(|_| rng.random_range(-1.0f32..1.0))
        .collect();
    let rig = Rig::new(&sk, &heights(), &device);
    let qt = tensor3(q.clone(), [frames, SEGMENT_COUNT, 4], &device).require_grad();
    let pt = tensor2(p.clone(), [frames, 3], &device).require_grad();
    let pos = rig.forward(qt.clone(), pt.clone());
    let q64: Vec<f64> = q.iter().map(|&v| f64::from(v)).collect();
    let p64: Vec<f64> = p.iter().map(|&v| f64::from(v)).collect();
    let want = fk64(&q64, &p64, &offsets, frames);
    for (a, b) in values(&pos).iter().zip(&want) {
        assert!((f64::from(*a) - b).abs() < 2e-5, "{a} vs {b}");
    }
    let loss = (pos * tensor3(coef.clone(), [frames, RIG_JOINTS, 3], &device)).sum();
    let grads = loss.backward();
    let gq = values(&qt.grad(&grads).unwrap());
    let gp = values(&pt.grad(&grads).unwrap());
    let l64 = |q: &[f64], p: &[f64]| -> f64 {
        fk64(q, p, &offsets, frames)
            .iter()
            .zip(&coef)
            .map(|(x, c)| x * f64::from(*c))
            .sum()
    };
    let h = 1e-6;
    let fd = |params: &[f64], i: usize, is_q: bool| {
        let (mut a, mut b) = (params.to_vec(), params.to_vec());
        a[i] += h;
        b[i] -= h;
        if is_q {
            (l64(&a, &p64) - l64(&b, &p64)) / (2.0 * h)
        } else {
            (l64(&q64, &a) - l64(&q64, &b)) / (2.0 * h)
        }
    };
    let scale = gq.iter().chain(&gp).fold(0f32, |m, g| m.max(g.abs()));
    for i in 0..q64.len() {
        let d = fd(&q64, i, true);
        assert!(
            (f64::from(gq[i]) - d).abs() <= 1e-4 * f64::from(scale),
            "dL/dq[{i}]: {} vs {d}",
            gq[i]
        );
    }
    for i in 0..p64.len() {
        let d = fd(&p64, i, false);
        assert!(
            (f64::from(gp[i]) - d).abs() <= 1e-4 * f64::from(scale),
            "dL/dp[{i}]: {} vs {d}",
            gp[i]
        );
    }
}

/// Ψ as the cleanup runs it, freshly initialised.
/// A parameter redrawn from `rng`, uniform within ±`bound`.
fn redraw<const D: usize>(
    p: burn::module::Param<Tensor<D>>,
    bound: f32,
    rng: &mut ChaCha8Rng,
) -> burn::module::Param<Tensor<D>> {
    let n = p.val().shape().num_elements();
    let v = (0..n).map(|_| rng.random_range(-bound..bound)).collect();
    crate::network::replace_values(p, v)
}

/// A fresh Ψ drawn from a seeded stream (burn's default initialisation draws
/// from the device's generator, which every test running beside this one
/// shares), within ±1/√fan-in like burn's default: the same network on every
/// run. A random one made the finite-difference test fail about one run in
/// seven: the vGRF term's components (about 1e-9) are then at the f32 rounding
/// floor of its central differences, not a fault of the gradient.
fn fresh_psi(device: &Device) -> ConvNet {
    let mut net = ConvNet::new(crate::network::VGRF_OUTPUTS, device);
    let mut rng = ChaCha8Rng::seed_from_u64(11);
    for conv in [
        &mut net.conv1,
        &mut net.conv2,
        &mut net.conv3,
        &mut net.conv4,
    ] {
        let [_, inputs, kernel] = conv.weight.dims();
        let bound = 1.0 / ((inputs * kernel) as f32).sqrt();
        conv.weight = redraw(conv.weight.clone(), bound, &mut rng);
        conv.bias = conv.bias.take().map(|b| redraw(b, bound, &mut rng));
    }
    for lin in [&mut net.fc1, &mut net.fc2, &mut net.head] {
        let [inputs, _] = lin.weight.dims();
        let bound = 1.0 / (inputs as f32).sqrt();
        lin.weight = redraw(lin.weight.clone(), bound, &mut rng);
        lin.bias = lin.bias.take().map(|b| redraw(b, bound, &mut rng));
    }
    let (net, _) = psi_network(Trained::Network(
        ModelKind::Vgrf,
        Network::Conv(net),
        InputConvention::Raw,
    ))
    .unwrap();
    net
}

#[test]
fn each_loss_terms_gradient_matches_finite_differences() {
    // Each term alone (the others weighted 0), at parameters moved away from
    // the initial motion so that the MSLE and velocity terms are not at their
    // minimum. Central differences of the f32 loss with h = 1e-3: rounding
    // (about 1e-7 of the loss / 2h) and truncation (h² x third derivative)
    // stay below 3 % of a component plus 1 % of the largest one.
    let device = ad();
    let mut rng = ChaCha8Rng::seed_from_u64(2);
    let frames = 24;
    let (mut q, p0) = random_params(frames, &mut rng);
    smooth::normalise(&mut q);
    let sk = test_skeleton();
    let net = fresh_psi(&device);
    let rig = Rig::new(&sk, &heights(), &device);
    let before = rig_positions(&rig, &q, &p0, frames, &device).unwrap();
    let vgrf0 = vgrf_of(&net, InputConvention::Raw, &before, frames, &device).unwrap();
    let contacts: Vec<[bool; 4]> = (0..frames)
        .map(|t| [t < 15, (5..20).contains(&t), t >= 10, true])
        .collect();
    let t = contact_targets(contact_ranges(&contacts), &points_of(&before, frames), 5);
    // Moved parameters.
    let qm: Vec<f32> = q
        .iter()
        .map(|v| v + rng.random_range(-0.05f32..0.05))
        .collect();
    let pm: Vec<f32> = p0
        .iter()
        .map(|v| v + rng.random_range(-0.02f32..0.02))
        .collect();
    let base = CleanupConfig {
        quaternion_weight: 0.0,
        trajectory_weight: 0.0,
        contact_weight: 0.0,
        vgrf_weight: 0.0,
        ..CleanupConfig::default()
    };
    let terms = [
        (
            "quaternion",
            CleanupConfig {
                quaternion_weight: 1.0,
                ..base.clone()
            },
        ),
        (
            "trajectory",
            CleanupConfig {
                trajectory_weight: 1.0,
                ..base.clone()
            },
        ),
        (
            "contact",
            CleanupConfig {
                contact_weight: 1.0,
                ..base.clone()
            },
        ),
        (
            "vgrf",
            CleanupConfig {
                vgrf_weight: 1.0,
                ..base.clone()
            },
        ),
    ];
    for (name, cfg) in &terms {
        let problem = Problem {
            rig: rig.clone(),
            net: &net,
            input: InputConvention::Raw,
            cfg,
            frames,
            weights: tensor3(t.weights.clone(), [frames, 4, 1], &device),
            targets: tensor3(t.targets.clone(), [frames, 4, 3], &device),
            velocity0: velocity(tensor2(p0.clone(), [frames, 3], &device), frames),
            log_vgrf0: tensor3(vgrf0.clone(), [1, frames, 32], &device).log1p(),
        };
        let eval = |q: &[f32], p: &[f32]| {
            let (l, _) = problem.loss(
                tensor3(q.to_vec(), [frames, SEGMENT_COUNT, 4], &device),
                tensor2(p.to_vec(), [frames, 3], &device),
            );
            scalar(&l)
        };
        let qt = tensor3(qm.clone(), [frames, SEGMENT_COUNT, 4], &device).require_grad();
        let pt = tensor2(pm.clone(), [frames, 3], &device).require_grad();
        let (loss, _) = problem.loss(qt.clone(), pt.clone());
        let grads = loss.backward();
        let gq = qt
            .grad(&grads)
            .map(|g| values(&g))
            .unwrap_or(vec![0.0; qm.len()]);
        let gp = pt
            .grad(&grads)
            .map(|g| values(&g))
            .unwrap_or(vec![0.0; pm.len()]);
        let scale = gq.iter().chain(&gp).fold(0f32, |m, g| m.max(g.abs())) as f64;
        assert!(scale > 0.0, "{name}: no gradient");
        let h = 1e-3f32;
        let mut checked = 0;
        for k in 0..40 {
            let (is_q, i) = if k % 2 == 0 {
                (true, rng.random_range(0..qm.len()))
            } else {
                (false, rng.random_range(0..pm.len()))
            };
            let d = if is_q {
                let (mut a, mut b) = (qm.clone(), qm.clone());
                a[i] += h;
                b[i] -= h;
                (eval(&a, &pm) - eval(&b, &pm)) / f64::from(2.0 * h)
            } else {
                let (mut a, mut b) = (pm.clone(), pm.clone());
                a[i] += h;
                b[i] -= h;
                (eval(&qm, &a) - eval(&qm, &b)) / f64::from(2.0 * h)
            };
            let g = f64::from(if is_q { gq[i] } else { gp[i] });
            assert!(
                (g - d).abs() <= 0.03 * g.abs() + 0.01 * scale,
                "{name}: d/d{}[{i}] autodiff {g} vs finite differences {d} (largest {scale})",
                if is_q { "q" } else { "p" }
            );
            checked += 1;
        }
        assert_eq!(checked, 40);
    }
}

/// A simulated walk at 100 Hz: the clean motion, its skeleton and the
/// simulator's true contacts.
fn walk(seconds: f64) -> (Motion, Vec<[bool; 4]>, FootHeights) {
    let subject = &session_subjects(1, 4)[0];
    let take = Take::new(
        subject,
        "walk",
        &TakeConfig::new(Activity::Walk, seconds + 2.0),
        3,
    );
    let t0 = take.plan.activity_s.0 + 0.5;
    let k0 = (t0 * 100.0).round() as usize;
    let frames = (seconds * 100.0) as usize;
    let truth = take.truth_frames();
    let mut orientations = Vec::new();
    let mut pelvis = Vec::new();
    for k in 0..frames {
        let pose = take.pose((k0 + k) as f64 / 100.0);
        orientations.extend(pose.orientations.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
        pelvis.extend(pose.positions_m[0].to_array());
    }
    let contacts = truth[k0..k0 + frames]
        .iter()
        .map(|t| {
            [
                t.contact[0][0],
                t.contact[0][1],
                t.contact[1][0],
                t.contact[1][1],
            ]
        })
        .collect();
    let sk = subject.skeleton.clone();
    let h =
        FootHeights::from_rest_pose(&sk).expect("the simulator's rest pose stands on the floor");
    (
        Motion {
            frames,
            orientations,
            pelvis_m: pelvis,
            skeleton: sk,
        },
        contacts,
        h,
    )
}

/// The motion's footskate under `contacts`.
fn skate(m: &Motion, contacts: &[[bool; 4]], h: &FootHeights) -> f64 {
    let points = contact_points(&m.positions(), &m.orientations, m.frames, h);
    footskate(&points, contacts, RATE_HZ).overall_m_s.unwrap()
}

/// `clean` with its whole body wobbling horizontally (x: `amp` at `hz`, y:
/// 0.7 `amp` at 1.3 `hz`): every planted foot slides with it.
fn wobble(clean: &Motion, amp: f64, hz: f64) -> Motion {
    let mut m = clean.clone();
    for f in 0..m.frames {
        let t = std::f64::consts::TAU * hz * f as f64 / RATE_HZ;
        m.pelvis_m[f * 3] += (amp * t.sin()) as f32;
        m.pelvis_m[f * 3 + 1] += (0.7 * amp * (1.3 * t).sin()) as f32;
    }
    m
}

#[test]
fn cleaning_a_wobble_halves_the_footskate_and_pins_the_contacts() {
    // Footskate injected as a 1 cm, 4 Hz horizontal wobble of the body (the
    // jitter of tracking noise or of a blend): each planted foot slides about
    // a mean footprint. Cleaned with the published weights and iterations
    // under the true contacts, with a freshly initialised Ψ in the vGRF term
    // (what it says does not matter here; that its gradients flow does).
    //
    // Measured (this simulated walk, 3 s): clean 0.0012 m/s, wobbled 0.229,
    // cleaned 0.086 without the final smoothing and 0.153 with it (the
    // smoothing's own 50 Adam steps at lr 1e-2 move every frame by about a
    // millimetre: on the clean walk they alone raise the footskate from 0.0145
    // to 0.097 m/s). A slow sway (3 cm at 0.77 Hz) is not reduced at all
    // (0.130 -> 0.172): each range's target is its middle frame's position, so
    // the ends of a range that slid far are pulled across in the five frames
    // of the margin.
    let device = ad();
    let (clean, contacts, h) = walk(3.0);
    let skated = wobble(&clean, 0.01, 4.0);
    let net = fresh_psi(&device);
    let before = skate(&skated, &contacts, &h);
    let run = |smoothing: Option<Smoothing>| {
        let cfg = CleanupConfig {
            smoothing,
            ..CleanupConfig::default()
        };
        cleanup(
            &net,
            InputConvention::Raw,
            &skated,
            h,
            Some(&contacts),
            &cfg,
            &device,
        )
        .unwrap()
    };
    let sharp = run(None);
    let r = &sharp.report;
    eprintln!(
        "footskate: clean {:.4}, wobbled {before:.4}, cleaned {:.4} m/s; vGRF MSLE {:.2e}; max displacement {:.4} m, mean {:.4} m; {:.1} s",
        skate(&clean, &contacts, &h),
        r.footskate_after_m_s.unwrap(),
        r.vgrf_msle,
        r.max_joint_displacement_m,
        r.mean_joint_displacement_m,
        r.seconds,
    );
    assert!((r.footskate_before_m_s.unwrap() - before).abs() < 1e-4);
    let after = r.footskate_after_m_s.unwrap();
    assert!(after <= 0.5 * before, "footskate {before} -> {after}");
    // Mid-contact, each point of a range of 10 frames or more is within 1 cm
    // of its target.
    let m = &sharp.motion;
    let points = contact_points(&m.positions(), &m.orientations, m.frames, &h);
    let points0 = contact_points(&skated.positions(), &skated.orientations, skated.frames, &h);
    for rg in contact_ranges(&contacts).iter().filter(|r| r.len() >= 10) {
        let target = points0[rg.middle()][rg.location];
        let d = (points[rg.middle()][rg.location] - Vec3::new(target.x, target.y, 0.0)).length();
        assert!(d < 0.01, "{rg:?}: {d} m from its target");
    }
    // Away from the feet the body keeps its place: the head and the pelvis,
    // whose velocity the trajectory term holds, move 8 mm at most (measured
    // 8.1 and 8.2 mm; the wobble they keep is 10 mm).
    let (p0, p1) = (skated.positions(), m.positions());
    let moved = |s: Segment| {
        (0..m.frames)
            .map(|t| {
                let k = t * 69 + 3 * s.index();
                (Vec3::from_slice(&p1[k..k + 3]) - Vec3::from_slice(&p0[k..k + 3])).length()
            })
            .fold(0f32, f32::max)
    };
    let (head, pelvis) = (moved(Segment::Head), moved(Segment::Pelvis));
    eprintln!("largest displacement: head {head:.4} m, pelvis {pelvis:.4} m");
    assert!(
        head < 0.015 && pelvis < 0.015,
        "head {head} m, pelvis {pelvis} m"
    );
    // Ψ's vGRFs are kept (measured 1e-9) and nothing moves further than the
    // wobble and the feet's 1-2 cm need (measured 2.5 cm).
    assert!(r.vgrf_msle < 1e-6, "MSLE {}", r.vgrf_msle);
    assert!(
        r.max_joint_displacement_m < 0.05,
        "{}",
        r.max_joint_displacement_m
    );
    // With the final smoothing the footskate still falls (measured 0.153).
    let smoothed = run(Some(Smoothing::default()));
    let after_smoothing = smoothed.report.footskate_after_m_s.unwrap();
    assert!(
        after_smoothing < 0.8 * before,
        "{before} -> {after_smoothing}"
    );
}

#[test]
fn contacts_of_the_wrong_length_are_refused() {
    let device = ad();
    let (clean, contacts, h) = walk(0.5);
    let net = fresh_psi(&device);
    let err = cleanup(
        &net,
        InputConvention::Raw,
        &clean,
        h,
        Some(&contacts[..10]),
        &CleanupConfig::default(),
        &device,
    )
    .unwrap_err();
    assert!(
        err.to_string()
            .contains("10 contact frames for a motion of 50 frames"),
        "{err}"
    );
}

/// The published formulas' script and the Python (with numpy) that runs it,
/// or None where the test skips (see `underfoot_external`).
fn numpy() -> Option<(std::path::PathBuf, underfoot_external::Found)> {
    let script = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/python/published_footskate.py");
    let ext = underfoot_external::needs!().python(&["numpy"]).check()?;
    Some((script, ext))
}

#[test]
fn the_cleanup_matches_the_published_formulas_in_numpy() {
    // models/tests/python/published_footskate.py computes, from the published
    // definitions, the extended skeleton's FK (local rotations composed down
    // the chain), the regressed heights, the ranges, targets, weights, the
    // quaternion, trajectory and contact losses at moved parameters, the
    // MSLE and the final smoothing's Gaussian average. Tolerances: positions
    // 2e-5 m and losses 1e-4 relative (our f32 tensors against f64).
    let Some((script, ext)) = numpy() else {
        return;
    };
    let device = ad();
    let (motion, contacts, _) = walk(0.4);
    let frames = motion.frames;
    let sk = &motion.skeleton;
    let rest = sk.forward_kinematics(sk.offsets_m[0], &[Quat::IDENTITY; SEGMENT_COUNT]);
    let heights = FootHeights::regressed_from_skeleton(sk);
    let mut rng = ChaCha8Rng::seed_from_u64(9);
    let moved_q: Vec<f32> = motion
        .orientations
        .iter()
        .map(|v| v + rng.random_range(-0.03f32..0.03))
        .collect();
    let moved_p: Vec<f32> = motion
        .pelvis_m
        .iter()
        .map(|v| v + rng.random_range(-0.01f32..0.01))
        .collect();
    let vgrf_a: Vec<f32> = (0..64).map(|_| rng.random_range(0.0f32..0.3)).collect();
    let vgrf_b: Vec<f32> = (0..64).map(|_| rng.random_range(0.0f32..0.3)).collect();
    let series: Vec<f32> = (0..40)
        .map(|k| ((k as f32) * 0.4).sin() + if k > 20 { 1.0 } else { 0.0 })
        .collect();
    let nest = |v: &[f32], w: usize| -> Vec<Vec<f32>> { v.chunks(w).map(|c| c.to_vec()).collect() };
    let per_frame =
        |v: &[f32]| -> Vec<Vec<Vec<f32>>> { v.chunks(92).map(|f| nest(f, 4)).collect() };
    let root = rest[0];
    let traj = |p: &[f32]| -> Vec<Vec<f32>> {
        p.chunks(3)
            .map(|c| vec![c[0] - root.x, c[1] - root.y, c[2] - root.z])
            .collect()
    };
    let input = serde_json::json!({
        "angles": per_frame(&motion.orientations),
        "skeleton": rest.iter().map(|v| v.to_array().to_vec()).collect::<Vec<_>>(),
        "trajectory": traj(&motion.pelvis_m),
        "contacts": contacts,
        "margin": 5,
        "moved_angles": per_frame(&moved_q),
        "moved_trajectory": traj(&moved_p),
        "vgrf_a": vgrf_a,
        "vgrf_b": vgrf_b,
        "series": series,
    });
    let dir = tempfile::tempdir().unwrap();
    let (inp, outp) = (dir.path().join("in.json"), dir.path().join("out.json"));
    std::fs::write(&inp, input.to_string()).unwrap();
    let o = ext
        .python()
        .arg(&script)
        .arg(&inp)
        .arg(&outp)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let want: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&outp).unwrap()).unwrap();
    let f = |v: &serde_json::Value| v.as_f64().unwrap();
    assert!((f64::from(heights.heel_m) - f(&want["foot_heights"]["heel_m"])).abs() < 1e-7);
    assert!((f64::from(heights.toe_m) - f(&want["foot_heights"]["toe_m"])).abs() < 1e-7);
    // Positions of the extended body.
    let rig = Rig::new(sk, &heights, &device);
    let ours = rig_positions(
        &rig,
        &motion.orientations,
        &motion.pelvis_m,
        frames,
        &device,
    )
    .unwrap();
    let theirs: Vec<f64> = want["positions"]
        .as_array()
        .unwrap()
        .iter()
        .map(f)
        .collect();
    assert_eq!(ours.len(), theirs.len());
    for (k, (a, b)) in ours.iter().zip(&theirs).enumerate() {
        assert!((f64::from(*a) - b).abs() < 2e-5, "position {k}: {a} vs {b}");
    }
    // Ranges, targets and weights.
    let t = contact_targets(contact_ranges(&contacts), &points_of(&ours, frames), 5);
    let ranges: Vec<[usize; 3]> = t
        .ranges
        .iter()
        .map(|r| [r.location, r.start, r.stop])
        .collect();
    let want_ranges: Vec<[usize; 3]> = serde_json::from_value(want["ranges"].clone()).unwrap();
    assert_eq!(ranges, want_ranges);
    for (r, target) in t.ranges.iter().zip(want["targets"].as_array().unwrap()) {
        let m = r.middle();
        for a in 0..3 {
            let ours = f64::from(t.targets[(m * 4 + r.location) * 3 + a]);
            assert!((ours - f(&target[a])).abs() < 2e-5, "{r:?} axis {a}");
        }
    }
    for (len, w) in want["weights"].as_object().unwrap() {
        let theirs: Vec<f64> = w.as_array().unwrap().iter().map(f).collect();
        assert_eq!(
            ranges::range_weights(len.parse().unwrap(), 5),
            theirs,
            "length {len}"
        );
    }
    // The three motion losses at the moved parameters.
    let net = fresh_psi(&device);
    let cfg = CleanupConfig::default();
    let problem = Problem {
        rig,
        net: &net,
        input: InputConvention::Raw,
        cfg: &cfg,
        frames,
        weights: tensor3(t.weights.clone(), [frames, 4, 1], &device),
        targets: tensor3(t.targets.clone(), [frames, 4, 3], &device),
        velocity0: velocity(
            tensor2(motion.pelvis_m.clone(), [frames, 3], &device),
            frames,
        ),
        log_vgrf0: tensor3(vec![0.0; frames * 32], [1, frames, 32], &device),
    };
    let (_, terms) = problem.loss(
        tensor3(moved_q, [frames, SEGMENT_COUNT, 4], &device),
        tensor2(moved_p, [frames, 3], &device),
    );
    for (name, ours) in [
        ("quaternion", terms.quaternion),
        ("trajectory", terms.trajectory),
        ("contact", terms.contact),
    ] {
        let theirs = f(&want["losses"][name]);
        assert!(
            (ours - theirs).abs() <= 1e-4 * theirs.abs(),
            "{name}: {ours} vs {theirs}"
        );
    }
    // MSLE as the vGRF term computes it, and the smoothing's average.
    let a = tensor3(vgrf_a, [1, 2, 32], &device);
    let b = tensor3(vgrf_b, [1, 2, 32], &device);
    let msle = scalar(&(a.log1p() - b.log1p()).square().mean());
    assert!(
        (msle - f(&want["msle"])).abs() <= 1e-5 * f(&want["msle"]),
        "{msle}"
    );
    let avg = smooth::moving_average(&series, 1, &smooth::gaussian_kernel(15, 3.0));
    for (k, (a, b)) in avg.iter().zip(want["gma"].as_array().unwrap()).enumerate() {
        assert!((f64::from(*a) - f(b)).abs() < 1e-6, "gma {k}: {a} vs {b}");
    }
}

#[test]
fn psi_in_the_loop_is_the_estimate_for_both_input_conventions() {
    // 600 frames: three chunks for a centred network, whose centring must be
    // the estimate's (per chunk with its context), and one pass for a raw one.
    let device = crate::Backend::Flex.device();
    let (motion, _, _) = walk(6.0);
    let positions = motion.positions();
    let frames = motion.frames;
    let net = ConvNet::new(crate::network::VGRF_OUTPUTS, &device);
    for input in [InputConvention::Raw, InputConvention::Centred] {
        let trained = Trained::Network(ModelKind::Vgrf, Network::Conv(net.clone()), input);
        let want = trained
            .estimate(&positions, frames, &ContactParams::default(), &device)
            .unwrap()
            .vgrf
            .unwrap();
        let got = values(&psi_vgrf(
            &net,
            tensor3(positions.clone(), [1, frames, 69], &device),
            input,
        ));
        let worst = got
            .iter()
            .zip(&want)
            .fold(0f32, |m, (a, b)| m.max((a - b).abs()));
        assert!(worst < 2e-5, "{input:?}: {worst} BW");
    }
}

#[test]
fn the_report_of_nothing_done_measures_nothing_and_keeps_the_heights_it_is_given() {
    let h = FootHeights::regressed(0.2);
    let r = CleanupReport::nothing_done(h);
    assert_eq!(r.heights, h);
    let never_in_contact = Footskate {
        per_location_m_s: [None; 4],
        overall_m_s: None,
        steps: [0; 4],
    };
    assert_eq!(r.footskate_before, never_in_contact);
    assert_eq!(r.footskate_after, never_in_contact);
    assert_eq!(
        (r.footskate_before_m_s, r.footskate_after_m_s),
        (None, None)
    );
    assert!(!r.worse);
    assert_eq!(
        (r.iterations, r.contact_frames, r.contact_ranges),
        (0, 0, 0)
    );
    assert_eq!(
        (
            r.vgrf_msle,
            r.max_joint_displacement_m,
            r.mean_joint_displacement_m,
            r.seconds
        ),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!((r.loss_first.total, r.loss_last.total), (0.0, 0.0));
    // The heights serialise as given, their source with them.
    assert_eq!(
        serde_json::to_value(&r).unwrap()["heights"]["source"],
        "regression"
    );
}
