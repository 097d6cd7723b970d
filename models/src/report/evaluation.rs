//! `eval`'s whole run as a library call: checkpoints loaded and checked
//! against the split (a leak refused before minutes of evaluation), each
//! evaluated, footskate robustness when asked, and `report.json`,
//! `report.md` and (with the `plots` feature) the PNG plots written.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use burn::tensor::Device;
use underfoot_dataset::{ContactParams, Split};

use super::{as_written, report_json, report_markdown};
use crate::backend::Backend;
use crate::data::Data;
use crate::error::{ModelError, io_error};
use crate::eval::{ModelReport, evaluate};
use crate::model::{CheckpointMeta, Trained, load_checkpoint};
use crate::provenance::{DatasetOrigin, LeakCheck, check_leak, leak_error, row_label, run_name};
use crate::robustness::{FootskateConfig, FootskateRobustness, evaluate_footskate};

/// The seed of each model's noise curve (F1 against position noise).
const NOISE_SEED: u64 = 7;

/// What to evaluate, on what.
#[derive(Clone, Debug)]
pub struct EvalRequest {
    /// Checkpoints (`NAME.json`/`NAME.bpk`) or run folders (their best).
    pub checkpoints: Vec<PathBuf>,
    pub dataset: PathBuf,
    pub split: Split,
    pub backend: Backend,
    /// Also F1 against footskate on blended chunks of the split.
    pub footskate: Option<FootskateConfig>,
    /// Evaluate a checkpoint even on subjects it trained or validated on
    /// (its row is marked); otherwise it is refused with [`ModelError::Leak`].
    pub allow_leak: bool,
}

/// What a user should know about a checkpoint before reading its row.
#[derive(Debug)]
pub enum EvalNote {
    /// It does not record what it trained on: evaluated unchecked.
    Unrecorded {
        checkpoint: PathBuf,
        imported: bool,
        split: Split,
    },
    /// It trained or validated on subjects of the split, evaluated as told.
    LeakAllowed(ModelError),
    /// It trained on another dataset (other `takes.parquet` hashes).
    OtherDataset {
        checkpoint: PathBuf,
        trained_on: String,
        trained_hash: String,
        evaluated_hash: String,
    },
}

impl std::fmt::Display for EvalNote {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            EvalNote::Unrecorded {
                checkpoint,
                imported,
                split,
            } => {
                // The published Ψ trained on the public dataset's subjects,
                // which a split of that dataset may hold.
                let why = if *imported {
                    "imported with import-torch: the published Ψ trained on the public dataset's own subjects"
                } else {
                    "written before checkpoints recorded it"
                };
                write!(
                    f,
                    "{} does not record what it was trained on ({why}): evaluated without checking that split {split} holds none of its training subjects",
                    checkpoint.display()
                )
            }
            EvalNote::LeakAllowed(e) => {
                write!(f, "{e}; evaluated anyway, the report marks the row")
            }
            EvalNote::OtherDataset {
                checkpoint,
                trained_on,
                trained_hash,
                evaluated_hash,
            } => write!(
                f,
                "{} was trained on {trained_on} (takes.parquet {trained_hash}), not on this dataset (takes.parquet {evaluated_hash}): subjects are compared by id",
                checkpoint.display()
            ),
        }
    }
}

/// What an evaluation measured and wrote.
#[derive(Debug)]
pub struct Evaluation {
    pub models: Vec<ModelReport>,
    pub footskate: Option<FootskateRobustness>,
    /// Seconds the footskate robustness took.
    pub footskate_seconds: Option<f64>,
    /// The evaluated dataset's folder and hashes.
    pub dataset: Option<DatasetOrigin>,
    pub notes: Vec<EvalNote>,
    /// The plots' file names in the output folder, or why none were drawn
    /// (a missing font, or a build without the `plots` feature): the
    /// report says which.
    pub plots: Result<Vec<String>, String>,
}

/// A checkpoint loaded for evaluation, with its row's label.
struct Loaded {
    path: PathBuf,
    meta: CheckpointMeta,
    trained: Trained,
    run: String,
    label: String,
    leaked: Vec<String>,
}

/// The split and the checkpoints loaded and checked: nothing evaluated yet.
pub struct CheckedEvaluation {
    request: EvalRequest,
    data: Data,
    device: Device,
    loaded: Vec<Loaded>,
    /// What to tell the user before the evaluation's minutes.
    pub notes: Vec<EvalNote>,
}

/// The whole report in one call: [`check`] then [`CheckedEvaluation::write_into`].
pub fn evaluate_report(request: EvalRequest, out: &Path) -> Result<Evaluation, ModelError> {
    check(request)?.write_into(out)
}

/// Loads the split and every checkpoint and checks each against the split.
/// A checkpoint whose training or validation subjects are in the split is
/// refused ([`ModelError::Leak`]) unless `allow_leak`; one that does not say
/// what it trained on gets a note. Rows are labelled by model and run, and
/// by path where two runs share a name.
pub fn check(request: EvalRequest) -> Result<CheckedEvaluation, ModelError> {
    let data = crate::data::load(&request.dataset, &[request.split])?;
    let device = request.backend.device();
    let subjects: BTreeSet<&str> = data.takes.iter().map(|t| t.subject.as_str()).collect();
    let mut loaded = Vec::new();
    let mut notes = Vec::new();
    for path in &request.checkpoints {
        let (meta, trained) = load_checkpoint(path, &device)?;
        let run = run_name(&meta, path);
        let leaked = match check_leak(&meta, subjects.iter().copied()) {
            LeakCheck::Clean => Vec::new(),
            LeakCheck::Unknown => {
                notes.push(EvalNote::Unrecorded {
                    checkpoint: path.clone(),
                    imported: meta.source.starts_with("imported from PyTorch"),
                    split: request.split,
                });
                Vec::new()
            }
            LeakCheck::Leak { run, subjects } => {
                let e = leak_error(
                    path,
                    &run,
                    request.split,
                    &request.dataset,
                    subjects.clone(),
                );
                if !request.allow_leak {
                    return Err(e);
                }
                notes.push(EvalNote::LeakAllowed(e));
                subjects
            }
        };
        if let (Some(p), Some(here)) = (
            meta.provenance.as_ref().and_then(|p| p.dataset.as_ref()),
            data.origin.as_ref(),
        ) && p.takes_sha256 != here.takes_sha256
        {
            notes.push(EvalNote::OtherDataset {
                checkpoint: path.clone(),
                trained_on: p.path.clone(),
                trained_hash: p.short_hash().to_string(),
                evaluated_hash: here.short_hash().to_string(),
            });
        }
        let label = row_label(meta.kind, &run);
        loaded.push(Loaded {
            path: path.clone(),
            meta,
            trained,
            run,
            label,
            leaked,
        });
    }
    // Two checkpoints of runs that share a name (run folders `a/psi` and
    // `b/psi`): their paths tell the rows apart.
    let labels: Vec<String> = loaded.iter().map(|l| l.label.clone()).collect();
    for l in &mut loaded {
        if labels.iter().filter(|x| **x == l.label).count() > 1 {
            l.label = format!("{} — {}", l.meta.kind.paper_name(), l.path.display());
        }
    }
    Ok(CheckedEvaluation {
        request,
        data,
        device,
        loaded,
        notes,
    })
}

impl CheckedEvaluation {
    /// Evaluates every checkpoint (and the footskate robustness when asked)
    /// and writes `report.json`, `report.md` and the plots into `out`.
    pub fn write_into(self, out: &Path) -> Result<Evaluation, ModelError> {
        let params = ContactParams::default();
        let mut models = Vec::new();
        let mut trained = Vec::new();
        for l in self.loaded {
            let mut r = evaluate(
                &l.label,
                &l.trained,
                &self.data,
                &params,
                &self.device,
                NOISE_SEED,
            )?;
            r.run = Some(l.run);
            r.checkpoint = Some(l.path.display().to_string());
            r.provenance = l.meta.provenance;
            r.leaked_subjects = l.leaked;
            models.push(r);
            trained.push((l.label, l.trained));
        }
        let (footskate, footskate_seconds) = match self.request.footskate {
            Some(config) => {
                let start = std::time::Instant::now();
                let takes: Vec<_> = self.data.takes.iter().collect();
                let named: Vec<(&str, &Trained)> =
                    trained.iter().map(|(n, t)| (n.as_str(), t)).collect();
                let r = evaluate_footskate(&named, &takes, &params, &self.device, &config)?;
                if r.chunks == 0 {
                    return Err(ModelError::File {
                        path: self.request.dataset.display().to_string(),
                        what: format!(
                            "footskate robustness: no two chunks of split {} (from different takes) share a foot's contact pattern",
                            self.request.split
                        ),
                    });
                }
                (Some(r), Some(start.elapsed().as_secs_f64()))
            }
            None => (None, None),
        };
        std::fs::create_dir_all(out).map_err(io_error(out))?;
        let evaluation = Evaluation {
            plots: draw_plots(out, &models, footskate.as_ref()),
            models,
            footskate,
            footskate_seconds,
            dataset: self.data.origin.clone(),
            notes: self.notes,
        };
        write_report(out, &self.request, &evaluation)?;
        Ok(evaluation)
    }
}

#[cfg(feature = "plots")]
fn draw_plots(
    out: &Path,
    models: &[ModelReport],
    footskate: Option<&FootskateRobustness>,
) -> Result<Vec<String>, String> {
    super::plots::draw_all(out, models, footskate).map_err(|e| e.to_string())
}

#[cfg(not(feature = "plots"))]
fn draw_plots(
    _out: &Path,
    _models: &[ModelReport],
    _footskate: Option<&FootskateRobustness>,
) -> Result<Vec<String>, String> {
    Err("built without the `plots` feature of underfoot-models".into())
}

fn write_report(
    out: &Path,
    request: &EvalRequest,
    evaluation: &Evaluation,
) -> Result<(), ModelError> {
    let name = request.dataset.display().to_string();
    let (reports, footskate) = (&evaluation.models, evaluation.footskate.as_ref());
    let json_error = |e: serde_json::Error| ModelError::File {
        path: out.join("report.json").display().to_string(),
        what: e.to_string(),
    };
    let mut json = report_json(&name, request.split, reports, footskate).map_err(json_error)?;
    // The evaluated dataset's hashes, to compare with each row's provenance.
    json["dataset_origin"] = as_written(&evaluation.dataset).map_err(json_error)?;
    let text = serde_json::to_string_pretty(&json).map_err(json_error)? + "\n";
    let path = out.join("report.json");
    std::fs::write(&path, text).map_err(io_error(&path))?;
    let mut md = report_markdown(&name, request.split, reports, footskate);
    md.push_str("\n## Plots\n\n");
    match &evaluation.plots {
        Ok(files) => {
            for f in files {
                let _ = writeln!(md, "![{f}]({f})");
            }
        }
        Err(e) => {
            let _ = writeln!(md, "Plots not drawn: {e}");
        }
    }
    let path = out.join("report.md");
    std::fs::write(&path, md).map_err(io_error(&path))
}

#[cfg(test)]
mod tests {
    use underfoot_dataset::build::{BuildOptions, build};
    use underfoot_dataset::split::{SplitPlan, split_dataset};
    use underfoot_sim::{Activity, SessionConfig};

    use super::*;
    use crate::model::ModelKind;
    use crate::train::{TrainConfig, train};

    /// Three simulated walkers, S3 the test subject, and the thresholds
    /// baseline fitted on the others (a second; its checkpoint is written by
    /// the networks' code): `ds` and `ot-a` under `dir`.
    fn trained(dir: &Path) {
        let raw = dir.join("raw");
        let cfg = SessionConfig::new(3, vec![Activity::Walk], 8.0, 21);
        underfoot_sim::session::simulate_session(&cfg, &raw, 0, &mut |_| {}).unwrap();
        let ds = dir.join("ds");
        build(&raw, &ds, &BuildOptions::default(), &mut |_, _, _| {}).unwrap();
        let plan = SplitPlan {
            test_subjects: vec!["S3".into()],
            val_fraction: 0.2,
            window: 240,
            seed: 1,
        };
        split_dataset(&ds, &plan).unwrap();
        let data = crate::data::load(&ds, &[Split::Train]).unwrap();
        let cfg = TrainConfig {
            max_steps: Some(0),
            ..TrainConfig::default()
        };
        let run = dir.join("ot-a");
        train(
            ModelKind::Thresholds,
            data,
            &cfg,
            &run,
            false,
            "test",
            &mut |_| {},
        )
        .unwrap();
    }

    fn request(dir: &Path, checkpoints: &[&str], split: Split, allow_leak: bool) -> EvalRequest {
        EvalRequest {
            checkpoints: checkpoints.iter().map(|c| dir.join(c)).collect(),
            dataset: dir.join("ds"),
            split,
            backend: Backend::Flex,
            footskate: None,
            allow_leak,
        }
    }

    fn json(path: &Path) -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap()
    }

    #[test]
    fn the_whole_report_comes_from_one_call_and_a_leak_is_refused_first() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        trained(d);

        // On its own training split: refused before any evaluation, naming
        // the subjects, and nothing written.
        let leak = evaluate_report(request(d, &["ot-a"], Split::Train, false), &d.join("leak"));
        match leak {
            Err(ModelError::Leak {
                run,
                subjects,
                split,
                ..
            }) => {
                assert_eq!((run.as_str(), split.as_str()), ("ot-a", "train"));
                assert_eq!(subjects, ["S1", "S2"]);
            }
            other => panic!("a leak was not refused: {other:?}"),
        }
        assert!(!d.join("leak").exists());
        // Told to: evaluated with a note, the row marked.
        let e =
            evaluate_report(request(d, &["ot-a"], Split::Train, true), &d.join("leak")).unwrap();
        assert_eq!(e.notes.len(), 1);
        assert!(matches!(
            e.notes[0],
            EvalNote::LeakAllowed(ModelError::Leak { .. })
        ));
        assert_eq!(e.models[0].leaked_subjects, ["S1", "S2"]);
        let md = std::fs::read_to_string(d.join("leak/report.md")).unwrap();
        assert!(
            md.contains("**OT (thresholds) — run ot-a** was evaluated on subject(s) it trained or validated on (S1, S2)"),
            "{md}"
        );

        // The test split, the run given twice (its folder and its best
        // checkpoint): two rows told apart by path, each the same scores.
        let checked = check(request(d, &["ot-a", "ot-a/best.json"], Split::Test, false)).unwrap();
        assert!(checked.notes.is_empty());
        let e = checked.write_into(&d.join("report")).unwrap();
        let labels: Vec<&str> = e.models.iter().map(|r| r.model.as_str()).collect();
        let folder = format!("OT (thresholds) — {}", d.join("ot-a").display());
        let best = format!("OT (thresholds) — {}", d.join("ot-a/best.json").display());
        assert_eq!(labels, [folder.as_str(), best.as_str()]);
        assert_eq!(e.models[0].f1, e.models[1].f1);
        // What the report holds is what `eval::evaluate` measures of the
        // checkpoint on the split by itself.
        let device = Backend::Flex.device();
        let (_, ot) = load_checkpoint(&d.join("ot-a"), &device).unwrap();
        let data = crate::data::load(&d.join("ds"), &[Split::Test]).unwrap();
        let params = ContactParams::default();
        let alone = evaluate("ot", &ot, &data, &params, &device, NOISE_SEED).unwrap();
        assert_eq!(e.models[0].f1, alone.f1);
        assert_eq!(e.models[0].f1_by_noise, alone.f1_by_noise);
        assert_eq!(e.models[0].frames, alone.frames);
        assert!(
            alone.f1 > 0.5 && alone.frames > 0,
            "{} over {}",
            alone.f1,
            alone.frames
        );
        let r = json(&d.join("report/report.json"));
        assert_eq!(r["split"], "test");
        assert_eq!(r["models"][0]["f1"].as_f64(), Some(e.models[0].f1));
        assert_eq!(r["models"][0]["run"], "ot-a");
        assert_eq!(
            r["models"][0]["provenance"]["training_subjects"],
            serde_json::json!(["S1", "S2"])
        );
        let origin = e.dataset.as_ref().unwrap();
        assert_eq!(
            r["dataset_origin"]["takes_sha256"],
            origin.takes_sha256.as_str()
        );
        assert_eq!(origin.takes_sha256.len(), 64);
        let md = std::fs::read_to_string(d.join("report/report.md")).unwrap();
        assert!(md.starts_with("# Evaluation on split `test` of `"), "{md}");
        assert!(md.contains("\n## Plots\n\n"), "{md}");
        // With a font, the plots are drawn; without, report.md says why.
        #[cfg(feature = "plots")]
        if underfoot_plot::register_font().is_ok() {
            assert!(e.plots.is_ok(), "{:?}", e.plots);
        }
        // The thresholds have no vGRF: the F1 curves only, no traces.
        match &e.plots {
            Ok(files) => {
                assert_eq!(files, &["f1_tolerance.png", "f1_noise.png"]);
                for f in files {
                    let png = std::fs::read(d.join("report").join(f)).unwrap();
                    assert_eq!(&png[1..4], b"PNG", "{f}");
                    assert!(md.contains(&format!("![{f}]({f})")), "{md}");
                }
            }
            Err(why) => {
                assert!(md.contains(&format!("Plots not drawn: {why}")), "{md}");
                if !cfg!(feature = "plots") {
                    assert_eq!(why, "built without the `plots` feature of underfoot-models");
                }
            }
        }
    }

    #[test]
    fn a_checkpoint_without_its_training_record_is_evaluated_with_a_note() {
        let dir = tempfile::tempdir().unwrap();
        let d = dir.path();
        trained(d);
        let old = d.join("old");
        std::fs::create_dir(&old).unwrap();
        let mut meta = json(&d.join("ot-a/best.json"));
        meta.as_object_mut().unwrap().remove("provenance");
        std::fs::write(old.join("best.json"), meta.to_string()).unwrap();
        let e =
            evaluate_report(request(d, &["old"], Split::Test, false), &d.join("report")).unwrap();
        assert_eq!(e.models[0].model, "OT (thresholds) — run old");
        assert_eq!(
            e.notes[0].to_string(),
            format!(
                "{} does not record what it was trained on (written before checkpoints recorded it): evaluated without checking that split test holds none of its training subjects",
                old.display()
            )
        );
    }
}
