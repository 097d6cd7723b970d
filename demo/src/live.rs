//! The demo's live take: the simulator's suit and insoles stream a take on
//! loopback, the recorder records it as a lab would, and the take is
//! exported into the raw layout beside the simulated ones.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::time::Duration;

use underfoot_acquisition::config::{DeviceKind, SubjectConfig};
use underfoot_acquisition::export::{ExportOptions, ExportSummary, export_take};
use underfoot_acquisition::loopback::{self, LoopbackSession, Sender, TakeLimits};
use underfoot_acquisition::manifest::TakeEntry;
use underfoot_sim::stream::opengo::rows_skipped;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, SimSubject, Take, TakeConfig};

use crate::DemoError;

/// What the report shows of the live take.
#[derive(Debug)]
pub struct LiveTake {
    pub entry: TakeEntry,
    pub export: ExportSummary,
    pub session: PathBuf,
    pub bytes: u64,
    pub latency_p99_ms: Option<f64>,
    pub jumps_confirmed: usize,
    /// Time stamps the simulated app skipped (never sent, counted as lost).
    pub skipped_by_app: u64,
}

/// The first `walk_<k>` the subject does not have yet in `raw`.
fn take_name(raw: &Path, subject: &str) -> String {
    (1..)
        .map(|k| format!("walk_{k}"))
        .find(|n| {
            !raw.join(subject)
                .join("xsens.mvnx")
                .join(format!("{n}.mvnx"))
                .exists()
        })
        .expect("some k is free")
}

/// Records a walking take of `subject` live into `<dir>/sessions/demo` and
/// exports it into `raw`, with its truth for the sync table.
pub fn record(
    dir: &Path,
    raw: &Path,
    subject: &SimSubject,
    seconds: f64,
    seed: u64,
) -> Result<LiveTake, DemoError> {
    let session = dir.join("sessions").join("demo");
    let acq = |source| DemoError::Live {
        session: session.clone(),
        source: Box::new(source),
    };
    let name = take_name(raw, &subject.subject.id);
    let take = Arc::new(Take::new(
        subject,
        &name,
        &TakeConfig::new(Activity::Walk, seconds),
        seed,
    ));
    let s = &subject.subject;
    let devices = [
        ("suit".to_string(), DeviceKind::Mvn),
        ("insoles".to_string(), DeviceKind::OpenGo),
    ];
    let mut rec = LoopbackSession::bind(
        SubjectConfig::from_subject(s),
        session.clone(),
        &devices,
        "The demo's live take: the simulator's suit and insoles on loopback.",
    )
    .and_then(|s| s.open())
    .map_err(acq)?;
    // The take ends half a second after the last datagram.
    let limits = TakeLimits {
        tail: Duration::from_millis(500),
        limit: Duration::from_secs_f64(take.duration_s() + 30.0),
    };
    let rt = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .map_err(|source| DemoError::Runtime { source })?;
    let recorded = rt
        .block_on(loopback::record(&mut rec, &name, senders(&take), limits))
        .map_err(acq)?;
    let outcome = recorded.outcome;
    if let Some(e) = outcome.error {
        return Err(acq(e));
    }
    for device in ["suit", "insoles"] {
        let sent = recorded
            .sent
            .iter()
            .find(|(n, _)| n == device)
            .map_or(0, |x| x.1);
        let d = outcome.entry.devices.iter().find(|x| x.name == device);
        let logged = d.map_or(0, |x| x.raw_records);
        if logged != sent {
            return Err(DemoError::LiveLoss {
                take: name,
                device: device.into(),
                logged,
                sent,
            });
        }
    }
    let export = export_take(&session, &name, raw, &ExportOptions::default()).map_err(acq)?;
    write_truth(raw, &s.id, &name, &take)?;
    Ok(LiveTake {
        entry: outcome.entry,
        export,
        session,
        bytes: outcome.bytes,
        latency_p99_ms: outcome.latency.quantile(0.99),
        jumps_confirmed: recorded.status.jumps_confirmed.len(),
        // The simulated app skips a time stamp now and then, as the real one does.
        skipped_by_app: rows_skipped(&take.opengo(), None),
    })
}

/// The simulator's suit and insoles streaming `take`, each returning the
/// datagrams it sent.
fn senders(take: &Arc<Take>) -> Vec<Sender<u64>> {
    let (suit, insoles) = (take.clone(), take.clone());
    vec![
        Sender {
            device: "suit".into(),
            send: Box::new(move |to, stop| {
                emit_mvn(&suit, &MvnEmitterConfig::new(to), &stop)
                    .map(|r| r.datagrams)
                    .map_err(|e| e.to_string())
            }),
        },
        Sender {
            device: "insoles".into(),
            send: Box::new(move |to, stop| {
                emit_opengo(&insoles, &OpenGoEmitterConfig::new(to), &stop)
                    .map(|r| r.datagrams)
                    .map_err(|e| e.to_string())
            }),
        },
    ]
}

/// The simulator's truth of the take, for the sync table's error column.
fn write_truth(raw: &Path, subject: &str, name: &str, take: &Take) -> Result<(), DemoError> {
    let files = underfoot_sim::truth::FilesTruth {
        mvnx: format!("{subject}/xsens.mvnx/{name}.mvnx"),
        opengo: format!("{subject}/moticon.txt/{name}.txt"),
        frames: String::new(),
    };
    let folder = raw.join(subject).join("truth");
    let path = folder.join(format!("{name}.json"));
    let json = serde_json::to_vec_pretty(&take.truth(files)).map_err(|source| DemoError::Json {
        path: path.clone(),
        source,
    })?;
    std::fs::create_dir_all(&folder)
        .and_then(|()| std::fs::write(&path, json))
        .map_err(|source| DemoError::LiveTruth { path, source })
}

/// The report's section on the live take: how it was recorded and what was lost.
pub fn section(live: &LiveTake) -> String {
    let e = &live.entry;
    let mut md = format!(
        "\n## The live take\n\n`{}` of {} was recorded live from the simulator's suit (MVN UDP) and insoles (OpenGo UDP) on loopback by `underfoot record`'s recorder into `{}` ({} bytes of MCAP, receive-to-disk p99 {:.1} ms), exported with `export-take` ({} suit frames at {:.0} Hz, {} insole rows) and built with the simulated takes; its sync is in the table above. Sync jumps confirmed live: {}. The insoles' `lost` counts the {} time stamp(s) the simulated app skipped (never sent).\n\n| device | kind | received | lost | malformed | raw records | gaps |\n|---|---|---|---|---|---|---|\n",
        e.name,
        live.export.subject,
        live.session.join(&e.file).display(),
        live.bytes,
        live.latency_p99_ms.unwrap_or(f64::NAN),
        live.export.suit_frames,
        live.export.suit_rate_hz,
        live.export.insole_rows,
        live.jumps_confirmed,
        live.skipped_by_app,
    );
    for d in &e.devices {
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {} |",
            d.name,
            d.kind,
            d.received,
            d.lost,
            d.malformed,
            d.raw_records,
            d.gaps.len()
        );
    }
    md
}
