//! The published Ψ checkpoint (`../shared/fixtures/underpressure/pretrained.tar`)
//! through the program as a user runs it: `underfoot import-torch`, then the
//! checkpoint loaded and run the way `infer` and `eval` run it. Its vGRFs must
//! equal an independent numpy forward pass of the published network on raw
//! global positions, one pass over the whole sequence
//! (`tests/python/published_forward.py`), within 1e-4 body weights on 1, 13,
//! 240 and 1000 frames; so must the contacts (Γ of those vGRFs) on 99.9 % of
//! labels. 1000 frames are estimated in 240-frame chunks with ±12 frames of
//! context, which must not show.

use crate::common;

use std::path::{Path, PathBuf};

use common::f32s;

use underfoot_models::model::load_checkpoint;
use underfoot_models::model::vgrf_contacts;
use underfoot_models::{Backend, ContactParams, InputConvention};
use underfoot_sim::activity::Activity;
use underfoot_sim::session::session_subjects;
use underfoot_sim::take::{Take, TakeConfig};

/// Where the fixtures keep the published checkpoint.
const TAR: &str = "underpressure/pretrained.tar";

/// `underfoot import-torch TAR --out DIR/psi.bpk`, as a user runs it.
fn import(tar: &Path, dir: &Path) -> PathBuf {
    let ck = dir.join("psi.bpk");
    common::underfoot(&[
        "import-torch",
        &tar.display().to_string(),
        "--out",
        &ck.display().to_string(),
    ]);
    ck
}

/// Raw global positions at 100 Hz of a simulated run (fast motion, far from
/// the origin: a centring would show), frames x 69.
fn positions(frames: usize) -> Vec<f32> {
    let subject = &session_subjects(2, 9)[1];
    let take = Take::new(subject, "run", &TakeConfig::new(Activity::Run, 12.0), 4);
    let t0 = take.plan.activity_s.0;
    (0..frames)
        .flat_map(|k| {
            let pose = take.pose(t0 + k as f64 / 100.0);
            pose.positions_m
                .map(|p| [p.x + 3.5, p.y - 7.25, p.z])
                .into_iter()
                .flatten()
                .collect::<Vec<f32>>()
        })
        .collect()
}

#[test]
fn imported_checkpoint_equals_the_published_network_on_raw_positions() {
    let Some(ext) = underfoot_external::needs!()
        .fixture(TAR)
        .python(&["numpy"])
        .check()
    else {
        return;
    };
    let tar = ext.fixture(TAR);
    let dir = tempfile::tempdir().unwrap();
    let ck = import(&tar, dir.path());
    let device = Backend::Flex.device();
    let (meta, model) = load_checkpoint(&ck, &device).unwrap();
    assert_eq!(meta.input, InputConvention::Raw);
    let all = positions(1000);
    let script = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/python/published_forward.py"
    );
    let params = ContactParams::default();
    for frames in [1, 13, 240, 1000] {
        let x = &all[..frames * 69];
        let (inp, out) = (dir.path().join("in.f32"), dir.path().join("out.f32"));
        let bytes: Vec<u8> = x.iter().flat_map(|v| v.to_le_bytes()).collect();
        std::fs::write(&inp, bytes).unwrap();
        let o = ext
            .python()
            .arg(script)
            .arg(&tar)
            .arg(&inp)
            .arg(frames.to_string())
            .arg(&out)
            .output()
            .unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let reference = f32s(&out);
        assert_eq!(reference.len(), frames * 32);
        let est = model.estimate(x, frames, &params, &device).unwrap();
        let ours = est.vgrf.expect("Ψ estimates vGRFs");
        let worst = ours
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0f32, f32::max);
        assert!(
            worst <= 1e-4,
            "{frames} frames: max |ours - numpy| = {worst} BW"
        );
        let theirs = vgrf_contacts(&reference, frames, &params);
        let same = est
            .contact
            .iter()
            .zip(&theirs)
            .map(|(a, b)| a.iter().zip(b).filter(|(x, y)| x == y).count())
            .sum::<usize>();
        let share = same as f64 / (4 * frames) as f64;
        assert!(share >= 0.999, "{frames} frames: contacts agree on {share}");
        eprintln!("{frames} frames: max |Δ vGRF| {worst:.2e} BW, contacts agree on {share}");
    }
}

/// A clean simulated walk (planted feet still to 1 mm/s) as the cleanup's
/// motion, with its true contacts.
fn clean_walk(
    frames: usize,
) -> (
    underfoot_models::cleanup::Motion,
    underfoot_models::footskate::FootHeights,
) {
    let subject = &session_subjects(2, 9)[0];
    let take = Take::new(subject, "walk", &TakeConfig::new(Activity::Walk, 8.0), 5);
    let t0 = take.plan.activity_s.0 + 0.5;
    let (mut orientations, mut pelvis) = (Vec::new(), Vec::new());
    for k in 0..frames {
        let pose = take.pose(t0 + k as f64 / 100.0);
        orientations.extend(pose.orientations.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
        // Far from the origin, as a capture hall puts it: raw inputs must not care.
        let p = pose.positions_m[0];
        pelvis.extend([p.x + 3.5, p.y - 7.25, p.z]);
    }
    let sk = subject.skeleton.clone();
    let h = underfoot_models::footskate::FootHeights::from_rest_pose(&sk).unwrap();
    (
        underfoot_models::cleanup::Motion {
            frames,
            orientations,
            pelvis_m: pelvis,
            skeleton: sk,
        },
        h,
    )
}

#[test]
fn the_published_checkpoint_leaves_a_clean_walk_nearly_unchanged() {
    // The published Ψ in the loop, its contacts from Γ, the published weights
    // and smoothing, on a clean 4 s walk. Measured: joints moved 4.3 mm on
    // average and 31.8 mm at most, vGRF MSLE 2.9e-5. Ψ calls some swing
    // frames contact on our simulated walk (footskate 0.11 m/s under its
    // contacts, 0.001 under the truth), and under those the cleanup raises the
    // footskate (0.26 m/s): pinning a swinging foot to one place and the final
    // smoothing's own steps both move feet.
    let Some(ext) = underfoot_external::needs!().fixture(TAR).check() else {
        return;
    };
    let tar = ext.fixture(TAR);
    let dir = tempfile::tempdir().unwrap();
    let ck = import(&tar, dir.path());
    let device = Backend::Flex.device().autodiff();
    let (_, model) = load_checkpoint(&ck, &device).unwrap();
    let (net, input) = underfoot_models::cleanup::psi_network(model).unwrap();
    let (motion, heights) = clean_walk(400);
    let out = underfoot_models::cleanup::cleanup(
        &net,
        input,
        &motion,
        heights,
        None,
        &underfoot_models::cleanup::CleanupConfig::default(),
        &device,
    )
    .unwrap();
    let r = &out.report;
    eprintln!(
        "published Ψ on a clean walk: {} contact frames, footskate {:?} -> {:?} m/s, vGRF MSLE {:.2e}, joints moved {:.1} mm at most, {:.1} mm on average",
        r.contact_frames,
        r.footskate_before_m_s,
        r.footskate_after_m_s,
        r.vgrf_msle,
        1000.0 * r.max_joint_displacement_m,
        1000.0 * r.mean_joint_displacement_m
    );
    assert!(
        r.contact_frames > 300,
        "Ψ sees contact in {} of 400 frames",
        r.contact_frames
    );
    assert!(
        r.mean_joint_displacement_m < 0.01,
        "{}",
        r.mean_joint_displacement_m
    );
    assert!(
        r.max_joint_displacement_m < 0.04,
        "{}",
        r.max_joint_displacement_m
    );
    assert!(r.vgrf_msle < 1e-3, "{}", r.vgrf_msle);
}
