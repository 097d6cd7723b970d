//! `underfoot demo` as one library call: [`run`] takes a [`DemoConfig`]
//! (embedded defaults: [`DEFAULT_CONFIG`]) and a folder, and simulates a
//! cohort in the UnderPressure raw layout, records one take live on
//! loopback, builds the dataset (sync, vGRFs, contacts, Parquet) with its
//! stats, splits it subject-wise, trains Ψ and the baselines for a bounded
//! time, evaluates them on the test subjects, cleans up the footskate of one
//! test take, and writes `report.md` with the sync of every take. Each stage
//! is a function of [`stages`] with a typed outcome, handed to a
//! [`Progress`] as it completes; a failure is a [`DemoError`] naming the
//! stage and its file.

pub mod cleanup;
pub mod config;
pub mod error;
mod lines;
pub mod live;
pub mod report;
pub mod stages;
pub mod sync_table;

use std::path::{Path, PathBuf};
use std::time::Instant;

pub use config::{DEFAULT_CONFIG, DemoConfig};
pub use error::DemoError;
pub use stages::{Built, Cleaned, Recorded, Simulated, Trained};
use underfoot_dataset::split::Splits;
use underfoot_dataset::stats::Stats;
use underfoot_models::model::ModelKind;
use underfoot_models::report::{EvalNote, Evaluation};

/// A stage as it completes, for the caller to show.
pub enum Stage<'a> {
    Simulated(&'a Simulated),
    Recorded(&'a Recorded),
    Built(&'a Built),
    Stats(&'a Stats),
    Split(&'a Splits),
    Trained(&'a Trained),
    /// The evaluation's checks passed; what a reader should know before the
    /// evaluation's minutes.
    Checked(&'a [EvalNote]),
    Evaluated(&'a Evaluation),
    Cleaned(&'a Cleaned),
}

/// What the caller sees of the demo while it runs: each stage's outcome,
/// and the long stages' steps (for progress bars).
pub trait Progress {
    fn stage(&mut self, stage: Stage<'_>);
    fn simulating(&mut self, _progress: &underfoot_sim::session::Progress) {}
    /// `done` of `total` takes built.
    fn building(&mut self, _done: usize, _total: usize) {}
    fn training(&mut self, _kind: ModelKind, _progress: &underfoot_models::train::Progress) {}
}

/// What the demo left in its folder, and every stage's outcome.
#[derive(Debug)]
pub struct DemoOutcome {
    /// `raw/`: the simulated session in the UnderPressure layout, the live take with it.
    pub raw: PathBuf,
    pub dataset: PathBuf,
    /// `runs/`: one run folder per model.
    pub runs: PathBuf,
    pub report: PathBuf,
    pub simulated: Simulated,
    pub live: Option<Recorded>,
    pub built: Built,
    pub stats: Stats,
    pub splits: Splits,
    /// Ψ first, then the baselines.
    pub trained: Vec<Trained>,
    pub cleaned: Option<Cleaned>,
    pub seconds: f64,
}

/// The whole chain into `dir`: simulate, record live, build, stats, split,
/// train, evaluate, clean up, report.
pub fn run(
    cfg: &DemoConfig,
    dir: &Path,
    progress: &mut dyn Progress,
) -> Result<DemoOutcome, DemoError> {
    let start = Instant::now();
    let (raw, dataset, runs) = (dir.join("raw"), dir.join("dataset"), dir.join("runs"));
    let session = cfg.session()?;
    let plan = stages::training_plan(cfg)?;
    let simulated = stages::simulate(&session, &raw, progress)?;
    progress.stage(Stage::Simulated(&simulated));
    let live = match cfg.live.enabled {
        true => Some(stages::record_live(cfg, &session, dir, &raw)?),
        false => None,
    };
    if let Some(l) = &live {
        progress.stage(Stage::Recorded(l));
    }
    let built = stages::build(&raw, &dataset, progress)?;
    progress.stage(Stage::Built(&built));
    let stats = stages::stats(&dataset)?;
    progress.stage(Stage::Stats(&stats));
    let splits = stages::split(cfg, &dataset)?;
    progress.stage(Stage::Split(&splits));
    let mut trained = Vec::with_capacity(plan.len());
    for (kind, c) in &plan {
        let t = stages::train(&dataset, *kind, c, &runs.join(kind.name()), progress)?;
        progress.stage(Stage::Trained(&t));
        trained.push(t);
    }
    let evaluation = stages::evaluate(cfg, &trained, &dataset, dir, progress)?;
    progress.stage(Stage::Evaluated(&evaluation));
    let cleaned = match cfg.cleanup.enabled {
        true => Some(stages::clean(
            cfg,
            &splits,
            &dataset,
            &runs.join(ModelKind::Vgrf.name()),
        )?),
        false => None,
    };
    if let Some(c) = &cleaned {
        progress.stage(Stage::Cleaned(c));
    }
    let report = dir.join("report.md");
    let seconds = start.elapsed().as_secs_f64();
    report::finish(
        &report,
        cfg,
        &raw,
        &built,
        live.as_ref(),
        cleaned.as_ref(),
        seconds,
    )?;
    Ok(DemoOutcome {
        raw,
        dataset,
        runs,
        report,
        simulated,
        live,
        built,
        stats,
        splits,
        trained,
        cleaned,
        seconds,
    })
}
