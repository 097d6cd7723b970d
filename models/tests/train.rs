//! Training on a small simulated dataset: deterministic with a seed, resumable
//! from the last checkpoint, and the thresholds baseline finds thresholds that
//! label the simulator's contacts well.

use std::path::Path;
use std::sync::Mutex;

use underfoot_dataset::build::{BuildOptions, build};
use underfoot_dataset::split::{SplitPlan, split_dataset};
use underfoot_models::data::load;
use underfoot_models::model::{ModelKind, load_checkpoint};
use underfoot_models::train::{TrainConfig, train};
use underfoot_sim::{Activity, SessionConfig};

fn dataset(dir: &Path) {
    let raw = dir.join("raw");
    let cfg = SessionConfig::new(3, vec![Activity::Walk, Activity::Run], 8.0, 21);
    underfoot_sim::session::simulate_session(&cfg, &raw, 0, &mut |_| {}).unwrap();
    let reports = build(
        &raw,
        &dir.join("ds"),
        &BuildOptions::default(),
        &mut |_, _, _| {},
    )
    .unwrap();
    assert_eq!(reports.len(), 6);
    split_dataset(
        &dir.join("ds"),
        &SplitPlan {
            test_subjects: vec!["S3".into()],
            val_fraction: 0.2,
            window: 240,
            seed: 1,
        },
    )
    .unwrap();
}

fn small(steps: usize) -> TrainConfig {
    TrainConfig {
        batch_size: 4,
        learning_rate: 1e-3,
        max_steps: Some(steps),
        validate_every: 3,
        ..TrainConfig::default()
    }
}

/// The backend's random generator is the process's (`train` seeds it), so
/// two trainings at once on the test harness's threads draw from each other's
/// stream: the tests of this file that train run one at a time.
static TRAINING: Mutex<()> = Mutex::new(());

#[test]
fn training_is_deterministic_resumable_and_the_baseline_fits() {
    let _one_at_a_time = TRAINING.lock().unwrap_or_else(|e| e.into_inner());
    let dir = tempfile::tempdir().unwrap();
    dataset(dir.path());
    let ds = dir.path().join("ds");
    let data = || load(&ds, &[underfoot_dataset::Split::Train]).unwrap();
    assert!(data().takes.iter().all(|t| t.subject != "S3"));

    // The same seed twice: the same losses and validation F1s.
    let log =
        |run: &str| std::fs::read_to_string(dir.path().join(run).join("metrics.jsonl")).unwrap();
    let strip = |text: String| -> Vec<(f64, f64)> {
        text.lines()
            .map(|l| {
                let v: serde_json::Value = serde_json::from_str(l).unwrap();
                (
                    v["loss"].as_f64().unwrap(),
                    v["validation_f1"].as_f64().unwrap(),
                )
            })
            .collect()
    };
    for run in ["a", "b"] {
        let s = train(
            ModelKind::Mlp,
            data(),
            &small(6),
            &dir.path().join(run),
            false,
            "test",
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(s.steps, 6);
    }
    assert_eq!(strip(log("a")), strip(log("b")));

    // Resuming run a continues from step 6 to step 9.
    let s = train(
        ModelKind::Mlp,
        data(),
        &small(9),
        &dir.path().join("a"),
        true,
        "test",
        &mut |_| {},
    )
    .unwrap();
    assert_eq!(s.steps, 9);
    let device = underfoot_models::Backend::Flex.device();
    let (last, _) = load_checkpoint(&dir.path().join("a/last.json"), &device).unwrap();
    assert_eq!(last.step, 9);
    assert_eq!(log("a").lines().count(), 3);

    // Ψ (dropout, augmentation, whitening): 4 steps then 3 more after a
    // resume give the weights of 7 uninterrupted steps, bit for bit, and the
    // same log; the random streams are per epoch, batch and step.
    let psi = |run: &str, steps: usize, resume: bool| {
        let cfg = TrainConfig {
            validate_every: 2,
            ..small(steps)
        };
        let s = train(
            ModelKind::Vgrf,
            data(),
            &cfg,
            &dir.path().join(run),
            resume,
            "test",
            &mut |_| {},
        )
        .unwrap();
        assert_eq!(s.steps, steps);
    };
    psi("psi", 4, false);
    psi("psi", 7, true);
    psi("psi-straight", 7, false);
    // The checkpoints' files hold random parameter ids: compare what the
    // networks compute, bit for bit, on real windows.
    let outputs = |run: &str| {
        let (_, model) = load_checkpoint(&dir.path().join(run).join("last.json"), &device).unwrap();
        let d = data();
        let t = &d.takes[0];
        let frames = 240.min(t.frames);
        model
            .estimate(&t.positions, frames, &Default::default(), &device)
            .unwrap()
            .vgrf
            .unwrap()
    };
    let (resumed, straight) = (outputs("psi"), outputs("psi-straight"));
    assert!(
        resumed == straight,
        "a resumed run's network differs from an uninterrupted run's"
    );
    let psi_b = |run: &str, steps: usize| {
        let cfg = TrainConfig {
            validate_every: 2,
            seed: 1,
            ..small(steps)
        };
        train(
            ModelKind::Vgrf,
            data(),
            &cfg,
            &dir.path().join(run),
            false,
            "test",
            &mut |_| {},
        )
        .unwrap();
    };
    // (Another seed gives another network: the comparison can fail.)
    psi_b("psi-other", 7);
    assert!(outputs("psi-other") != straight);
    // (The logged loss is a running average that a resume starts afresh.)
    let f1s = |run: &str| -> Vec<f64> { strip(log(run)).into_iter().map(|x| x.1).collect() };
    assert_eq!(f1s("psi"), f1s("psi-straight"));
    let (meta, model) = load_checkpoint(&dir.path().join("psi"), &device).unwrap();
    assert_eq!(
        (meta.kind, model.kind()),
        (ModelKind::Vgrf, ModelKind::Vgrf)
    );
    // Trained with the published placement: the checkpoint reads raw positions.
    assert_eq!(meta.input, underfoot_models::InputConvention::Raw);
    // Resuming it with the local placement would feed it centred positions.
    let mut local = small(9);
    local.augment.placement = underfoot_models::augment::Placement::Local;
    let e = train(
        ModelKind::Vgrf,
        data(),
        &local,
        &dir.path().join("psi"),
        true,
        "test",
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("trained on raw positions"), "{e}");

    // The thresholds baseline: F1 on the validation windows of the simulator's contacts.
    let s = train(
        ModelKind::Thresholds,
        data(),
        &small(0),
        &dir.path().join("ot"),
        false,
        "test",
        &mut |_| {},
    )
    .unwrap();
    assert!(s.best_f1 > 0.85, "thresholds F1 {}", s.best_f1);
    let (meta, _) = load_checkpoint(&dir.path().join("ot"), &device).unwrap();
    let th = meta.thresholds.unwrap();
    assert!(
        th.height_m > 0.0 && th.height_m < 0.4 && th.displacement_m > 0.0,
        "{th:?}"
    );
}

#[test]
fn a_checkpoint_records_the_dataset_split_subjects_and_run_it_trained_on() {
    let _one_at_a_time = TRAINING.lock().unwrap_or_else(|e| e.into_inner());
    use sha2::{Digest, Sha256};
    let dir = tempfile::tempdir().unwrap();
    dataset(dir.path());
    let ds = dir.path().join("ds");
    let data = load(&ds, &[underfoot_dataset::Split::Train]).unwrap();
    // The thresholds baseline: fitted in a second, its checkpoint written
    // by the same code as the networks'.
    train(
        ModelKind::Thresholds,
        data,
        &small(0),
        &dir.path().join("ot-a"),
        false,
        "test",
        &mut |_| {},
    )
    .unwrap();
    let device = underfoot_models::Backend::Flex.device();
    let (meta, _) = load_checkpoint(&dir.path().join("ot-a"), &device).unwrap();
    let p = meta.provenance.expect("a trained checkpoint's provenance");
    assert_eq!(p.run, "ot-a");
    assert_eq!(p.split, underfoot_dataset::Split::Train);
    // S3 is the test subject: it neither trains nor validates.
    assert_eq!(p.training_subjects, ["S1", "S2"]);
    let splits: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(ds.join("splits.json")).unwrap()).unwrap();
    let mut validation: Vec<&str> = splits["validation"]
        .as_array()
        .unwrap()
        .iter()
        .map(|w| w["subject"].as_str().unwrap())
        .collect();
    validation.sort();
    validation.dedup();
    assert!(!validation.is_empty());
    assert_eq!(p.validation_subjects, validation);
    let d = p.dataset.expect("the dataset it was read from");
    assert_eq!(
        d.path,
        std::fs::canonicalize(&ds).unwrap().display().to_string()
    );
    let sha = |f: &str| format!("{:x}", Sha256::digest(std::fs::read(ds.join(f)).unwrap()));
    assert_eq!(d.takes_sha256, sha("takes.parquet"));
    assert_eq!(d.takes_sha256.len(), 64);
    assert_eq!(
        d.splits_sha256.as_deref(),
        Some(sha("splits.json").as_str())
    );
    let plan = d.split_plan.unwrap();
    assert_eq!(plan.test_subjects, ["S3"]);
    assert_eq!((plan.seed, plan.window), (1, 240));
    // The record is what eval checks: S3 is clean, S1 a leak.
    use underfoot_models::provenance::{LeakCheck, check_leak};
    let (meta, _) = load_checkpoint(&dir.path().join("ot-a/best.json"), &device).unwrap();
    assert_eq!(check_leak(&meta, ["S3"]), LeakCheck::Clean);
    assert_eq!(
        check_leak(&meta, ["S1", "S3"]),
        LeakCheck::Leak {
            run: "ot-a".into(),
            subjects: vec!["S1".into()]
        }
    );

    // A run resumed after a re-split would record only the new split's
    // subjects, and hide that it trained on S2: refused.
    let fresh = || load(&ds, &[underfoot_dataset::Split::Train]).unwrap();
    let mlp = dir.path().join("mlp");
    train(
        ModelKind::Mlp,
        fresh(),
        &small(2),
        &mlp,
        false,
        "test",
        &mut |_| {},
    )
    .unwrap();
    split_dataset(
        &ds,
        &SplitPlan {
            test_subjects: vec!["S2".into()],
            val_fraction: 0.2,
            window: 240,
            seed: 1,
        },
    )
    .unwrap();
    let e = train(
        ModelKind::Mlp,
        fresh(),
        &small(4),
        &mlp,
        true,
        "test",
        &mut |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(
        e.contains("training subjects S1, S2,")
            && e.contains("training subjects S1, S3,")
            && e.contains("resume on the data it started on"),
        "{e}"
    );
}
