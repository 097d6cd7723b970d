//! The published Ψ checkpoint (`../shared/fixtures/underpressure/pretrained.tar`)
//! through the program as a user runs it: `underfoot import-torch`, then the
//! checkpoint loaded and run the way `infer` and `eval` run it. Its vGRFs must
//! equal an independent numpy forward pass of the published network on raw
//! global positions, one pass over the whole sequence
//! (`tests/python/published_forward.py`), within 1e-4 body weights on 1, 13,
//! 240 and 1000 frames; so must the contacts (Γ of those vGRFs) on 99.9 % of
//! labels. 1000 frames are estimated in 240-frame chunks with ±12 frames of
//! context, which must not show.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::f32s;

use underfoot_models::model::load_checkpoint;
use underfoot_models::model::vgrf_contacts;
use underfoot_models::{Backend, ContactParams, InputConvention};
use underfoot_sim::activity::Activity;
use underfoot_sim::session::session_subjects;
use underfoot_sim::take::{Take, TakeConfig};

fn fixture() -> Option<PathBuf> {
    let root = std::env::var("UNDERFOOT_FIXTURES").map_or_else(
        |_| Path::new(env!("CARGO_MANIFEST_DIR")).join("../shared/fixtures"),
        PathBuf::from,
    );
    let path = root.join("underpressure/pretrained.tar");
    if !path.exists() {
        eprintln!("skipped: {} is absent", path.display());
        return None;
    }
    common::python_has("numpy", "numpy").then_some(path)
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
    let Some(tar) = fixture() else { return };
    let dir = tempfile::tempdir().unwrap();
    let ck = dir.path().join("psi.bpk");
    common::underfoot(&[
        "import-torch",
        &tar.display().to_string(),
        "--out",
        &ck.display().to_string(),
    ]);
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
        let o = Command::new("python3")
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
        let est = model.estimate(x, frames, &params, &device);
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
