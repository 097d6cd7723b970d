//! The demo's live take: the simulator's suit and insoles stream a take on
//! loopback, the recorder records it as a lab would, and the take is
//! exported into the raw layout beside the simulated ones.

use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::{Context, Result, anyhow};
use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::export::{ExportOptions, ExportSummary, export_take};
use underfoot_acquisition::manifest::TakeEntry;
use underfoot_acquisition::recorder::Recorder;
use underfoot_acquisition::status::LiveStatus;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, SimSubject, Take, TakeConfig};

/// What the report shows of the live take.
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

fn free_port() -> Result<u16> {
    Ok(UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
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
) -> Result<LiveTake> {
    let session = dir.join("sessions").join("demo");
    let name = take_name(raw, &subject.subject.id);
    let take = Arc::new(Take::new(
        subject,
        &name,
        &TakeConfig::new(Activity::Walk, seconds),
        seed,
    ));
    let (suit_port, insole_port) = (free_port()?, free_port()?);
    let s = &subject.subject;
    // The subject's optional keys, only those known (the config refuses an
    // empty sex).
    let known: String = [
        s.sex.map(|x| format!("sex = \"{}\"\n", x.code())),
        s.age_years.map(|a| format!("age_years = {a}\n")),
        s.arm_span_cm.map(|a| format!("arm_span_cm = {a}\n")),
    ]
    .into_iter()
    .flatten()
    .collect();
    let text = format!(
        r#"# The demo's live take: the simulator's suit and insoles on loopback.
[subject]
id = "{}"
weight_kg = {}
height_m = {}
shoe_length_cm = {}
insole_size = {}
{known}
[output]
dir = "{}"
flush_ms = 250

[[device]]
name = "suit"
kind = "mvn"
transport = "udp"
port = {suit_port}
address = "127.0.0.1"

[[device]]
name = "insoles"
kind = "opengo"
port = {insole_port}
address = "127.0.0.1"
"#,
        s.id,
        s.weight_kg,
        s.height_cm / 100.0,
        s.shoe_length_cm,
        s.insole_size,
        session.display()
    );
    let cfg = SessionConfig::parse(&text, "the demo's live session")?;
    let mut rec = Recorder::open(cfg, text)?;
    let stop = Arc::new(AtomicBool::new(false));
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, status_rx) = watch::channel(LiveStatus::idle("demo"));
    // Both emitters start together, as devices streaming one take; the take
    // ends half a second after the last datagram.
    let emitters = {
        let (take, stop) = (take.clone(), stop.clone());
        std::thread::spawn(move || -> Result<(u64, u64)> {
            std::thread::sleep(Duration::from_millis(500));
            let to = |p: u16| -> SocketAddr { SocketAddr::from(([127, 0, 0, 1], p)) };
            let (t2, s2) = (take.clone(), stop.clone());
            let insoles = std::thread::spawn(move || {
                emit_opengo(&t2, &OpenGoEmitterConfig::new(to(insole_port)), &s2)
            });
            let suit = emit_mvn(&take, &MvnEmitterConfig::new(to(suit_port)), &stop)?;
            let insoles = insoles
                .join()
                .map_err(|_| anyhow!("the insole emitter panicked"))??;
            std::thread::sleep(Duration::from_millis(500));
            let _ = stop_tx.send(true);
            Ok((suit.datagrams, insoles.datagrams))
        })
    };
    let limit = Duration::from_secs_f64(take.duration_s() + 30.0);
    let rt = crate::listen::runtime()?;
    let (outcome, _) = rt.block_on(rec.record_take(&name, Some(limit), stop_rx, status_tx))?;
    stop.store(true, Ordering::Relaxed);
    let (suit_sent, insoles_sent) = emitters
        .join()
        .map_err(|_| anyhow!("the emitters panicked"))??;
    if let Some(e) = outcome.error {
        return Err(e).context("recording the live take");
    }
    let export = export_take(&session, &name, raw, &ExportOptions::default())?;
    // The simulator's truth of the take, for the sync table's error column.
    let files = underfoot_sim::truth::FilesTruth {
        mvnx: format!("{}/xsens.mvnx/{name}.mvnx", s.id),
        opengo: format!("{}/moticon.txt/{name}.txt", s.id),
        frames: String::new(),
    };
    let truth_path = raw.join(&s.id).join("truth").join(format!("{name}.json"));
    std::fs::create_dir_all(truth_path.parent().expect("has a folder"))?;
    std::fs::write(&truth_path, serde_json::to_vec_pretty(&take.truth(files))?)?;
    let logged = |d: &str| {
        outcome
            .entry
            .devices
            .iter()
            .find(|x| x.name == d)
            .map_or(0, |x| x.raw_records)
    };
    anyhow::ensure!(
        logged("suit") == suit_sent && logged("insoles") == insoles_sent,
        "the live take logged {} of {suit_sent} suit and {} of {insoles_sent} insole datagrams",
        logged("suit"),
        logged("insoles")
    );
    let jumps_confirmed = status_rx.borrow().jumps_confirmed.len();
    // The simulated app skips a time stamp now and then, as the real one does.
    let export_truth = take.opengo();
    let skipped_by_app = match (export_truth.time_s.first(), export_truth.time_s.last()) {
        (Some(a), Some(b)) => {
            (((b - a) * 100.0).round() as u64 + 1).saturating_sub(export_truth.rows() as u64)
        }
        _ => 0,
    };
    Ok(LiveTake {
        entry: outcome.entry,
        export,
        session,
        bytes: outcome.bytes,
        latency_p99_ms: outcome.latency.quantile(0.99),
        jumps_confirmed,
        skipped_by_app,
    })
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
