//! A capture session on disk: subjects and their takes in the UnderPressure raw
//! layout, plus the truth beside them.
//!
//! ```text
//! DIR/subjects.csv
//! DIR/S<n>/xsens.mvnx/<take>.mvnx     MVNX 4, 240 Hz (or 60: random sensor models), calibration frames first
//! DIR/S<n>/moticon.txt/<take>.txt     OpenGo text export, both insoles
//! DIR/S<n>/truth/<take>.json          clocks, artefacts, spans (TakeTruth)
//! DIR/S<n>/truth/<take>.csv           100 Hz truth frames (TruthFrame)
//! ```

use std::fs::{self, File};
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::mpsc;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use thiserror::Error;
use underfoot_drivers::opengo::{Decimals, write_opengo_to};
use underfoot_drivers::underpressure::{write_subjects_to, write_sync_to};

use crate::activity::Activity;
use crate::anthropometry::{SimSubject, random_subject};
use crate::clock::ClockConfig;
use crate::insole::InsoleNoise;
use crate::sensor::SensorModels;
use crate::take::{Take, TakeConfig};
use crate::truth::{FilesTruth, TruthFrame};

#[derive(Clone, Debug, PartialEq)]
pub struct SessionConfig {
    pub subjects: usize,
    pub activities: Vec<Activity>,
    /// Activity seconds per take.
    pub seconds: f64,
    pub seed: u64,
    pub derivatives: bool,
    /// Also write `S<n>/sync.csv/<take>.csv` with the true spans of the activity
    /// (UnderPressure's manual alignment format).
    pub sync_csv: bool,
    pub clock: ClockConfig,
    pub noise: InsoleNoise,
    /// The fixed sensor model or one drawn per take (recorded in its truth).
    pub sensors: SensorModels,
}

impl SessionConfig {
    pub fn new(subjects: usize, activities: Vec<Activity>, seconds: f64, seed: u64) -> Self {
        SessionConfig {
            subjects,
            activities,
            seconds,
            seed,
            derivatives: true,
            sync_csv: false,
            clock: ClockConfig::default(),
            noise: InsoleNoise::default(),
            sensors: SensorModels::Fixed,
        }
    }

    pub fn take_config(&self, activity: Activity) -> TakeConfig {
        TakeConfig {
            clock: self.clock.clone(),
            noise: self.noise.clone(),
            derivatives: self.derivatives,
            sensors: self.sensors,
            ..TakeConfig::new(activity, self.seconds)
        }
    }
}

#[derive(Debug, Error)]
#[error("cannot write {}", path.display())]
pub struct SimError {
    pub path: PathBuf,
    #[source]
    pub source: io::Error,
}

fn at(path: &Path) -> impl FnOnce(io::Error) -> SimError + '_ {
    move |source| SimError {
        path: path.to_path_buf(),
        source,
    }
}

/// The subjects of a session: the same seed gives the same people.
pub fn session_subjects(count: usize, seed: u64) -> Vec<SimSubject> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    (1..=count)
        .map(|i| random_subject(&mut rng, &format!("S{i}")))
        .collect()
}

/// The seed of one take, independent of how many takes come before it in other
/// subjects, so that adding subjects does not change existing takes.
pub fn take_seed(seed: u64, subject: usize, take: usize) -> u64 {
    // SplitMix64 finaliser over the three numbers.
    let mut z = seed
        .wrapping_add((subject as u64 + 1).wrapping_mul(0x9E37_79B9_7F4A_7C15))
        .wrapping_add((take as u64 + 1).wrapping_mul(0xD1B5_4A32_D192_ED03));
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// Progress of a session, reported after each take.
#[derive(Clone, Debug)]
pub struct Progress {
    pub takes_done: usize,
    pub takes_total: usize,
    pub last_take: String,
    /// Suit seconds simulated so far.
    pub seconds_done: f64,
}

/// What a session wrote.
#[derive(Clone, Debug, Default)]
pub struct SessionSummary {
    pub takes: Vec<TakeSummary>,
}

impl SessionSummary {
    /// Seconds recorded over every take (jumps and quiet standing included).
    pub fn recorded_s(&self) -> f64 {
        self.takes.iter().map(|t| t.seconds).sum()
    }

    /// Bytes of every take's MVNX file.
    pub fn mvnx_bytes(&self) -> u64 {
        self.takes.iter().map(|t| t.mvnx_bytes).sum()
    }

    /// Bytes of every take's OpenGo text export.
    pub fn text_bytes(&self) -> u64 {
        self.takes.iter().map(|t| t.text_bytes).sum()
    }
}

#[derive(Clone, Debug)]
pub struct TakeSummary {
    pub subject: String,
    pub take: String,
    pub seconds: f64,
    pub mvnx_bytes: u64,
    pub text_bytes: u64,
}

/// Writes a whole session under `dir`, takes in parallel on a pool of `jobs`
/// threads (0: one per core). Files are written under a temporary name and renamed when
/// complete, so an interrupted run leaves no half file. The bytes do not depend
/// on `jobs`: every take has its own seed.
pub fn simulate_session(
    cfg: &SessionConfig,
    dir: &Path,
    jobs: usize,
    progress: &mut dyn FnMut(&Progress),
) -> Result<SessionSummary, SimError> {
    fs::create_dir_all(dir).map_err(at(dir))?;
    let subjects = session_subjects(cfg.subjects, cfg.seed);
    let people: Vec<_> = subjects.iter().map(|s| s.subject.clone()).collect();
    let csv = dir.join("subjects.csv");
    atomic_write(&csv, |out| write_subjects_to(out, &people))?;
    let names = take_names(&cfg.activities);
    let mut work = Vec::new();
    for (si, subject) in subjects.iter().enumerate() {
        let base = dir.join(&subject.subject.id);
        for sub in ["xsens.mvnx", "moticon.txt", "truth", "sync.csv"] {
            if sub == "sync.csv" && !cfg.sync_csv {
                continue;
            }
            let d = base.join(sub);
            fs::create_dir_all(&d).map_err(at(&d))?;
        }
        for ti in 0..names.len() {
            work.push((si, ti));
        }
    }
    let total = work.len();
    let jobs = if jobs == 0 {
        std::thread::available_parallelism().map_or(1, |n| n.get())
    } else {
        jobs
    }
    .clamp(1, total.max(1));
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .map_err(|e| at(dir)(io::Error::other(e)))?;
    let stop = AtomicBool::new(false);
    let (tx, rx) = mpsc::channel::<(usize, Result<TakeSummary, SimError>)>();
    let mut results: Vec<Option<TakeSummary>> = vec![None; total];
    let mut first_error = None;
    // The caller's thread reports progress while the pool writes the takes.
    pool.in_place_scope(|scope| {
        for (i, &(si, ti)) in work.iter().enumerate() {
            let tx = tx.clone();
            let (stop, subjects, names) = (&stop, &subjects, &names);
            scope.spawn(move |_| {
                if stop.load(Ordering::Relaxed) {
                    return;
                }
                let activity = cfg.activities[ti];
                let take = Take::new(
                    &subjects[si],
                    &names[ti],
                    &cfg.take_config(activity),
                    take_seed(cfg.seed, si, ti),
                );
                // The receiver outlives the scope, so a send cannot fail.
                let _ = tx.send((i, write_take(&take, dir, cfg.sync_csv)));
            });
        }
        drop(tx);
        let mut done = 0;
        let mut seconds_done = 0.0;
        for (i, result) in rx.iter() {
            match result {
                Ok(t) => {
                    done += 1;
                    seconds_done += t.seconds;
                    progress(&Progress {
                        takes_done: done,
                        takes_total: total,
                        last_take: format!("{}/{}", t.subject, t.take),
                        seconds_done,
                    });
                    results[i] = Some(t);
                }
                Err(e) => {
                    // Stop handing out work; finish what is running.
                    stop.store(true, Ordering::Relaxed);
                    first_error.get_or_insert(e);
                }
            }
        }
    });
    if let Some(e) = first_error {
        return Err(e);
    }
    Ok(SessionSummary {
        takes: results.into_iter().flatten().collect(),
    })
}

/// Take names of an activity list: `<activity>_<k>`, counting repeats.
pub fn take_names(activities: &[Activity]) -> Vec<String> {
    let mut names = Vec::with_capacity(activities.len());
    for (i, a) in activities.iter().enumerate() {
        let k = activities[..=i].iter().filter(|b| *b == a).count();
        names.push(format!("{}_{k}", a.name()));
    }
    names
}

/// Writes one take's files under the session folder `dir` (with `sync_csv`, its
/// true `sync.csv` too).
pub fn write_take(take: &Take, dir: &Path, sync_csv: bool) -> Result<TakeSummary, SimError> {
    let id = &take.subject.subject.id;
    let rel = |sub: &str, ext: &str| format!("{id}/{sub}/{}.{ext}", take.name);
    let files = FilesTruth {
        mvnx: rel("xsens.mvnx", "mvnx"),
        opengo: rel("moticon.txt", "txt"),
        frames: rel("truth", "csv"),
    };
    let mvnx = dir.join(&files.mvnx);
    atomic_write(&mvnx, |out| take.write_mvnx(out).map(|_| ()))?;
    let text = dir.join(&files.opengo);
    let export = take.opengo();
    atomic_write(&text, |out| {
        write_opengo_to(out, &export, Decimals::Moticon)
    })?;
    let frames = dir.join(&files.frames);
    let truth_frames = take.truth_frames();
    atomic_write(&frames, |out| TruthFrame::write_csv(out, &truth_frames))?;
    if sync_csv {
        let path = dir.join(rel("sync.csv", "csv"));
        let spans = take.true_sync_spans();
        atomic_write(&path, |out| write_sync_to(out, &spans))?;
    }
    let json = dir.join(rel("truth", "json"));
    let truth = take.truth(files);
    atomic_write(&json, |out| {
        serde_json::to_writer_pretty(&mut *out, &truth).map_err(io::Error::other)?;
        writeln!(out)
    })?;
    let size = |p: &Path| fs::metadata(p).map(|m| m.len()).unwrap_or(0);
    Ok(TakeSummary {
        subject: id.clone(),
        take: take.name.clone(),
        seconds: take.duration_s(),
        mvnx_bytes: size(&mvnx),
        text_bytes: size(&text),
    })
}

fn atomic_write(
    path: &Path,
    write: impl FnOnce(&mut BufWriter<File>) -> io::Result<()>,
) -> Result<(), SimError> {
    let mut part = path.as_os_str().to_owned();
    part.push(".part");
    let part = PathBuf::from(part);
    let file = File::create(&part).map_err(at(&part))?;
    let mut out = BufWriter::with_capacity(1 << 20, file);
    write(&mut out).map_err(at(&part))?;
    out.flush().map_err(at(&part))?;
    drop(out);
    fs::rename(&part, path).map_err(at(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_summary_totals_its_takes() {
        let take = |seconds, mvnx_bytes, text_bytes| TakeSummary {
            subject: "S1".into(),
            take: "walk".into(),
            seconds,
            mvnx_bytes,
            text_bytes,
        };
        let summary = SessionSummary {
            takes: vec![take(40.5, 1_000, 300), take(19.5, 2_500, 200)],
        };
        assert_eq!(summary.recorded_s(), 60.0);
        assert_eq!(summary.mvnx_bytes(), 3_500);
        assert_eq!(summary.text_bytes(), 500);
        assert_eq!(SessionSummary::default().recorded_s(), 0.0);
    }
}
