//! `underfoot sync`: align one take's MVNX and OpenGo text export.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_drivers::underpressure::{read_sync, write_sync};
use underfoot_sync::{
    InsoleTrack, MotionTrack, SyncOptions, SyncReport, SyncResult, check_quality, spans_of,
    sync_take, sync_with_spans, write_aligned,
};

#[derive(Args)]
pub struct SyncArgs {
    /// The suit's MVNX file.
    pub mvnx: PathBuf,
    /// The insoles' OpenGo text export (both sides).
    pub text: PathBuf,
    /// Align by UnderPressure's sync.csv instead of detecting the jumps.
    #[arg(long)]
    pub sync_csv: Option<PathBuf>,
    /// Print one JSON object (clock models, jumps, quality) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Write the aligned take (100 Hz CSV; its columns: docs/sync.md) here.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Write the detected alignment as a sync.csv here, for review.
    #[arg(long)]
    pub write_sync_csv: Option<PathBuf>,
    /// Keep the sync jumps and the quiet standing around them.
    #[arg(long)]
    pub no_trim: bool,
    /// Draw the feet's specific force around both jumps, before and after
    /// alignment, as a PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
    /// The least quality (0..1) of a detected alignment: below it the command
    /// prints the report and the plot, writes no `--out` or
    /// `--write-sync-csv`, and exits non-zero. The default is what `build`
    /// accepts; 0 accepts every alignment.
    #[arg(long, default_value_t = underfoot_sync::MIN_QUALITY)]
    pub min_quality: f64,
}

/// Reads a take's two files into the sync's inputs.
pub fn load(mvnx: &Path, text: &Path) -> Result<(MotionTrack, [InsoleTrack; 2])> {
    Ok(underfoot_sync::open_take(mvnx, text)?)
}

pub fn align(args: &SyncArgs) -> Result<(SyncResult, MotionTrack, [InsoleTrack; 2])> {
    let (motion, insoles) = load(&args.mvnx, &args.text)?;
    let take = args
        .mvnx
        .file_stem()
        .map_or_else(|| "take".to_string(), |s| s.to_string_lossy().into_owned());
    // Judged after the report is printed, so that a refused alignment can
    // still be looked at.
    let options = SyncOptions {
        trim: !args.no_trim,
        min_quality: 0.0,
        ..SyncOptions::default()
    };
    let result = match &args.sync_csv {
        Some(path) => {
            let spans = read_sync(path)?;
            sync_with_spans(&take, &motion, [&insoles[0], &insoles[1]], &spans, &options)
                .with_context(|| path.display().to_string())?
        }
        None => sync_take(&take, &motion, [&insoles[0], &insoles[1]], &options)?,
    };
    Ok((result, motion, insoles))
}

pub fn run(args: SyncArgs) -> Result<()> {
    if !(0.0..=1.0).contains(&args.min_quality) {
        bail!(
            "--min-quality {}: expected a quality from 0 to 1",
            args.min_quality
        );
    }
    let (result, motion, insoles) = align(&args)?;
    let r = &result.report;
    if let Some(path) = &args.plot {
        underfoot_sync::plot::plot_jumps(path, r, &motion, [&insoles[0], &insoles[1]])?;
    }
    print_report(r, args.json)?;
    check_quality(r, args.min_quality)?;
    if let Some(path) = &args.write_sync_csv {
        write_sync(path, &spans_of(r, &motion, [&insoles[0], &insoles[1]]))
            .with_context(|| format!("writing {}", path.display()))?;
    }
    if let Some(path) = &args.out {
        write_aligned(path, &result.take).with_context(|| format!("writing {}", path.display()))?;
    }
    Ok(())
}

fn print_report(r: &SyncReport, json: bool) -> Result<()> {
    if json {
        println!("{}", serde_json::to_string_pretty(r)?);
        return Ok(());
    }
    println!(
        "take {} aligned by {} (quality {:.2}, {}{})",
        r.take,
        r.method,
        r.quality,
        if r.good { "good" } else { "check it" },
        r.suit_acceleration
            .map(|s| format!("; suit force from {s}"))
            .unwrap_or_default()
    );
    for (name, fit) in [
        ("left insole", &r.left_insole),
        ("right insole", &r.right_insole),
    ] {
        println!(
            "  {name:12}  t_suit = t_insole * (1 {:+.2e}) {:+.4} s   ({:+.1} ppm; from {}: {} jumps, {} windows{}{})",
            fit.model.drift_ppm * 1e-6,
            fit.model.offset_s,
            fit.model.drift_ppm,
            fit.source,
            fit.jumps_used,
            fit.windows_used,
            fit.expected_error_ms
                .map(|e| format!(
                    "; expected error {e:.2} ms, residual {:.2} ms",
                    fit.residual_ms
                ))
                .unwrap_or_default(),
            fit.imu_lag_ms
                .map(|l| format!("; IMU {l:+.1} ms behind the pressures"))
                .unwrap_or_default()
        );
    }
    for j in &r.jumps.suit {
        println!(
            "  jump (suit)   takeoff {:.3} s, landing {:.3} s, quality {:.2}",
            j.takeoff_s, j.landing_s, j.quality
        );
    }
    println!(
        "  activity      {:.2}-{:.2} s on the suit clock: {} frames at 100 Hz",
        r.activity.start_s, r.activity.stop_s, r.frames
    );
    for m in &r.missing {
        println!(
            "  missing       {} insole {:.2}-{:.2} s ({} frames)",
            m.side, m.start_s, m.stop_s, m.frames
        );
    }
    for n in &r.notes {
        println!("  note          {n}");
    }
    Ok(())
}
