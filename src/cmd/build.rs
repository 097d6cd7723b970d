//! `underfoot build`: a dataset from the UnderPressure raw layout.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};
use underfoot_acquisition::export::{
    ExportOptions, SessionExportLines, TemporaryExport, export_session_for_build,
};
use underfoot_acquisition::manifest::MANIFEST_FILE;
use underfoot_dataset::build::{
    BuildOptions, Existing, FolderChanges, Outcome, Tally, build_dataset,
};
use underfoot_drivers::opengo::gaps::GapFill;

#[derive(Args)]
pub struct BuildArgs {
    /// The raw layout (subjects.csv and S<n>/{xsens.mvnx,moticon.txt,sync.csv}),
    /// or a recorded session folder (with session.json): its complete and
    /// recovered takes are exported into a temporary folder first (the
    /// session is not written to; info.json's raw_input names it).
    pub raw: PathBuf,
    /// The dataset folder to write: absent or empty, or a dataset built before
    /// from the same raw folder (or a copy of it: the same subjects.csv and
    /// take list), which is updated in place: unchanged takes are kept, take
    /// files the new take list lacks are deleted. A dataset of another raw
    /// folder is refused unless --overwrite or --update; a non-empty folder
    /// that is not a dataset is always refused.
    #[arg(long)]
    pub out: PathBuf,
    /// Replace the dataset in --out whole, whatever it was built from: the new
    /// one is built beside it and renamed into place, so a killed build
    /// leaves the old dataset or the new one, never a mix.
    #[arg(long, conflicts_with = "update")]
    pub overwrite: bool,
    /// Rebuild the dataset in --out in place even if it was built from another
    /// raw folder: only takes of the same raw input whose sources are
    /// unchanged are kept, the take files the new take list lacks are deleted.
    #[arg(long)]
    pub update: bool,
    /// Worker threads (0: one per core).
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Fill insole gaps by `linear` interpolation with edges replicated
    /// (UnderPressure) or with the `previous` sample (Moticon's library).
    #[arg(long, value_enum, default_value_t = GapFill::Linear)]
    pub gap_fill: GapFill,
}

/// A bar over takes (build, the demo's and `sim`'s simulation): the take
/// at hand in its message.
pub fn take_bar_style() -> ProgressStyle {
    ProgressStyle::with_template("{bar:30} {pos}/{len} takes  {msg}  [{elapsed_precise} < {eta}]")
        .expect("valid template")
}

/// A session's complete and recovered takes exported to a temporary raw
/// folder, what was exported printed; `None` for a raw folder.
fn session_export(path: &Path) -> Result<Option<TemporaryExport>> {
    if !path.join(MANIFEST_FILE).exists() {
        return Ok(None);
    }
    let temporary = export_session_for_build(path, &ExportOptions::default())?;
    print!(
        "{}",
        SessionExportLines {
            session: path,
            export: &temporary.export
        }
    );
    Ok(Some(temporary))
}

pub fn run(args: BuildArgs) -> Result<()> {
    // Dropped (deleted) once the build has read it.
    let export = session_export(&args.raw)?;
    let raw = export.as_ref().map_or(args.raw.as_path(), |e| e.raw_dir());
    let options = BuildOptions {
        jobs: args.jobs,
        gap_fill: args.gap_fill,
        existing: if args.overwrite {
            Existing::Overwrite
        } else if args.update {
            Existing::Update
        } else {
            Existing::SameInput
        },
        session: export.as_ref().map(|e| e.session.clone()),
        ..BuildOptions::default()
    };
    let bar = ProgressBar::new(0).with_style(take_bar_style());
    let start = Instant::now();
    let result = build_dataset(raw, &args.out, &options, &mut |r, done, total| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
        bar.set_message(format!("{}/{}", r.subject, r.take));
        if let Outcome::Failed(e) = &r.outcome {
            bar.println(format!("failed: {}/{}: {e}", r.subject, r.take));
        }
        for w in &r.warnings {
            bar.println(format!("warning: {}/{}: {w}", r.subject, r.take));
        }
    });
    bar.finish_and_clear();
    let done = result?;
    let t = Tally::of(&done.reports);
    println!(
        "dataset {}: {t}; {:.1} s",
        args.out.display(),
        start.elapsed().as_secs_f64()
    );
    print!(
        "{}",
        FolderChanges {
            built: &done,
            out: &args.out
        }
    );
    if t.failed > 0 {
        bail!("{} of {} takes failed", t.failed, done.reports.len());
    }
    Ok(())
}
