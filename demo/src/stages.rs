//! The demo's stages, each a function returning its typed outcome: what
//! the program prints of it and what the report needs.

use std::path::{Path, PathBuf};
use std::time::Instant;

use underfoot_dataset::Split;
use underfoot_dataset::build::{BuildOptions, Outcome, TakeReport};
use underfoot_dataset::split::{SplitPlan, Splits};
use underfoot_dataset::stats::Stats;
use underfoot_models::Backend;
use underfoot_models::model::ModelKind;
use underfoot_models::report::{EvalRequest, Evaluation, check};
use underfoot_models::robustness::FootskateConfig;
use underfoot_models::train::{TrainConfig, TrainSummary};
use underfoot_sim::SessionConfig;
use underfoot_sim::session::SessionSummary;

use crate::cleanup::DemoCleanup;
use crate::config::DemoConfig;
use crate::live::LiveTake;
use crate::{DemoError, Progress, Stage};

/// The simulated cohort in the UnderPressure raw layout.
#[derive(Clone, Debug)]
pub struct Simulated {
    pub raw: PathBuf,
    pub subjects: usize,
    pub activities: usize,
    pub summary: SessionSummary,
    /// Suit seconds recorded over every take.
    pub recorded_s: f64,
    /// Wall-clock seconds the simulation took.
    pub seconds: f64,
}

/// The take recorded live on loopback.
#[derive(Debug)]
pub struct Recorded {
    pub take: LiveTake,
    /// Wall-clock seconds of recording and exporting it.
    pub seconds: f64,
}

/// The dataset built from the raw layout.
#[derive(Clone, Debug)]
pub struct Built {
    pub dataset: PathBuf,
    pub reports: Vec<TakeReport>,
    /// Frames at 100 Hz over every take.
    pub frames: usize,
    pub seconds: f64,
}

/// One model trained.
#[derive(Clone, Debug)]
pub struct Trained {
    pub kind: ModelKind,
    pub run: PathBuf,
    pub backend: Backend,
    pub summary: TrainSummary,
}

/// The footskate cleanup of one test take.
#[derive(Clone, Debug)]
pub struct Cleaned {
    pub cleanup: DemoCleanup,
    pub seconds: f64,
}

/// Simulates `session` into `raw`.
pub fn simulate(
    session: &SessionConfig,
    raw: &Path,
    progress: &mut dyn Progress,
) -> Result<Simulated, DemoError> {
    let start = Instant::now();
    let summary = underfoot_sim::simulate_session(session, raw, 0, &mut |p| progress.simulating(p))
        .map_err(|source| DemoError::Simulate {
            raw: raw.to_path_buf(),
            source: Box::new(source),
        })?;
    Ok(Simulated {
        raw: raw.to_path_buf(),
        subjects: session.subjects,
        activities: session.activities.len(),
        recorded_s: summary.takes.iter().map(|t| t.seconds).sum(),
        summary,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Records `[live]`'s take into `<dir>/sessions/demo` and exports it into `raw`.
pub fn record_live(
    cfg: &DemoConfig,
    session: &SessionConfig,
    dir: &Path,
    raw: &Path,
) -> Result<Recorded, DemoError> {
    let start = Instant::now();
    let subjects = underfoot_sim::session::session_subjects(session.subjects, session.seed);
    let subject = subjects
        .iter()
        .find(|s| s.subject.id == cfg.live.subject)
        .ok_or_else(|| {
            cfg.bad(
                "live",
                format!("subject {}: not in the session", cfg.live.subject),
            )
        })?;
    let take = crate::live::record(dir, raw, subject, cfg.live.seconds, cfg.live.seed)?;
    Ok(Recorded {
        take,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// Builds the dataset of `raw` into `dataset`; a take that fails stops the demo.
pub fn build(raw: &Path, dataset: &Path, progress: &mut dyn Progress) -> Result<Built, DemoError> {
    let start = Instant::now();
    let reports = underfoot_dataset::build::build(
        raw,
        dataset,
        &BuildOptions::default(),
        &mut |_, done, total| progress.building(done, total),
    )
    .map_err(|source| DemoError::Build {
        dataset: dataset.to_path_buf(),
        source: Box::new(source),
    })?;
    let mut frames = 0;
    for r in &reports {
        match &r.outcome {
            Outcome::Built { frames: f } | Outcome::Unchanged { frames: f } => frames += f,
            Outcome::Failed(e) => {
                return Err(DemoError::BuildTake {
                    subject: r.subject.clone(),
                    take: r.take.clone(),
                    message: e.to_string(),
                });
            }
        }
    }
    Ok(Built {
        dataset: dataset.to_path_buf(),
        reports,
        frames,
        seconds: start.elapsed().as_secs_f64(),
    })
}

/// The dataset's minutes by activity and subject.
pub fn stats(dataset: &Path) -> Result<Stats, DemoError> {
    underfoot_dataset::stats::stats(dataset).map_err(|source| DemoError::Stats {
        dataset: dataset.to_path_buf(),
        source: Box::new(source),
    })
}

/// `[split]`'s subject-wise split, with Ψ's window.
pub fn split(cfg: &DemoConfig, dataset: &Path) -> Result<Splits, DemoError> {
    let plan = SplitPlan {
        test_subjects: cfg.split.test.clone(),
        val_fraction: cfg.split.val_fraction,
        window: cfg.psi.window,
        seed: cfg.split.seed,
    };
    underfoot_dataset::split::split_dataset(dataset, &plan).map_err(|source| DemoError::Split {
        dataset: dataset.to_path_buf(),
        source: Box::new(source),
    })
}

/// The models to train and their settings: Ψ with `[psi]`, then each of
/// `[baselines]` with its budget.
pub fn training_plan(cfg: &DemoConfig) -> Result<Vec<(ModelKind, TrainConfig)>, DemoError> {
    let mut plan = vec![(ModelKind::Vgrf, cfg.psi.clone())];
    for m in &cfg.baselines.models {
        let kind: ModelKind = m.parse().map_err(|e| cfg.bad("baselines", e))?;
        let mut c = cfg.psi.clone();
        c.max_seconds = Some(cfg.baselines.max_seconds);
        c.max_steps = cfg.baselines.max_steps;
        if kind != ModelKind::Vgrf && kind != ModelKind::Contacts {
            // Per-frame models: full batches, the default rate of a small net.
            c.batch_size = 64;
            c.learning_rate = 1e-3;
        }
        plan.push((kind, c));
    }
    Ok(plan)
}

/// Trains `kind` on the training split of `dataset` into `run`.
pub fn train(
    dataset: &Path,
    kind: ModelKind,
    cfg: &TrainConfig,
    run: &Path,
    progress: &mut dyn Progress,
) -> Result<Trained, DemoError> {
    let err = |source| DemoError::Train {
        model: kind.name().to_string(),
        out: run.to_path_buf(),
        source: Box::new(source),
    };
    let data = underfoot_models::data::load(dataset, &[Split::Train]).map_err(err)?;
    let summary = underfoot_models::train::train(
        kind,
        data,
        cfg,
        run,
        false,
        &dataset.display().to_string(),
        &mut |p| progress.training(kind, p),
    )
    .map_err(err)?;
    Ok(Trained {
        kind,
        run: run.to_path_buf(),
        backend: cfg.backend,
        summary,
    })
}

/// Evaluates the trained runs on the test split of `dataset` (and against
/// footskate, as `[eval]` says) and writes `report.json`, `report.md` and
/// the plots into `out`; the checks' notes go to `progress` first.
pub fn evaluate(
    cfg: &DemoConfig,
    trained: &[Trained],
    dataset: &Path,
    out: &Path,
    progress: &mut dyn Progress,
) -> Result<Evaluation, DemoError> {
    let err = |source| DemoError::Eval {
        dataset: dataset.to_path_buf(),
        out: out.to_path_buf(),
        source: Box::new(source),
    };
    let request = EvalRequest {
        checkpoints: trained.iter().map(|t| t.run.clone()).collect(),
        dataset: dataset.to_path_buf(),
        split: Split::Test,
        backend: cfg.psi.backend,
        footskate: (cfg.eval.footskate_chunks > 0).then_some(FootskateConfig {
            chunks: cfg.eval.footskate_chunks,
            seed: cfg.eval.footskate_seed,
        }),
        // The demo evaluates on its test subjects: a leak is a bug.
        allow_leak: false,
    };
    let checked = check(request).map_err(err)?;
    progress.stage(Stage::Checked(&checked.notes));
    checked.write_into(out).map_err(err)
}

/// `[cleanup]`'s take of the first test subject, cleaned with Ψ of `psi`.
pub fn clean(
    cfg: &DemoConfig,
    splits: &Splits,
    dataset: &Path,
    psi: &Path,
) -> Result<Cleaned, DemoError> {
    let start = Instant::now();
    let subject = splits
        .test_subjects
        .first()
        .ok_or(DemoError::CleanupNoSubject)?;
    let cleanup = crate::cleanup::run(&cfg.cleanup, dataset, subject, psi, cfg.psi.backend)?;
    Ok(Cleaned {
        cleanup,
        seconds: start.elapsed().as_secs_f64(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_training_plan_is_psi_then_the_baselines_with_their_budget() {
        let cfg = DemoConfig::defaults().unwrap();
        let plan = training_plan(&cfg).unwrap();
        let kinds: Vec<ModelKind> = plan.iter().map(|p| p.0).collect();
        assert_eq!(
            kinds,
            vec![ModelKind::Vgrf, ModelKind::Thresholds, ModelKind::Mlp]
        );
        assert_eq!(plan[0].1, cfg.psi);
        for (_, c) in &plan[1..] {
            assert_eq!(c.max_seconds, Some(150.0));
            assert_eq!(c.batch_size, 64);
            assert_eq!(c.learning_rate, 1e-3);
        }
    }

    #[test]
    fn an_unknown_baseline_names_its_section() {
        let cfg = DemoConfig::parse("[baselines]\nmodels = [\"lstm\"]\n", "d.toml").unwrap();
        let e = training_plan(&cfg).unwrap_err();
        assert!(
            matches!(
                &e,
                DemoError::ConfigValue {
                    key: "baselines",
                    ..
                }
            ),
            "{e:?}"
        );
        assert!(e.to_string().contains("lstm"), "{e}");
    }

    #[test]
    fn a_live_subject_outside_the_session_is_refused_before_recording() {
        let cfg = DemoConfig::parse(
            "[session]\nsubjects = 2\n[live]\nsubject = \"S9\"\n",
            "d.toml",
        )
        .unwrap();
        let dir = tempfile::tempdir().unwrap();
        let e = record_live(&cfg, &cfg.session().unwrap(), dir.path(), dir.path()).unwrap_err();
        assert!(
            matches!(&e, DemoError::ConfigValue { key: "live", .. }),
            "{e:?}"
        );
        assert!(e.to_string().contains("S9"), "{e}");
        assert!(!dir.path().join("sessions").exists());
    }
}
