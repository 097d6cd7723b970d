//! `underfoot sync`: align one take's MVNX and OpenGo text export.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_drivers::underpressure::{read_sync, write_sync};
use underfoot_sync::{
    InsoleTrack, MotionTrack, SyncOptions, SyncResult, check_quality, spans_of, sync_take,
    sync_with_spans, write_aligned,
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

fn align(args: &SyncArgs) -> Result<(SyncResult, MotionTrack, [InsoleTrack; 2])> {
    let (motion, insoles) = underfoot_sync::open_take(&args.mvnx, &args.text)?;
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
    if args.json {
        println!("{}", serde_json::to_string_pretty(r)?);
    } else {
        print!("{r}");
    }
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
