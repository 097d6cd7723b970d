//! `underfoot demo`: the longest chain that exists, on embedded defaults.
//!
//! Today that is simulator to files to aligned takes: a small session (two
//! subjects, a few activities) is simulated into the UnderPressure raw layout,
//! every file is read back through the `drivers` readers and checked against the
//! truth the simulator wrote beside it, every take is synchronised from its
//! jumps and its clocks compared with the truth, and the dataset is built as
//! Parquet. The model stage joins this chain when it lands.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, ensure};
use serde_json::Value;
use underfoot_drivers::Side;
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{Quantity, gaps, read_opengo};
use underfoot_drivers::underpressure::{read_subjects, read_sync};
use underfoot_sim::{Activity, SessionConfig};

/// The demo's session: embedded defaults, deterministic.
pub fn session() -> SessionConfig {
    let mut cfg = SessionConfig::new(
        2,
        vec![
            Activity::Walk,
            Activity::Run,
            Activity::StairsUp,
            Activity::Sit,
        ],
        20.0,
        2026,
    );
    cfg.sync_csv = true;
    cfg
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

pub fn run(out: Option<PathBuf>) -> Result<()> {
    let (dir, _tmp) = folder(out)?;
    let cfg = session();
    let start = Instant::now();
    let summary = crate::sim::simulate(&cfg, &dir, 0, false)?;
    let sim_s = start.elapsed().as_secs_f64();
    let recorded: f64 = summary.takes.iter().map(|t| t.seconds).sum();
    println!(
        "underfoot demo: simulator -> raw layout -> readers -> sync -> dataset (models are not built yet)"
    );
    println!("  folder   {}", dir.display());
    println!(
        "  simulated {} subjects x {} activities: {:.1} min recorded in {:.1} s ({:.0}x real time)",
        cfg.subjects,
        cfg.activities.len(),
        recorded / 60.0,
        sim_s,
        recorded / sim_s.max(1e-9)
    );
    let subjects = read_subjects(dir.join("subjects.csv"))?;
    ensure!(
        subjects.len() == cfg.subjects,
        "subjects.csv holds {} subjects",
        subjects.len()
    );
    for s in &subjects {
        println!(
            "  {} {} {} cm {} kg, shoe {} cm, insole size {}",
            s.id, s.sex, s.height_cm, s.weight_kg, s.shoe_length_cm, s.insole_size
        );
    }
    println!(
        "  {:<7} {:<13} {:>7} {:>6} {:>10} {:>10} {:>8} {:>7} {:>8}",
        "subject", "take", "frames", "rows", "L off ms", "R ppm", "filled", "vGRF", "contact"
    );
    for t in &summary.takes {
        check_take(&dir, &t.subject, &t.take)?;
    }
    println!("  sync from the jumps, against the truth (error of t_suit mid-take, drift error):");
    println!(
        "  {:<7} {:<13} {:>7} {:>9} {:>9} {:>9} {:>9} {:>7} {:>7}",
        "subject", "take", "quality", "L ms", "R ms", "L ppm", "R ppm", "frames", "sync ms"
    );
    for t in &summary.takes {
        sync_take_report(&dir, &t.subject, &t.take)?;
    }
    let dataset = dir.join("dataset");
    let start = Instant::now();
    let reports = underfoot_dataset::build::build(
        &dir,
        &dataset,
        &underfoot_dataset::build::BuildOptions::default(),
        &mut |_, _, _| {},
    )?;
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
    let bytes: u64 = reports
        .iter()
        .filter_map(|r| std::fs::metadata(dataset.join(&r.path)).ok())
        .map(|m| m.len())
        .sum();
    println!(
        "  dataset   {}: {} takes, {} frames at 100 Hz, {:.1} MB of Parquet (zstd), built in {:.1} s",
        dataset.display(),
        reports.len(),
        frames,
        bytes as f64 / 1e6,
        start.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Synchronises one take from its files and compares its clocks with the truth.
fn sync_take_report(dir: &Path, subject: &str, take: &str) -> Result<()> {
    let base = dir.join(subject);
    let (motion, insoles) = crate::sync::load(
        &base.join(format!("xsens.mvnx/{take}.mvnx")),
        &base.join(format!("moticon.txt/{take}.txt")),
    )?;
    let start = Instant::now();
    let result = underfoot_sync::sync_take(
        take,
        &motion,
        [&insoles[0], &insoles[1]],
        &underfoot_sync::SyncOptions::default(),
    )?;
    let ms = start.elapsed().as_secs_f64() * 1000.0;
    let truth_path = base.join(format!("truth/{take}.json"));
    let truth: Value = serde_json::from_str(&std::fs::read_to_string(&truth_path)?)
        .with_context(|| truth_path.display().to_string())?;
    let r = &result.report;
    let mid = 0.5 * (r.activity.start_s + r.activity.stop_s);
    let error = |name: &str, fit: &underfoot_sync::ClockFit| -> Result<(f64, f64)> {
        let c = &truth[name]["clock"];
        let (o, d) = (
            c["offset_s"].as_f64().context("truth offset")?,
            c["drift_ppm"].as_f64().context("truth drift")?,
        );
        let tau = (mid - o) / (1.0 + d * 1e-6);
        Ok((
            (fit.model.to_suit(tau) - mid) * 1000.0,
            fit.model.drift_ppm - d,
        ))
    };
    let (le, ld) = error("left_insole", &r.left_insole)?;
    let (re, rd) = error("right_insole", &r.right_insole)?;
    println!(
        "  {:<7} {:<13} {:>7.2} {:>+9.3} {:>+9.3} {:>+9.2} {:>+9.2} {:>7} {:>7.1}",
        subject, take, r.quality, le, re, ld, rd, r.frames, ms
    );
    Ok(())
}

/// Reads one take's files back and prints a line of what they hold.
fn check_take(dir: &Path, subject: &str, take: &str) -> Result<()> {
    let base = dir.join(subject);
    let mvnx = base.join(format!("xsens.mvnx/{take}.mvnx"));
    let mut reader = MvnxReader::open(&mvnx)?;
    let header = reader.header().clone();
    header
        .skeleton(reader.calibration())
        .with_context(|| format!("{}: skeleton from the identity frame", mvnx.display()))?;
    let mut frames = 0usize;
    let mut lowest = f32::INFINITY;
    for frame in &mut reader {
        let frame = frame?;
        let sample = header
            .motion_sample(&frame)
            .with_context(|| format!("{}: frame {}", mvnx.display(), frame.index))?;
        lowest = lowest.min(
            sample
                .positions_m
                .iter()
                .map(|p| p.z)
                .fold(f32::INFINITY, f32::min),
        );
        frames += 1;
    }
    let text = base.join(format!("moticon.txt/{take}.txt"));
    let export = read_opengo(&text)?;
    let truth_path = base.join(format!("truth/{take}.json"));
    let truth: Value = serde_json::from_str(
        &std::fs::read_to_string(&truth_path).with_context(|| truth_path.display().to_string())?,
    )
    .with_context(|| truth_path.display().to_string())?;
    ensure!(
        truth["suit"]["frames"].as_u64() == Some(frames as u64),
        "{}: {frames} frames but the truth says {}",
        mvnx.display(),
        truth["suit"]["frames"]
    );
    let mut missing = 0;
    for side in Side::BOTH {
        let channel = export
            .channel(side, Quantity::Pressure(1))
            .with_context(|| format!("{}: no {side} insole", text.display()))?;
        let (_, filled) = gaps::fill(channel, &export.time_s, gaps::GapFill::Linear);
        missing += filled.iter().filter(|f| **f).count();
    }
    let sync = read_sync(base.join(format!("sync.csv/{take}.csv")))?;
    ensure!(
        sync.mocap.stop < frames as i64,
        "sync.csv past the end of the MVNX"
    );
    let (force, contact) = truth_summary(&base.join(format!("truth/{take}.csv")))?;
    println!(
        "  {:<7} {:<13} {:>7} {:>6} {:>+10.1} {:>+10.1} {:>8} {:>7.3} {:>7.0}%",
        subject,
        take,
        frames,
        export.rows(),
        truth["left_insole"]["clock"]["offset_s"]
            .as_f64()
            .unwrap_or(f64::NAN)
            * 1000.0,
        truth["right_insole"]["clock"]["drift_ppm"]
            .as_f64()
            .unwrap_or(f64::NAN),
        missing,
        force,
        contact * 100.0
    );
    ensure!(
        lowest > -0.6,
        "{}: a segment at z = {lowest} m",
        mvnx.display()
    );
    Ok(())
}

/// Mean total vGRF (feet and chair, body weights) and the fraction of frames
/// with any contact, from a truth CSV.
fn truth_summary(path: &Path) -> Result<(f64, f64)> {
    let text = std::fs::read_to_string(path).with_context(|| path.display().to_string())?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .context("empty truth file")?
        .split(',')
        .collect();
    let col = |name: &str| {
        header
            .iter()
            .position(|h| *h == name)
            .with_context(|| format!("{}: no column {name}", path.display()))
    };
    let (fl, fr, ch) = (
        col("force_left_bw")?,
        col("force_right_bw")?,
        col("chair_bw")?,
    );
    let contacts = [
        col("contact_left_heel")?,
        col("contact_left_toe")?,
        col("contact_right_heel")?,
        col("contact_right_toe")?,
    ];
    let (mut sum, mut on, mut n) = (0.0, 0usize, 0usize);
    for (i, line) in lines.enumerate() {
        let f: Vec<&str> = line.split(',').collect();
        let num = |c: usize| -> Result<f64> {
            f.get(c).and_then(|v| v.parse().ok()).with_context(|| {
                format!(
                    "{}: line {}: column {c} is not a number",
                    path.display(),
                    i + 2
                )
            })
        };
        sum += num(fl)? + num(fr)? + num(ch)?;
        if contacts.iter().any(|&c| f.get(c) == Some(&"1")) {
            on += 1;
        }
        n += 1;
    }
    ensure!(n > 0, "{}: no frames", path.display());
    Ok((sum / n as f64, on as f64 / n as f64))
}
