//! Building a dataset from the UnderPressure raw layout: every take synchronised,
//! derived and written as Parquet, in parallel, incrementally, failures reported
//! and the build going on.

use std::collections::{BTreeSet, HashMap};
use std::path::{Path, PathBuf};
use std::sync::{Arc, mpsc};

use arrow_array::{ArrayRef, Float64Array, Int64Array, StringArray, UInt32Array};
use arrow_schema::Field;
use parquet::file::properties::WriterProperties;
use serde::Serialize;
use serde::de::DeserializeOwned;
use underfoot_drivers::Subject;
use underfoot_drivers::opengo::gaps::GapFill;
use underfoot_drivers::underpressure::{read_subjects, read_sync};
use underfoot_sync::{MotionTrack, SyncOptions, open_take, sync_take, sync_with_spans};

use crate::contact::ContactParams;
use crate::error::DatasetError;
use crate::layout;
use crate::split::{SplitPlan, Splits, plan_splits, read_splits, write_splits};
use crate::take::{
    SCHEMA_VERSION, SourceFile, TakeMetadata, UNITS, cell_areas_source, derive, segment_names,
    write_take,
};
use crate::take_metadata::{self, TakeFooter};

mod out_folder;
mod summary;
use out_folder::Target;
pub use out_folder::{Existing, RawInput};
pub use summary::FolderChanges;

#[derive(Clone, Debug)]
pub struct BuildOptions {
    /// Worker threads (0: one per core).
    pub jobs: usize,
    pub sync: SyncOptions,
    pub contact: ContactParams,
    /// Fraction of the subjects (the last ones by id) held out as the test split.
    pub test_fraction: f64,
    /// How insole gaps the sync left are filled (linear with edges replicated,
    /// UnderPressure's convention, by default).
    pub gap_fill: GapFill,
    /// What to do with a dataset already in the out folder (by default: update
    /// one of the same raw input, refuse any other).
    pub existing: Existing,
    /// The recorded session the raw folder was exported from (a temporary
    /// export, gone after the build): recorded as the raw input's `session`.
    pub session: Option<PathBuf>,
}

impl Default for BuildOptions {
    fn default() -> Self {
        BuildOptions {
            jobs: 0,
            sync: SyncOptions::default(),
            contact: ContactParams::default(),
            test_fraction: 0.3,
            gap_fill: GapFill::Linear,
            existing: Existing::default(),
            session: None,
        }
    }
}

/// What happened to one take.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Built {
        frames: usize,
    },
    /// Its sources have not changed since it was built.
    Unchanged {
        frames: usize,
    },
    Failed(String),
}

#[derive(Clone, Debug)]
pub struct TakeReport {
    pub subject: String,
    pub take: String,
    pub path: String,
    pub outcome: Outcome,
    /// What was built with less than the sources promise (a take without a
    /// calibration pose has no skeleton offsets), each naming the file.
    pub warnings: Vec<String>,
}

struct Job {
    subject: Subject,
    take: String,
    mvnx: PathBuf,
    text: PathBuf,
    sync_csv: Option<PathBuf>,
    out: PathBuf,
}

fn io(path: &Path) -> impl Fn(std::io::Error) -> DatasetError + '_ {
    move |e| DatasetError::Io {
        path: path.display().to_string(),
        source: e,
    }
}

/// The activity of a take name: the name without a trailing `_<number>`.
pub fn activity_of(take: &str) -> &str {
    match take.rsplit_once('_') {
        Some((head, tail)) if !tail.is_empty() && tail.chars().all(|c| c.is_ascii_digit()) => head,
        _ => take,
    }
}

/// How a build treated its out folder.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Written {
    /// The folder was absent or empty.
    New,
    /// A dataset updated in place: of the same raw input, or (`--update`) of another.
    Updated { same_input: bool },
    /// A dataset replaced whole (`--overwrite`).
    Replaced,
}

/// What a build did.
#[derive(Clone, Debug)]
pub struct Built {
    pub reports: Vec<TakeReport>,
    pub written: Written,
    /// Take files of the dataset there before that the new take list lacks
    /// (relative to the dataset folder), deleted.
    pub removed: Vec<String>,
    pub raw_input: RawInput,
}

/// A build's takes by outcome, and the frames (100 Hz) of those the dataset holds.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Tally {
    pub built: usize,
    pub unchanged: usize,
    pub failed: usize,
    pub frames: usize,
}

impl Tally {
    pub fn of(reports: &[TakeReport]) -> Tally {
        let mut t = Tally::default();
        for r in reports {
            match r.outcome {
                Outcome::Built { frames } => {
                    t.built += 1;
                    t.frames += frames;
                }
                Outcome::Unchanged { frames } => {
                    t.unchanged += 1;
                    t.frames += frames;
                }
                Outcome::Failed(_) => t.failed += 1,
            }
        }
        t
    }

    /// The dataset's length in minutes at 100 Hz.
    pub fn minutes(&self) -> f64 {
        self.frames as f64 / 6000.0
    }
}

/// Builds `out` from the raw layout under `raw`; `progress` hears of every take.
pub fn build(
    raw: &Path,
    out: &Path,
    options: &BuildOptions,
    progress: &mut dyn FnMut(&TakeReport, usize, usize),
) -> Result<Vec<TakeReport>, DatasetError> {
    Ok(build_dataset(raw, out, options, progress)?.reports)
}

/// Builds `out` from the raw layout under `raw`, as [`build`], saying how the
/// out folder was treated. A folder holding a dataset of another raw input is
/// refused unless `options.existing` says otherwise; a build in which no take
/// is built is an error and leaves the folder as it found it.
pub fn build_dataset(
    raw: &Path,
    out: &Path,
    options: &BuildOptions,
    progress: &mut dyn FnMut(&TakeReport, usize, usize),
) -> Result<Built, DatasetError> {
    let subjects_csv = raw.join("subjects.csv");
    if !raw.is_dir() {
        // The OS's word for it, once ("No such file or directory").
        let e = std::fs::read_dir(raw).err().unwrap_or_else(|| {
            std::io::Error::new(std::io::ErrorKind::NotADirectory, "not a folder")
        });
        return Err(io(raw)(e));
    }
    if !subjects_csv.is_file() {
        return Err(DatasetError::NotRaw {
            path: raw.display().to_string(),
        });
    }
    let subjects = read_subjects(&subjects_csv).map_err(|source| DatasetError::Layout {
        path: subjects_csv.display().to_string(),
        source: Box::new(source),
    })?;
    // Canonical, so that the recorded sources and the raw input's identity do
    // not depend on the working folder or on how the path was spelled.
    let raw = std::fs::canonicalize(raw).map_err(io(raw))?;
    let listed = list_jobs(&raw, out, &subjects);
    let names: Vec<(String, String)> = listed
        .iter()
        .map(|j| (j.subject.id.clone(), j.take.clone()))
        .collect();
    let mut input = RawInput::of(&raw, &subjects_csv, &names)?;
    input.session = options.session.as_ref().map(|s| s.display().to_string());
    out_folder::recover(out)?;
    let target = out_folder::decide(out, &input, options.existing)?;
    let existed = out.exists();
    let dir = match target {
        Target::Replace => out_folder::staging(out)?,
        Target::Fresh | Target::InPlace { .. } => out.to_path_buf(),
    };
    std::fs::create_dir_all(&dir).map_err(io(&dir))?;
    // Written first, removed last: a build killed in between is known as one
    // (validate says so) and the next build of this input goes on from it.
    out_folder::mark_building(&dir, &input)?;
    let jobs = if dir == out {
        listed
    } else {
        list_jobs(&raw, &dir, &subjects)
    };
    for j in &jobs {
        let d = j.out.parent().expect("has a folder");
        std::fs::create_dir_all(d).map_err(io(d))?;
    }
    let reports = run_jobs(&jobs, &dir, options, progress)?;
    if !reports
        .iter()
        .any(|r| !matches!(r.outcome, Outcome::Failed(_)))
    {
        undo(&dir, out, target, existed);
        return Err(no_take_built(&raw, &reports));
    }
    let same_input = matches!(target, Target::InPlace { same_input: true });
    write_tables(&dir, &subjects, &reports, options, &input, same_input)?;
    let listed: BTreeSet<PathBuf> = reports
        .iter()
        .filter(|r| !matches!(r.outcome, Outcome::Failed(_)))
        .map(|r| PathBuf::from(&r.path))
        .collect();
    // Nothing else under data/: pyarrow reads every file there as part of the
    // dataset, and a take that failed this time must not keep its old file.
    let removed = out_folder::remove_unlisted(&dir, &listed)?;
    out_folder::unmark_building(&dir)?;
    let written = match target {
        Target::Fresh => Written::New,
        Target::InPlace { same_input } => Written::Updated { same_input },
        Target::Replace => {
            out_folder::swap_in(&dir, out)?;
            Written::Replaced
        }
    };
    Ok(Built {
        reports,
        written,
        removed,
        raw_input: input,
    })
}

/// Leaves the out folder as the build found it, where no take was built: a
/// new folder's files gone, a dataset updated in place untouched (no take
/// file was written: every take failed, and failed takes write nothing).
fn undo(dir: &Path, out: &Path, target: Target, existed: bool) {
    // Best effort: the error the caller returns is the build's, not this.
    match target {
        Target::Replace => {
            let _ = std::fs::remove_dir_all(dir);
        }
        Target::Fresh => {
            let _ = std::fs::remove_dir_all(out.join(layout::DATA));
            let _ = out_folder::unmark_building(out);
            if !existed {
                let _ = std::fs::remove_dir(out);
            }
        }
        Target::InPlace { .. } => {
            let _ = out_folder::unmark_building(out);
        }
    }
}

/// The error of a build in which no take was built, with the first failure.
fn no_take_built(raw: &Path, reports: &[TakeReport]) -> DatasetError {
    let what = match reports.iter().find_map(|r| match &r.outcome {
        Outcome::Failed(why) => Some((r, why)),
        _ => None,
    }) {
        Some((r, why)) => format!(
            "all {} takes failed (the first, {}/{}: {why})",
            reports.len(),
            r.subject,
            r.take
        ),
        None => "it has no take (S<n>/xsens.mvnx/<take>.mvnx with S<n>/moticon.txt/<take>.txt, for a subject of subjects.csv)".into(),
    };
    DatasetError::NoTakeBuilt {
        raw: raw.display().to_string(),
        what,
    }
}

/// Every take of the raw layout, subject by subject, takes in name order.
fn list_jobs(raw: &Path, out: &Path, subjects: &[Subject]) -> Vec<Job> {
    let mut jobs = Vec::new();
    for subject in subjects {
        let dir = raw.join(&subject.id).join("xsens.mvnx");
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        let mut names: Vec<String> = entries
            .filter_map(|e| e.ok())
            .filter_map(|e| {
                let p = e.path();
                if p.extension()? != "mvnx" {
                    return None;
                }
                Some(p.file_stem()?.to_string_lossy().into_owned())
            })
            .collect();
        names.sort();
        for take in names {
            let base = raw.join(&subject.id);
            let sync_csv = base.join("sync.csv").join(format!("{take}.csv"));
            jobs.push(Job {
                subject: subject.clone(),
                mvnx: base.join("xsens.mvnx").join(format!("{take}.mvnx")),
                text: base.join("moticon.txt").join(format!("{take}.txt")),
                sync_csv: sync_csv.exists().then_some(sync_csv),
                out: out.join(layout::take_file(&subject.id, &take)),
                take,
            });
        }
    }
    jobs
}

/// Builds every job on `options.jobs` threads, takes started in list order;
/// `progress` hears of each as it ends, on the calling thread. The reports come
/// back in list order.
fn run_jobs(
    jobs: &[Job],
    out: &Path,
    options: &BuildOptions,
    progress: &mut dyn FnMut(&TakeReport, usize, usize),
) -> Result<Vec<TakeReport>, DatasetError> {
    let total = jobs.len();
    let threads = if options.jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        options.jobs
    }
    .clamp(1, total.max(1));
    // A pool of our own: `options.jobs` bounds this build, whatever the global pool is.
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(threads)
        .build()
        .map_err(|e| DatasetError::Table {
            path: out.display().to_string(),
            source: Box::new(e),
        })?;
    let (tx, rx) = mpsc::channel::<(usize, TakeReport)>();
    let mut reports: Vec<Option<TakeReport>> = vec![None; total];
    // FIFO: the pool's threads take the jobs in list order, as a shared queue would.
    pool.in_place_scope_fifo(|scope| {
        for (i, job) in jobs.iter().enumerate() {
            let tx = tx.clone();
            scope.spawn_fifo(move |_| {
                // The receiver outlives the scope's jobs: a send cannot fail.
                let _ = tx.send((i, report_of(job, out, options)));
            });
        }
        drop(tx);
        let mut done = 0;
        for (i, report) in rx {
            done += 1;
            progress(&report, done, total);
            reports[i] = Some(report);
        }
    });
    Ok(reports.into_iter().flatten().collect())
}

/// Builds one take; a failure becomes its report's outcome.
fn report_of(job: &Job, out: &Path, options: &BuildOptions) -> TakeReport {
    let mut warnings: Vec<String> = subject_warning(&job.subject).into_iter().collect();
    let outcome = match build_take(job, options, &mut warnings) {
        Ok(o) => o,
        Err(e) => Outcome::Failed(e.to_string()),
    };
    TakeReport {
        subject: job.subject.id.clone(),
        take: job.take.clone(),
        path: job
            .out
            .strip_prefix(out)
            .unwrap_or(&job.out)
            .display()
            .to_string(),
        outcome,
        warnings,
    }
}

/// A warning naming the subject's fields that `subjects.csv` left empty (an
/// export of a take whose session config did not give them): the take builds,
/// and they are null in its metadata and in `subjects.parquet`.
fn subject_warning(subject: &Subject) -> Option<String> {
    let missing = subject.missing_fields();
    (!missing.is_empty()).then(|| {
        format!(
            "subjects.csv: subject {} has no {} (empty): null in the take's metadata and in subjects.parquet",
            subject.id,
            missing.join(", ")
        )
    })
}

/// The paths of the sources an existing take file records (none where it has
/// no metadata of ours).
pub(crate) fn recorded_source_paths(path: &Path) -> Vec<String> {
    take_metadata::read(path)
        .map(|m| m.sources.into_iter().map(|f| f.path).collect())
        .unwrap_or_default()
}

/// `value` read back from its JSON text, as the take file's metadata is, so
/// that the two compare equal when they were written from equal values
/// (serde_json's default float parsing need not give back the very float it
/// printed).
fn as_written<T: Serialize + DeserializeOwned>(value: &T) -> Option<T> {
    serde_json::from_str(&serde_json::to_string(value).ok()?).ok()
}

/// The frames of the take file of `job` if it was built from these very
/// `sources`, for this subject (`subjects.csv` gives the weight the vGRFs are
/// divided by) and with these parameters, by this schema: then it is kept.
fn unchanged(job: &Job, sources: &[SourceFile], options: &BuildOptions) -> Option<usize> {
    // A file of another schema may not parse: it is rebuilt like a changed one.
    let TakeFooter { metadata: m, rows } = take_metadata::read_footer(&job.out).ok()?;
    let same = m.schema_version == SCHEMA_VERSION
        && same_contents(&m.sources, sources)
        && m.subject == as_written(&job.subject)?
        && m.contact_params == as_written(&options.contact)?
        && m.gap_fill == gap_fill_name(options.gap_fill);
    same.then_some(rows)
}

/// The same files by content, wherever they are now: a copy of the raw
/// folder, or a session exported again to a new temporary folder, builds
/// the same take (as [`RawInput::same_as`] holds such a copy the same input).
fn same_contents(built: &[SourceFile], now: &[SourceFile]) -> bool {
    built.len() == now.len()
        && built
            .iter()
            .zip(now)
            .all(|(a, b)| a.bytes == b.bytes && a.sha256 == b.sha256)
}

/// How the metadata names a gap filling.
fn gap_fill_name(gap_fill: GapFill) -> &'static str {
    match gap_fill {
        GapFill::Linear => "linear, edges replicated",
        GapFill::Previous => "previous sample",
    }
}

fn build_take(
    job: &Job,
    options: &BuildOptions,
    warnings: &mut Vec<String>,
) -> Result<Outcome, DatasetError> {
    let mut sources = vec![SourceFile::of(&job.mvnx)?, SourceFile::of(&job.text)?];
    if let Some(s) = &job.sync_csv {
        sources.push(SourceFile::of(s)?);
    }
    if let Some(frames) = unchanged(job, &sources, options) {
        return Ok(Outcome::Unchanged { frames });
    }
    let name = job.mvnx.display().to_string();
    let fail = |source| DatasetError::Sync {
        path: name.clone(),
        source: Box::new(source),
    };
    let (motion, insoles) = open_take(&job.mvnx, &job.text).map_err(fail)?;
    let pair = [&insoles[0], &insoles[1]];
    let result = match &job.sync_csv {
        Some(path) => {
            let spans = read_sync(path).map_err(|source| DatasetError::Layout {
                path: path.display().to_string(),
                source: Box::new(source),
            })?;
            sync_with_spans(&job.take, &motion, pair, &spans, &options.sync)
        }
        None => sync_take(&job.take, &motion, pair, &options.sync),
    }
    .map_err(fail)?;
    // Measured somewhere in the aligned span: a row-filled insole is present
    // everywhere but may have measured nothing there.
    for ins in &result.take.insoles {
        if !ins.present.iter().zip(&ins.filled).any(|(p, f)| *p && !*f) {
            return Err(DatasetError::InsoleAbsent {
                path: job.text.display().to_string(),
                side: ins.side.name().to_string(),
            });
        }
    }
    let derived = derive(
        &result.take,
        &job.subject,
        &options.contact,
        options.gap_fill,
    )?;
    // The sync's read of the MVNX already holds its calibration: the file is
    // not opened a second time (where a failed re-read once left a take with
    // no skeleton and no word).
    let skeleton = motion_skeleton(&motion, &job.mvnx, warnings);
    let meta = TakeMetadata {
        schema_version: SCHEMA_VERSION,
        underfoot_version: env!("CARGO_PKG_VERSION"),
        subject: &job.subject,
        take: &job.take,
        activity: Some(activity_of(&job.take)),
        frame_rate_hz: result.take.rate_hz,
        units: UNITS.to_vec(),
        segments: segment_names(),
        skeleton_offsets_m: skeleton,
        sync: &result.report,
        contact_params: &options.contact,
        gap_fill: gap_fill_name(options.gap_fill),
        cell_areas: cell_areas_source(job.subject.insole_size),
        sources: &sources,
    };
    write_take(&job.out, &result.take, &derived, &meta)?;
    Ok(Outcome::Built {
        frames: result.take.frames(),
    })
}

/// The skeleton's rest offsets from the MVNX calibration; empty, with a
/// warning that names the file, where the file has no calibration pose.
fn motion_skeleton(motion: &MotionTrack, mvnx: &Path, warnings: &mut Vec<String>) -> Vec<[f32; 3]> {
    match &motion.skeleton {
        Some(s) => s.offsets_m.iter().map(|v| v.to_array()).collect(),
        None => {
            warnings.push(format!(
                "{}: no calibration pose (an identity frame, or a frame with orientations and positions): the take's skeleton_offsets_m is empty",
                mvnx.display()
            ));
            Vec::new()
        }
    }
}

#[derive(Serialize)]
struct Info<'a> {
    schema_version: u32,
    underfoot_version: &'static str,
    frame_rate_hz: f64,
    units: Vec<(&'static str, &'static str)>,
    segments: Vec<&'static str>,
    subjects: usize,
    takes: usize,
    frames: usize,
    failed: Vec<String>,
    contact_params: &'a ContactParams,
    splits: Vec<(String, String)>,
    validation_windows: usize,
    validation_window_frames: usize,
    /// What the dataset was built from: a later build of another raw input
    /// into this folder is refused unless told to update or overwrite it.
    raw_input: &'a RawInput,
}

/// Units of the columns of `subjects.parquet` and `takes.parquet` that have
/// one, written as each Arrow field's `unit` metadata (where pyarrow's
/// `schema.field(name).metadata` shows it).
pub const TABLE_UNITS: [(&str, &str); 7] = [
    ("age_years", "years"),
    ("height_cm", "cm"),
    ("shoe_length_cm", "cm"),
    ("arm_span_cm", "cm"),
    ("weight_kg", "kg"),
    ("frames", "frames at 100 Hz"),
    ("seconds", "s"),
];

/// The subjects' optional fields (an empty cell of `subjects.csv` is null):
/// nullable in every build, so that the schema does not depend on whether
/// some subject lacks them.
const NULLABLE_COLUMNS: [&str; 3] = ["sex", "age_years", "arm_span_cm"];

fn write_parquet(path: &Path, columns: Vec<(&str, ArrayRef)>) -> Result<(), DatasetError> {
    let fields = columns
        .iter()
        .map(|(n, a)| {
            let field = Field::new(*n, a.data_type().clone(), NULLABLE_COLUMNS.contains(n));
            match TABLE_UNITS.iter().find(|(c, _)| c == n) {
                Some((_, unit)) => {
                    field.with_metadata(HashMap::from([("unit".to_string(), unit.to_string())]))
                }
                None => field,
            }
        })
        .collect();
    let arrays = columns.into_iter().map(|c| c.1).collect();
    crate::table::write(path, fields, arrays, WriterProperties::default())
}

/// The tables beside the takes: subjects, takes, splits and `info.json`.
fn write_tables(
    out: &Path,
    subjects: &[Subject],
    reports: &[TakeReport],
    options: &BuildOptions,
    raw_input: &RawInput,
    same_input: bool,
) -> Result<(), DatasetError> {
    let ids: Vec<String> = subjects.iter().map(|s| s.id.clone()).collect();
    // A split chosen earlier (`underfoot split`) survives rebuilds of the
    // same raw input; another input's subjects S1, S2... are other people.
    let old = if same_input { read_splits(out)? } else { None };
    let plan = match old {
        Some(old) if old.plan.test_subjects.iter().all(|s| ids.contains(s)) => old.plan,
        _ => SplitPlan::last_fraction(&ids, options.test_fraction),
    };
    let ok: Vec<(&TakeReport, usize)> = reports
        .iter()
        .filter_map(|r| match r.outcome {
            Outcome::Built { frames } | Outcome::Unchanged { frames } => Some((r, frames)),
            Outcome::Failed(_) => None,
        })
        .collect();
    let built: Vec<(String, String, usize)> = ok
        .iter()
        .map(|(r, frames)| (r.subject.clone(), r.take.clone(), *frames))
        .collect();
    let splits = plan_splits(&ids, &built, &plan)?;
    write_subjects_table(out, subjects, &splits)?;
    write_takes_table(out, &ok, &splits)?;
    write_splits(out, &splits)?;
    write_info(out, subjects, reports, &ok, &splits, options, raw_input)
}

fn string_column(v: Vec<String>) -> ArrayRef {
    Arc::new(StringArray::from(v))
}

/// `subjects.parquet`: one row per subject of `subjects.csv`, with its split.
fn write_subjects_table(
    out: &Path,
    subjects: &[Subject],
    splits: &Splits,
) -> Result<(), DatasetError> {
    let cm_or_kg = |value: fn(&Subject) -> f32| -> ArrayRef {
        Arc::new(Float64Array::from(
            subjects
                .iter()
                .map(|x| f64::from(value(x)))
                .collect::<Vec<_>>(),
        ))
    };
    write_parquet(
        &out.join(layout::SUBJECTS),
        vec![
            (
                "id",
                string_column(subjects.iter().map(|x| x.id.clone()).collect()),
            ),
            (
                "sex",
                Arc::new(StringArray::from(
                    subjects
                        .iter()
                        .map(|x| x.sex.map(|s| s.code()))
                        .collect::<Vec<_>>(),
                )),
            ),
            (
                "age_years",
                Arc::new(UInt32Array::from(
                    subjects.iter().map(|x| x.age_years).collect::<Vec<_>>(),
                )),
            ),
            ("height_cm", cm_or_kg(|x| x.height_cm)),
            ("shoe_length_cm", cm_or_kg(|x| x.shoe_length_cm)),
            (
                "arm_span_cm",
                Arc::new(Float64Array::from(
                    subjects
                        .iter()
                        .map(|x| x.arm_span_cm.map(f64::from))
                        .collect::<Vec<_>>(),
                )),
            ),
            ("weight_kg", cm_or_kg(|x| x.weight_kg)),
            (
                "insole_size",
                Arc::new(UInt32Array::from(
                    subjects
                        .iter()
                        .map(|x| u32::from(x.insole_size))
                        .collect::<Vec<_>>(),
                )),
            ),
            (
                "split",
                string_column(
                    subjects
                        .iter()
                        .map(|x| splits.split_of(&x.id).to_string())
                        .collect(),
                ),
            ),
        ],
    )
}

/// `takes.parquet`: one row per built (or unchanged) take, with its frame count and split.
fn write_takes_table(
    out: &Path,
    ok: &[(&TakeReport, usize)],
    splits: &Splits,
) -> Result<(), DatasetError> {
    let strings = |value: &dyn Fn(&TakeReport) -> String| {
        string_column(ok.iter().map(|(r, _)| value(r)).collect())
    };
    write_parquet(
        &out.join(layout::TAKES),
        vec![
            ("subject", strings(&|r| r.subject.clone())),
            ("take", strings(&|r| r.take.clone())),
            ("activity", strings(&|r| activity_of(&r.take).to_string())),
            (
                "frames",
                Arc::new(Int64Array::from(
                    ok.iter().map(|(_, f)| *f as i64).collect::<Vec<_>>(),
                )),
            ),
            (
                "seconds",
                Arc::new(Float64Array::from(
                    ok.iter()
                        .map(|(_, f)| *f as f64 / 100.0)
                        .collect::<Vec<_>>(),
                )),
            ),
            ("path", strings(&|r| r.path.clone())),
            (
                "split",
                strings(&|r| splits.split_of(&r.subject).to_string()),
            ),
        ],
    )
}

/// `info.json`, written beside and renamed into place so that a reader never sees half of it.
fn write_info(
    out: &Path,
    subjects: &[Subject],
    reports: &[TakeReport],
    ok: &[(&TakeReport, usize)],
    splits: &Splits,
    options: &BuildOptions,
    raw_input: &RawInput,
) -> Result<(), DatasetError> {
    let info = Info {
        schema_version: SCHEMA_VERSION,
        underfoot_version: env!("CARGO_PKG_VERSION"),
        frame_rate_hz: 100.0,
        units: UNITS.to_vec(),
        segments: segment_names(),
        subjects: subjects.len(),
        takes: ok.len(),
        frames: ok.iter().map(|x| x.1).sum(),
        failed: reports
            .iter()
            .filter(|r| matches!(r.outcome, Outcome::Failed(_)))
            .map(|r| format!("{}/{}", r.subject, r.take))
            .collect(),
        contact_params: &options.contact,
        splits: subjects
            .iter()
            .map(|x| (x.id.clone(), splits.split_of(&x.id).to_string()))
            .collect(),
        validation_windows: splits.validation.len(),
        validation_window_frames: splits.plan.window,
        raw_input,
    };
    let path = out.join(layout::INFO);
    let text = serde_json::to_string_pretty(&info).map_err(|e| DatasetError::Parquet {
        path: path.display().to_string(),
        what: e.to_string(),
    })?;
    let part = path.with_extension("json.part");
    std::fs::write(&part, text + "\n").map_err(io(&part))?;
    std::fs::rename(&part, &path).map_err(io(&path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_tally_counts_takes_by_outcome_and_the_frames_kept() {
        let report = |outcome| TakeReport {
            subject: "S1".into(),
            take: "walk_1".into(),
            path: String::new(),
            outcome,
            warnings: Vec::new(),
        };
        let reports = [
            report(Outcome::Built { frames: 1200 }),
            report(Outcome::Unchanged { frames: 6000 }),
            report(Outcome::Failed("no jumps".into())),
            report(Outcome::Built { frames: 3 }),
        ];
        let t = Tally::of(&reports);
        assert_eq!(
            t,
            Tally {
                built: 2,
                unchanged: 1,
                failed: 1,
                frames: 7203
            }
        );
        assert_eq!(t.minutes(), 7203.0 / 6000.0);
        assert_eq!(Tally::of(&[]), Tally::default());
    }

    fn motion(skeleton: Option<underfoot_drivers::skeleton::Skeleton>) -> MotionTrack {
        MotionTrack {
            source: "walk.mvnx".into(),
            rate_hz: 240.0,
            t0_s: 0.0,
            orientations: Vec::new(),
            positions_m: Vec::new(),
            velocities: None,
            accelerations: None,
            centre_of_mass: None,
            filled: Vec::new(),
            skeleton,
        }
    }

    #[test]
    fn a_take_without_a_calibration_pose_says_so() {
        let mut warnings = Vec::new();
        let got = motion_skeleton(&motion(None), Path::new("S1/walk.mvnx"), &mut warnings);
        assert!(got.is_empty());
        assert_eq!(warnings.len(), 1);
        assert!(
            warnings[0].contains("S1/walk.mvnx") && warnings[0].contains("skeleton_offsets_m"),
            "{warnings:?}"
        );
        let mut offsets = [glam::Vec3::ZERO; underfoot_drivers::body::SEGMENT_COUNT];
        offsets[1] = glam::Vec3::new(0.0, 0.0, 0.1);
        let skeleton = underfoot_drivers::skeleton::Skeleton { offsets_m: offsets };
        let mut warnings = Vec::new();
        let got = motion_skeleton(&motion(Some(skeleton)), Path::new("w.mvnx"), &mut warnings);
        assert!(warnings.is_empty());
        assert_eq!(got.len(), underfoot_drivers::body::SEGMENT_COUNT);
        assert_eq!(got[1], [0.0, 0.0, 0.1]);
    }
}
