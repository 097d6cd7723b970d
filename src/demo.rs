//! `underfoot demo`: the whole chain on embedded defaults (`src/demo.toml`):
//! a simulated cohort in the UnderPressure raw layout, the dataset built from
//! it (sync, vGRFs, contacts, Parquet) with its stats, a subject-wise split, Ψ
//! and the baselines trained for a bounded time, the evaluation on the test
//! subjects, and `report.md` with the plots and the sync of every take.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use serde::Deserialize;
use underfoot_dataset::take_metadata::{self, StoredClock, StoredSync};
use underfoot_drivers::Side;
use underfoot_models::model::ModelKind;
use underfoot_models::robustness::FootskateConfig;
use underfoot_models::train::TrainConfig;
use underfoot_sim::{SessionConfig, SyncTruth};

/// The embedded defaults: `src/demo.toml`.
pub const DEFAULT_CONFIG: &str = include_str!("demo.toml");

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SessionSection {
    pub subjects: usize,
    /// `all` or comma-separated activity names.
    pub activities: String,
    pub seconds: f64,
    pub seed: u64,
}

impl Default for SessionSection {
    fn default() -> Self {
        SessionSection {
            subjects: 6,
            activities: "all".into(),
            seconds: 30.0,
            seed: 2026,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SplitSection {
    pub test: Vec<String>,
    pub val_fraction: f64,
    pub seed: u64,
}

impl Default for SplitSection {
    fn default() -> Self {
        SplitSection {
            test: vec!["S4".into(), "S5".into(), "S6".into()],
            val_fraction: 0.1,
            seed: 0,
        }
    }
}

#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct BaselineSection {
    pub models: Vec<String>,
    pub max_seconds: f64,
    /// A step budget instead of (or as well as) the time budget.
    pub max_steps: Option<usize>,
}

impl Default for BaselineSection {
    fn default() -> Self {
        BaselineSection {
            models: vec!["thresholds".into(), "mlp".into()],
            max_seconds: 150.0,
            max_steps: None,
        }
    }
}

/// The take recorded live from the simulator's emitters on loopback.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct LiveSection {
    /// Record it (the demo's only step with real-time pace).
    pub enabled: bool,
    /// Seconds of walking (the sync jumps come on top), in real time.
    pub seconds: f64,
    /// The subject who records it (a training subject by default).
    pub subject: String,
    pub seed: u64,
}

impl Default for LiveSection {
    fn default() -> Self {
        LiveSection {
            enabled: true,
            seconds: 10.0,
            subject: "S1".into(),
            seed: 7,
        }
    }
}

/// What the evaluation measures beyond the paper's tables.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvalSection {
    /// Blended chunks of the footskate robustness curve (0: none).
    pub footskate_chunks: usize,
    pub footskate_seed: u64,
}

impl Default for EvalSection {
    fn default() -> Self {
        EvalSection {
            footskate_chunks: 10_000,
            footskate_seed: 0,
        }
    }
}

#[derive(Clone, Debug, Default, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DemoConfig {
    pub session: SessionSection,
    pub live: LiveSection,
    pub split: SplitSection,
    pub psi: TrainConfig,
    pub baselines: BaselineSection,
    pub cleanup: crate::demo_cleanup::CleanupSection,
    pub eval: EvalSection,
    /// The configuration's text as read, written into the report.
    #[serde(skip)]
    pub text: String,
}

impl DemoConfig {
    pub fn parse(text: &str, name: &str) -> Result<DemoConfig> {
        let mut cfg: DemoConfig =
            toml::from_str(text).with_context(|| format!("{name}: not a demo configuration"))?;
        cfg.text = text.to_string();
        Ok(cfg)
    }

    pub fn session(&self) -> Result<SessionConfig> {
        let names: Vec<String> = self
            .session
            .activities
            .split(',')
            .map(|a| a.trim().to_string())
            .collect();
        let activities = crate::sim::parse_activities(&names)?;
        let mut cfg = SessionConfig::new(
            self.session.subjects,
            activities,
            self.session.seconds,
            self.session.seed,
        );
        cfg.sync_csv = false;
        Ok(cfg)
    }
}

/// The folder asked for, or a temporary one removed when the guard drops.
pub fn folder(out: Option<PathBuf>) -> Result<(PathBuf, Option<tempfile::TempDir>)> {
    Ok(match out {
        Some(d) => (d, None),
        None => {
            let t = tempfile::tempdir()?;
            (t.path().to_path_buf(), Some(t))
        }
    })
}

/// What the demo produced, for the end-to-end test.
pub struct DemoOutcome {
    pub dataset: PathBuf,
    pub report: PathBuf,
}

pub fn run(out: Option<PathBuf>, config: Option<PathBuf>) -> Result<()> {
    let (text, name) = match &config {
        Some(p) => (
            std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?,
            p.display().to_string(),
        ),
        None => (DEFAULT_CONFIG.to_string(), "embedded demo.toml".to_string()),
    };
    let cfg = DemoConfig::parse(&text, &name)?;
    let dir = out.unwrap_or_else(|| PathBuf::from("demo-out"));
    let outcome = run_demo(&cfg, &dir)?;
    println!("\nwhere everything is:");
    println!("  raw session      {}", dir.join("raw").display());
    println!("  dataset          {}", outcome.dataset.display());
    println!("  trained models   {}", dir.join("runs").display());
    println!("  report           {}", outcome.report.display());
    println!("next:");
    println!(
        "  underfoot stats {} --plot stats.png",
        outcome.dataset.display()
    );
    println!(
        "  underfoot train {} --model vgrf --resume --out {}   # train Ψ longer",
        outcome.dataset.display(),
        dir.join("runs/vgrf").display()
    );
    println!(
        "  underfoot infer {} TAKE.mvnx --out contacts.parquet",
        dir.join("runs/vgrf").display()
    );
    Ok(())
}

/// The whole chain: simulate, build, stats, split, train, evaluate, report.
pub fn run_demo(cfg: &DemoConfig, dir: &Path) -> Result<DemoOutcome> {
    let raw = dir.join("raw");
    let dataset = dir.join("dataset");
    let runs = dir.join("runs");
    let session = cfg.session()?;
    let start = Instant::now();
    println!(
        "underfoot demo: simulator -> raw layout -> sync -> dataset -> split -> training -> evaluation"
    );
    let summary = crate::sim::simulate(&session, &raw, 0, false)?;
    let recorded: f64 = summary.takes.iter().map(|t| t.seconds).sum();
    println!(
        "  simulated {} subjects x {} activities: {:.1} min recorded in {:.1} s",
        session.subjects,
        session.activities.len(),
        recorded / 60.0,
        start.elapsed().as_secs_f64()
    );
    let live = if cfg.live.enabled {
        let t = Instant::now();
        let subjects = underfoot_sim::session::session_subjects(session.subjects, session.seed);
        let subject = subjects
            .iter()
            .find(|s| s.subject.id == cfg.live.subject)
            .with_context(|| format!("[live] subject {}: not in the session", cfg.live.subject))?;
        let live = crate::demo_live::record(dir, &raw, subject, cfg.live.seconds, cfg.live.seed)?;
        let lost: u64 = live.entry.devices.iter().map(|d| d.lost).sum();
        println!(
            "  recorded  {} of {} live on loopback (MVN + OpenGo UDP): {} bytes of MCAP, {lost} lost ({} time stamps the simulated app skipped), {} sync jumps confirmed, exported in {:.1} s",
            live.entry.name,
            live.export.subject,
            live.bytes,
            live.skipped_by_app,
            live.jumps_confirmed,
            t.elapsed().as_secs_f64()
        );
        Some(live)
    } else {
        None
    };
    let t = Instant::now();
    let bar = indicatif::ProgressBar::new(0);
    let reports = underfoot_dataset::build::build(
        &raw,
        &dataset,
        &underfoot_dataset::build::BuildOptions::default(),
        &mut |_, done, total| {
            bar.set_length(total as u64);
            bar.set_position(done as u64);
        },
    )?;
    bar.finish_and_clear();
    let mut frames = 0;
    for r in &reports {
        match &r.outcome {
            underfoot_dataset::build::Outcome::Built { frames: f }
            | underfoot_dataset::build::Outcome::Unchanged { frames: f } => frames += f,
            underfoot_dataset::build::Outcome::Failed(e) => {
                anyhow::bail!("{}/{}: {e}", r.subject, r.take)
            }
        }
    }
    println!(
        "  dataset   {}: {} takes, {:.1} min at 100 Hz, built in {:.1} s",
        dataset.display(),
        reports.len(),
        frames as f64 / 6000.0,
        t.elapsed().as_secs_f64()
    );
    let stats = underfoot_dataset::stats::stats(&dataset)?;
    print!("{}", crate::stats::minutes_table(&stats));
    let splits = underfoot_dataset::split::split_dataset(
        &dataset,
        &underfoot_dataset::split::SplitPlan {
            test_subjects: cfg.split.test.clone(),
            val_fraction: cfg.split.val_fraction,
            window: cfg.psi.window,
            seed: cfg.split.seed,
        },
    )?;
    println!(
        "  split     train {} ({} validation windows), test {}",
        splits.train_subjects.join(","),
        splits.validation.len(),
        splits.test_subjects.join(",")
    );
    let mut checkpoints = Vec::new();
    let psi_dir = runs.join("vgrf");
    crate::train::train_with_bar(&dataset, ModelKind::Vgrf, &cfg.psi, &psi_dir, false)?;
    checkpoints.push(psi_dir.clone());
    for m in &cfg.baselines.models {
        let kind: ModelKind = m.parse()?;
        let mut c = cfg.psi.clone();
        c.max_seconds = Some(cfg.baselines.max_seconds);
        c.max_steps = cfg.baselines.max_steps;
        if kind != ModelKind::Vgrf && kind != ModelKind::Contacts {
            // Per-frame models: full batches, the default rate of a small net.
            c.batch_size = 64;
            c.learning_rate = 1e-3;
        }
        let d = runs.join(kind.name());
        crate::train::train_with_bar(&dataset, kind, &c, &d, false)?;
        checkpoints.push(d);
    }
    let report_dir = dir.to_path_buf();
    let footskate = (cfg.eval.footskate_chunks > 0).then_some(FootskateConfig {
        chunks: cfg.eval.footskate_chunks,
        seed: cfg.eval.footskate_seed,
    });
    let evaluation = crate::eval::evaluate_all(
        &checkpoints,
        &dataset,
        underfoot_dataset::Split::Test,
        cfg.psi.backend,
        &report_dir,
        footskate,
        // The demo evaluates on its test subjects: a leak is a bug.
        false,
    )?;
    print!("{}", underfoot_models::report::table(&evaluation.models));
    if let Some(f) = &evaluation.footskate {
        print!("{}", underfoot_models::report::footskate_table(f));
    }
    let report = report_dir.join("report.md");
    let mut md = std::fs::read_to_string(&report)?;
    md.push_str(&sync_section(&raw, &dataset, &reports)?);
    if let Some(live) = &live {
        md.push_str(&crate::demo_live::section(live));
    }
    if cfg.cleanup.enabled {
        let t = Instant::now();
        let subject = splits
            .test_subjects
            .first()
            .context("[cleanup] no test subject")?;
        let c =
            crate::demo_cleanup::run(&cfg.cleanup, &dataset, subject, &psi_dir, cfg.psi.backend)?;
        println!(
            "  cleanup   {subject}/{}: footskate {:.3} -> {:.3} m/s (wobbled), {:.3} -> {:.3} m/s (as recorded), in {:.1} s",
            c.take,
            c.wobbled.footskate_before_m_s.unwrap_or(f64::NAN),
            c.wobbled.footskate_after_m_s.unwrap_or(f64::NAN),
            c.as_recorded.footskate_before_m_s.unwrap_or(f64::NAN),
            c.as_recorded.footskate_after_m_s.unwrap_or(f64::NAN),
            t.elapsed().as_secs_f64()
        );
        md.push_str(&crate::demo_cleanup::section(&c, &cfg.cleanup));
        std::fs::write(
            report_dir.join("cleanup.json"),
            serde_json::to_string_pretty(&c)?,
        )?;
    }
    md.push_str(&format!(
        "\n## Configuration\n\n```toml\n{}{}```\n\nThe whole demo took {:.0} s.\n",
        cfg.text,
        if cfg.text.ends_with('\n') { "" } else { "\n" },
        start.elapsed().as_secs_f64()
    ));
    std::fs::write(&report, md)?;
    Ok(DemoOutcome { dataset, report })
}

/// A table of every take's sync: method, quality, clock models, and the clock
/// error at mid-take by the simulator's check ([`SyncTruth::clock_errors`]),
/// where the take has a truth (the live take has none).
fn sync_section(
    raw: &Path,
    dataset: &Path,
    reports: &[underfoot_dataset::build::TakeReport],
) -> Result<String> {
    let mut md = String::from(
        "\n## Sync of every take\n\nThe error at mid-take is the estimated minus the true suit time midway between the first jump's landing and the last jump's takeoff.\n\n| subject | take | method | quality | left offset (s) | left drift (ppm) | right offset (s) | right drift (ppm) | left error mid-take (ms) | right error mid-take (ms) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let sync = take_metadata::read(&dataset.join(&r.path))?.sync;
        let truth_path = raw.join(&r.subject).join(format!("truth/{}.json", r.take));
        let truth = if truth_path.exists() {
            Some(SyncTruth::read(&truth_path)?)
        } else {
            None
        };
        md.push_str(&sync_row(&r.subject, &r.take, &sync, truth.as_ref()));
    }
    Ok(md)
}

/// One take's row of [`sync_section`].
fn sync_row(subject: &str, take: &str, sync: &StoredSync, truth: Option<&SyncTruth>) -> String {
    let error_ms = |side: Side, c: &StoredClock| match truth {
        Some(t) => format!(
            "{:+.3}",
            t.clock_errors(side, c.offset_s, c.drift_ppm).timing_ms[MID_TAKE]
        ),
        None => "–".into(),
    };
    let (l, r) = (&sync.left_insole, &sync.right_insole);
    format!(
        "| {subject} | {take} | {} | {:.2} | {:+.4} | {:+.1} | {:+.4} | {:+.1} | {} | {} |\n",
        sync.method,
        sync.quality,
        l.offset_s,
        l.drift_ppm,
        r.offset_s,
        r.drift_ppm,
        error_ms(Side::Left, l),
        error_ms(Side::Right, r),
    )
}

/// The index of mid-take in [`ClockErrors::timing_ms`](underfoot_sim::ClockErrors).
const MID_TAKE: usize = 2;

#[cfg(test)]
mod tests {
    use underfoot_dataset::build::{BuildOptions, build};
    use underfoot_sim::session::{session_subjects, take_names, take_seed};
    use underfoot_sim::{Activity, Take, simulate_session};

    use super::*;

    /// The table's clocks are the take metadata's, and its errors are the
    /// simulator's check of the very takes that were simulated (rebuilt from
    /// their seeds, not read from the truth files); a take without a truth
    /// file shows none.
    #[test]
    fn the_sync_table_shows_the_typed_check_of_each_take() {
        let dir = tempfile::tempdir().unwrap();
        let (raw, dataset) = (dir.path().join("raw"), dir.path().join("dataset"));
        let session = SessionConfig::new(1, vec![Activity::Walk, Activity::Idle], 6.0, 11);
        simulate_session(&session, &raw, 1, &mut |_| {}).unwrap();
        let reports = build(&raw, &dataset, &BuildOptions::default(), &mut |_, _, _| {}).unwrap();
        assert_eq!(reports.len(), 2);
        // The idle take loses its truth, as the live take has none.
        std::fs::remove_file(raw.join("S1/truth/idle_1.json")).unwrap();
        let md = sync_section(&raw, &dataset, &reports).unwrap();
        let rows: Vec<Vec<&str>> = md
            .lines()
            .filter(|l| l.starts_with("| S1 "))
            .map(|l| l.split('|').map(str::trim).collect())
            .collect();
        assert_eq!(rows.len(), 2, "{md}");
        let subject = &session_subjects(1, 11)[0];
        for (ti, name) in take_names(&session.activities).iter().enumerate() {
            let activity = session.activities[ti];
            let take = Take::new(
                subject,
                name,
                &session.take_config(activity),
                take_seed(11, 0, ti),
            );
            let report = reports.iter().find(|r| &r.take == name).unwrap();
            let sync = take_metadata::read(&dataset.join(&report.path))
                .unwrap()
                .sync;
            let row = rows.iter().find(|r| r[2] == name).unwrap();
            assert_eq!(row[3], sync.method);
            assert_eq!(row[5], format!("{:+.4}", sync.left_insole.offset_s));
            assert_eq!(row[8], format!("{:+.1}", sync.right_insole.drift_ppm));
            for (side, clock, column) in [
                (Side::Left, sync.left_insole, 9),
                (Side::Right, sync.right_insole, 10),
            ] {
                let e = take.clock_errors(side, clock.offset_s, clock.drift_ppm);
                if activity == Activity::Idle {
                    assert_eq!(row[column], "–");
                } else {
                    assert_eq!(row[column], format!("{:+.3}", e.timing_ms[MID_TAKE]));
                }
                // A detected sync within the sync's bounds (a few ms).
                assert!(e.timing_ms[MID_TAKE].abs() < 5.0, "{name} {side:?}: {e:?}");
            }
        }
    }
}
