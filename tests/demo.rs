//! The demo's chain end to end at a small size: simulate six subjects, build
//! the dataset, split it (three test subjects), train Ψ, the MLP and the
//! thresholds baseline, evaluate on the test subjects, write the report.

use std::process::Command;

use serde_json::Value;

#[test]
fn the_demo_chain_runs_end_to_end() {
    let out = tempfile::tempdir().unwrap();
    let config = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/demo_small.toml");
    let o = Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .args(["demo", "--config", config, "--out"])
        .arg(out.path())
        .env("RAYON_NUM_THREADS", "2")
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success(),
        "{stdout}\n{}",
        String::from_utf8_lossy(&o.stderr)
    );
    let read = |p: &str| -> Value {
        serde_json::from_str(&std::fs::read_to_string(out.path().join(p)).unwrap()).unwrap()
    };
    // The dataset: 6 subjects x 3 activities and the take recorded live, the
    // split chosen, units recorded.
    let info = read("dataset/info.json");
    assert_eq!(info["subjects"], 6);
    assert_eq!(info["takes"], 19);
    assert_eq!(info["failed"], serde_json::json!([]));
    let splits = read("dataset/splits.json");
    assert_eq!(
        splits["test_subjects"],
        serde_json::json!(["S4", "S5", "S6"])
    );
    assert_eq!(
        splits["train_subjects"],
        serde_json::json!(["S1", "S2", "S3"])
    );
    assert!(!splits["validation"].as_array().unwrap().is_empty());
    assert_eq!(
        underfoot_dataset::validate::validate(&out.path().join("dataset")),
        Vec::<String>::new()
    );
    // Trained models with their checkpoints and metrics logs.
    for m in ["vgrf", "thresholds", "mlp"] {
        let best = read(&format!("runs/{m}/best.json"));
        assert_eq!(best["kind"], m);
        assert!(out.path().join(format!("runs/{m}/metrics.jsonl")).exists());
    }
    assert!(out.path().join("runs/vgrf/best.bpk").exists());
    // The report: every model evaluated on the test subjects' frames.
    let report = read("report.json");
    assert_eq!(report["split"], "test");
    let models = report["models"].as_array().unwrap();
    assert_eq!(models.len(), 3);
    let test_frames = splits["test_frames"].as_u64().unwrap();
    for m in models {
        assert_eq!(m["frames"].as_u64().unwrap(), test_frames);
        let f1 = m["f1"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f1), "{}: F1 {f1}", m["model"]);
        assert_eq!(m["f1_by_tolerance"].as_array().unwrap().len(), 6);
        assert_eq!(m["f1_by_noise"].as_array().unwrap().len(), 6);
    }
    let psi = models.iter().find(|m| m["kind"] == "vgrf").unwrap();
    assert!(psi["force_rmse_percent"].as_f64().unwrap().is_finite());
    assert!(psi["cop_median_error_mm"].as_f64().unwrap().is_finite());
    // Tolerance only forgives: F1 never falls as the tolerance grows.
    for m in models {
        let f: Vec<f64> = m["f1_by_tolerance"]
            .as_array()
            .unwrap()
            .iter()
            .map(|p| p[1].as_f64().unwrap())
            .collect();
        assert!(f.windows(2).all(|w| w[1] >= w[0] - 1e-12), "{f:?}");
    }
    // The baseline labels the simulator's contacts well: a real value, not a shape.
    let thresholds = models.iter().find(|m| m["kind"] == "thresholds").unwrap();
    let mlp = models.iter().find(|m| m["kind"] == "mlp").unwrap();
    assert!(
        thresholds["f1"].as_f64().unwrap() > 0.85,
        "{}",
        thresholds["f1"]
    );
    println!(
        "test F1: thresholds {:.3}, MLP {:.3}, Ψ {:.3} (RMSE {:.1} % BW)",
        thresholds["f1"], mlp["f1"], psi["f1"], psi["force_rmse_percent"]
    );
    // The trained Ψ beats the baseline on subjects it never saw, and its
    // vGRFs are within the issue's bound (measured: F1 0.960 against 0.891,
    // RMSE 9.4 % BW, after 300 steps).
    assert!(
        psi["f1"].as_f64().unwrap() > thresholds["f1"].as_f64().unwrap(),
        "Ψ F1 {} does not beat the thresholds' {}",
        psi["f1"],
        thresholds["f1"]
    );
    assert!(
        psi["force_rmse_percent"].as_f64().unwrap() < 15.0,
        "Ψ vGRF RMSE {} % BW",
        psi["force_rmse_percent"]
    );
    // F1 against footskate (demo_small.toml: 2000 blended chunks): every
    // model scored, bins in ascending footskate, the curve drawn.
    let fs = &report["footskate"];
    assert_eq!(fs["chunks"], 2000, "{fs}");
    assert_eq!(fs["chunk_frames"], 80);
    let distinct = fs["distinct_pairs"].as_u64().unwrap();
    assert!((1..=2000).contains(&distinct), "{distinct}");
    let fs_models = fs["models"].as_array().unwrap();
    assert_eq!(fs_models.len(), 3);
    for (m, r) in fs_models.iter().zip(models) {
        assert_eq!(m["model"], r["model"]);
        let f1 = m["f1_overall"].as_f64().unwrap();
        assert!((0.0..=1.0).contains(&f1), "{}: F1 {f1}", m["model"]);
        let bins = m["bins"].as_array().unwrap();
        assert_eq!(bins.len(), 10);
        assert_eq!(
            bins.iter()
                .map(|b| b["chunks"].as_u64().unwrap())
                .sum::<u64>(),
            2000
        );
        for b in bins {
            let f1 = b["f1"].as_f64().unwrap();
            assert!((0.0..=1.0).contains(&f1), "{b}");
            assert!(b["footskate_lo_m_s"].as_f64() <= b["footskate_hi_m_s"].as_f64());
        }
        assert!(
            bins.windows(2)
                .all(|w| w[0]["footskate_hi_m_s"].as_f64().unwrap()
                    <= w[1]["footskate_lo_m_s"].as_f64().unwrap()),
            "{bins:?}"
        );
        assert!(!m["curve"].as_array().unwrap().is_empty());
        println!(
            "F1 by footskate bin, {}: {:?}",
            m["model"],
            bins.iter()
                .map(|b| format!(
                    "{:.3}-{:.3} m/s: {:.3}",
                    b["footskate_lo_m_s"].as_f64().unwrap(),
                    b["footskate_hi_m_s"].as_f64().unwrap(),
                    b["f1"].as_f64().unwrap()
                ))
                .collect::<Vec<_>>()
        );
    }
    assert!(out.path().join("f1_footskate.png").exists());
    let md = std::fs::read_to_string(out.path().join("report.md")).unwrap();
    assert!(md.contains("## Robustness to footskate"), "{md}");
    // The configuration section is the file given with --config, not the
    // embedded defaults.
    let given = std::fs::read_to_string(config).unwrap();
    assert!(
        md.contains(&format!("## Configuration\n\n```toml\n{given}")),
        "the report's configuration is not {config}:\n{md}"
    );
    assert!(md.contains("![f1_footskate.png](f1_footskate.png)"), "{md}");
    assert!(
        // Rows are labelled by run: the demo's runs are named by model.
        md.contains("| OT (thresholds) — run thresholds |")
            && md.contains("| Ours (Ψ) — run vgrf |"),
        "{md}"
    );
    assert!(md.matches("\n| S").count() >= 19, "sync rows: {md}");
    assert!(md.contains("## Sync of every take"));
    // The live take: recorded, exported, built, synced, its counters shown.
    assert!(md.contains("\n| S1 | walk_2 |"), "{md}");
    assert!(md.contains("## The live take"), "{md}");
    assert!(
        md.contains("| suit | mvn |") && md.contains("| insoles | opengo |"),
        "{md}"
    );
    let session = read("sessions/demo/session.json");
    let take = &session["takes"][0];
    assert_eq!(take["name"], "walk_2");
    assert_eq!(take["status"], "complete");
    assert_eq!(take["devices"][0]["lost"], 0);
    assert_eq!(take["devices"][0]["malformed"], 0);
    // The footskate cleanup of a test subject's walk with the demo's Ψ in the
    // loop (measured: wobbled 0.242 -> 0.158 m/s; as recorded 0.023 -> 0.144,
    // the published smoothing's own steps; vGRF MSLE below 1e-3).
    assert!(md.contains("## Footskate cleanup"), "{md}");
    let c = read("cleanup.json");
    assert_eq!(c["subject"], "S4");
    assert_eq!(c["frames"], 500);
    let w = &c["wobbled"];
    let (before, after) = (
        w["footskate_before_m_s"].as_f64().unwrap(),
        w["footskate_after_m_s"].as_f64().unwrap(),
    );
    assert!(
        after < 0.8 * before,
        "wobbled walk: footskate {before} -> {after}"
    );
    // How far joints move depends on the contacts the cleanup is given. With
    // Γ(Ψ)'s, a frame of swing that Ψ calls contact pulls that foot to the
    // floor: with this Ψ (300 steps, the fused layers' training) the largest
    // move is 0.156-0.161 m and the mean 7-11 mm; the Ψ of the generic layers'
    // training moved no joint more than 72 mm. So the bound here is on the
    // mean, and the cleanup's own distortion is checked below with the
    // dataset's contact labels.
    for k in ["as_recorded", "wobbled", "wobbled_ik_only"] {
        let r = &c[k];
        assert_eq!(r["iterations"], 100);
        assert!(r["vgrf_msle"].as_f64().unwrap() < 1e-3, "{k}: {r}");
        assert!(
            r["mean_joint_displacement_m"].as_f64().unwrap() < 0.02,
            "{k}: {r}"
        );
    }
    // The same take cleaned with the dataset's contact labels (measured: no
    // joint moves more than 21 mm, against 161 mm under Γ(Ψ)'s contacts).
    let take = out.path().join("dataset/data/subject=S4/walk_1.parquet");
    let cleaned = out.path().join("walk_1_cleaned.parquet");
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_underfoot"))
        .arg("cleanup")
        .arg(out.path().join("runs/vgrf"))
        .arg(&take)
        .arg("--out")
        .arg(&cleaned)
        // The measure here is the distortion, not the footskate: a clean
        // take may come out with more, which fails without --allow-worse.
        .args(["--contacts-from", "dataset", "--json", "--allow-worse"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{o:?}");
    let labelled: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert!(
        labelled["max_joint_displacement_m"].as_f64().unwrap() < 0.05,
        "with the dataset's contacts: {labelled}"
    );
    assert_eq!(c["wobbled_ik_only"]["loss_last"]["vgrf"], 0.0);
    assert!(stdout.contains("where everything is"), "{stdout}");
    // The demo says each stage as it completes, in the chain's order.
    let mut at = 0;
    for said in [
        "  simulated 6 subjects x 3 activities: ",
        "  recorded  walk_2 of S1 live on loopback (MVN + OpenGo UDP): ",
        "  dataset   ",
        ": 19 takes, ",
        "minutes ",
        "  split     train S1,S2,S3 (",
        "vgrf: 300 steps (",
        "thresholds: ",
        "mlp: ",
        "footskate: 2000 blended chunks from ",
        "  cleanup   S4/walk_1: footskate ",
        "\nwhere everything is:\n",
        "  underfoot train ",
    ] {
        let i = stdout[at..]
            .find(said)
            .unwrap_or_else(|| panic!("{said:?} is not said after byte {at}:\n{stdout}"));
        at += i + said.len();
    }

    // Every JSON file of the demo keeps its numbers as written: none is an
    // f32 widened to f64 digits it never had (1.78 -> 1.7799999713897705).
    // `cleanup.json` holds no written number: its losses and displacements
    // are results of the cleanup's f32 arithmetic, reported in f64.
    let mut widened = Vec::new();
    for path in json_files(out.path())
        .into_iter()
        .filter(|p| !p.ends_with("cleanup.json"))
    {
        let v: Value = serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
        widened_f32(&v, &path.display().to_string(), &mut widened);
    }
    assert!(widened.is_empty(), "{widened:#?}");
}

/// Every `.json` file under `dir`.
fn json_files(dir: &std::path::Path) -> Vec<std::path::PathBuf> {
    let mut out = Vec::new();
    for e in std::fs::read_dir(dir).unwrap().flatten() {
        let p = e.path();
        if p.is_dir() {
            out.extend(json_files(&p));
        } else if p.extension().is_some_and(|x| x == "json") {
            out.push(p);
        }
    }
    out
}

/// The numbers of `v` that are an f32 printed with an f64's digits: equal to
/// their f32 and longer than its shortest decimal. A value computed in f64
/// is an f32 exactly only by a chance of about 2^-29.
fn widened_f32(v: &Value, at: &str, out: &mut Vec<String>) {
    match v {
        Value::Number(n) if n.is_f64() => {
            let x = n.as_f64().unwrap();
            let narrow = x as f32;
            if f64::from(narrow) == x && format!("{narrow}").len() < format!("{x}").len() {
                out.push(format!("{at}: {x} (written {narrow})"));
            }
        }
        Value::Array(items) => {
            for (i, item) in items.iter().enumerate() {
                widened_f32(item, &format!("{at}[{i}]"), out);
            }
        }
        Value::Object(map) => {
            for (k, item) in map {
                widened_f32(item, &format!("{at}.{k}"), out);
            }
        }
        _ => {}
    }
}
