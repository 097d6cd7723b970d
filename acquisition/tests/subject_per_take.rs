//! The subject of a take, from the recorder to the dataset: takes recorded
//! with the minimal session config of docs/recording.md (no sex, age or arm
//! span) export with those cells empty and build with a warning; a subject
//! changed in the config between two takes applies to the next take, and each
//! take exports its own.

use std::net::{SocketAddr, UdpSocket};
use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread;
use std::time::Duration;

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::export::{ExportOptions, export_session, export_take};
use underfoot_acquisition::manifest::{Manifest, TakeStatus};
use underfoot_acquisition::recorder::Recorder;
use underfoot_acquisition::status::LiveStatus;
use underfoot_dataset::Dataset;
use underfoot_dataset::build::{BuildOptions, Outcome, build};
use underfoot_drivers::subject::Sex;
use underfoot_drivers::underpressure::read_subjects;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};

use crate::record::{loopback_socket, runtime};

const HEADER: &str = "Id,Gender,Age,Height,Shoe Length,Arm Length,Weight,Insoles Size\n";

/// The minimal session config of docs/recording.md, as written there (its
/// first TOML block), with the ports of sockets bound here in place of its
/// own.
fn readme_config(suit_port: u16, insole_port: u16) -> String {
    let page =
        std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"), "/../docs/recording.md"))
            .expect("docs/recording.md in the workspace");
    let section = &page[page
        .find("## The session config")
        .expect("a session config section")..];
    let start = section.find("```toml\n").expect("a TOML block") + "```toml\n".len();
    let text = &section[start..start + section[start..].find("```").expect("its end")];
    assert!(
        text.contains("port = 9763") && text.contains("port = 8888"),
        "{text}"
    );
    text.replace("port = 9763", &format!("port = {suit_port}"))
        .replace("port = 8888", &format!("port = {insole_port}"))
}

fn sim_take(seconds: f64) -> Take {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    let subject = random_subject(&mut rng, "S1");
    Take::new(
        &subject,
        "walk_1",
        &TakeConfig::new(Activity::Walk, seconds),
        7,
    )
}

/// The suit's and the insoles' sockets, bound on loopback for the whole
/// test (each recorder gets copies), and their ports.
struct Sockets {
    suit: UdpSocket,
    insoles: UdpSocket,
    ports: (u16, u16),
}

impl Sockets {
    fn bind() -> Sockets {
        let ((suit, suit_port), (insoles, insole_port)) = (loopback_socket(), loopback_socket());
        Sockets {
            suit,
            insoles,
            ports: (suit_port, insole_port),
        }
    }
}

/// Writes `text` as `<dir>/session.toml` and opens a recorder on it, as
/// `underfoot record --config` does: each call reads the config again. The
/// devices listen on copies of `sockets` (the config names their ports).
fn open(dir: &Path, text: &str, sockets: &Sockets) -> Recorder {
    let path = dir.join("session.toml");
    std::fs::write(&path, text).unwrap();
    let mut rec = Recorder::open(SessionConfig::load(&path).unwrap(), text.to_string()).unwrap();
    rec.set_udp_socket("suit", sockets.suit.try_clone().unwrap());
    rec.set_udp_socket("insoles", sockets.insoles.try_clone().unwrap());
    rec
}

/// Records take `name` from the simulator's suit and insoles on loopback,
/// until both have sent their last datagram.
fn record(rec: &mut Recorder, name: &str, seconds: f64, ports: (u16, u16)) {
    let stop = Arc::new(AtomicBool::new(false));
    let (s1, s2) = (stop.clone(), stop.clone());
    let suit = thread::spawn(move || {
        thread::sleep(Duration::from_millis(400));
        let to: SocketAddr = format!("127.0.0.1:{}", ports.0).parse().unwrap();
        emit_mvn(&sim_take(seconds), &MvnEmitterConfig::new(to), &s1).unwrap()
    });
    let insoles = thread::spawn(move || {
        thread::sleep(Duration::from_millis(400));
        let to: SocketAddr = format!("127.0.0.1:{}", ports.1).parse().unwrap();
        emit_opengo(&sim_take(seconds), &OpenGoEmitterConfig::new(to), &s2).unwrap()
    });
    let (stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("s"));
    let watcher = thread::spawn(move || {
        suit.join().unwrap();
        insoles.join().unwrap();
        thread::sleep(Duration::from_millis(300));
        stop_tx.send(true).unwrap();
    });
    let (outcome, _) = runtime()
        .block_on(rec.record_take(
            name,
            Some(Duration::from_secs_f64(seconds + 30.0)),
            stop_rx,
            status_tx,
        ))
        .unwrap();
    stop.store(true, Ordering::Relaxed);
    watcher.join().unwrap();
    assert!(outcome.error.is_none(), "{:?}", outcome.error);
    assert_eq!(outcome.entry.status, TakeStatus::Complete);
}

fn session_dir(config_dir: &Path) -> PathBuf {
    config_dir.join("sessions/2026-12-15")
}

#[test]
fn a_take_of_the_readme_minimal_config_exports_with_empty_cells_and_builds_with_a_warning() {
    let dir = tempfile::tempdir().unwrap();
    let sockets = Sockets::bind();
    let ports = sockets.ports;
    let mut rec = open(dir.path(), &readme_config(ports.0, ports.1), &sockets);
    record(&mut rec, "walk_1", 4.0, ports);
    let session = session_dir(dir.path());
    let raw = dir.path().join("raw");
    let x = export_take(&session, "walk_1", &raw, &ExportOptions::default())
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(x.subject, "S1");
    // The config's subject, its unknown cells empty.
    assert_eq!(
        std::fs::read_to_string(raw.join("subjects.csv")).unwrap(),
        format!("{HEADER}S1,,,178,27,,72.5,7\n")
    );
    assert!(
        x.notes
            .iter()
            .any(|n| n.contains("S1 has no sex, age_years, arm_span_cm")),
        "{:?}",
        x.notes
    );

    let out = dir.path().join("dataset");
    let reports = build(&raw, &out, &BuildOptions::default(), &mut |_, _, _| {})
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(reports.len(), 1);
    assert!(
        matches!(reports[0].outcome, Outcome::Built { .. }),
        "{:?}",
        reports[0].outcome
    );
    assert!(
        reports[0]
            .warnings
            .iter()
            .any(|w| w.contains("subject S1 has no sex, age_years, arm_span_cm")),
        "{:?}",
        reports[0].warnings
    );
    let d = Dataset::open(&out).unwrap();
    let s1 = d.subject("S1").unwrap();
    assert_eq!((&s1.sex, s1.age_years, s1.arm_span_cm), (&None, None, None));
    assert_eq!((s1.weight_kg, s1.insole_size), (72.5, 7));
}

#[test]
fn a_subject_changed_between_two_takes_applies_to_the_next_and_each_exports_its_own() {
    let dir = tempfile::tempdir().unwrap();
    let sockets = Sockets::bind();
    let ports = sockets.ports;
    let minimal = readme_config(ports.0, ports.1);
    let mut rec = open(dir.path(), &minimal, &sockets);
    record(&mut rec, "walk_1", 2.0, ports);
    drop(rec);
    // The operator completes the subject (and weighs again) before the next
    // take; the first take keeps the subject it was recorded with.
    let full = minimal.replace(
        "weight_kg = 72.5",
        "weight_kg = 74.0\nsex = \"F\"\nage_years = 31\narm_span_cm = 176.0",
    );
    assert_ne!(full, minimal);
    let mut rec = open(dir.path(), &full, &sockets);
    record(&mut rec, "walk_2", 2.0, ports);
    drop(rec);

    let session = session_dir(dir.path());
    let m = Manifest::load(&session).unwrap();
    let first = m.take("walk_1").unwrap().subject.clone().unwrap();
    let second = m.take("walk_2").unwrap().subject.clone().unwrap();
    assert_eq!((first.weight_kg, first.sex.as_deref()), (72.5, None));
    assert_eq!((second.weight_kg, second.sex.as_deref()), (74.0, Some("F")));

    let export = |take: &str, out: &Path| {
        export_take(&session, take, out, &ExportOptions::default())
            .unwrap_or_else(|e| panic!("{take}: {e}"))
    };
    let (out_1, out_2) = (dir.path().join("raw_1"), dir.path().join("raw_2"));
    export("walk_1", &out_1);
    export("walk_2", &out_2);
    assert_eq!(
        std::fs::read_to_string(out_1.join("subjects.csv")).unwrap(),
        format!("{HEADER}S1,,,178,27,,72.5,7\n")
    );
    assert_eq!(
        std::fs::read_to_string(out_2.join("subjects.csv")).unwrap(),
        format!("{HEADER}S1,F,31,178,27,176,74,7\n")
    );

    // Both into one raw folder (one row per subject): the row follows the
    // take exported last, the known fields are not emptied again, and the
    // change is said.
    let x = export("walk_1", &out_2);
    let row = &read_subjects(out_2.join("subjects.csv")).unwrap()[0];
    assert_eq!(row.weight_kg, 72.5);
    assert_eq!(
        (row.sex, row.age_years, row.arm_span_cm),
        (Some(Sex::Female), Some(31), Some(176.0))
    );
    assert!(
        x.notes
            .iter()
            .any(|n| n.contains("row changed") && n.contains("weight_kg 74 -> 72.5")),
        "{:?}",
        x.notes
    );

    // The whole session as build input is refused before anything is
    // written: one of its takes would be built with the other's weight.
    let all = dir.path().join("raw_all");
    let e = export_session(&session, &all, &ExportOptions::default()).unwrap_err();
    assert!(
        e.to_string()
            .contains("subject S1's takes disagree on weight_kg (walk_1 72.5, walk_2 74)"),
        "{e}"
    );
    assert!(!all.exists());

    // A manifest written before subjects were recorded per take: each take's
    // log still holds the subject it was recorded with.
    let path = session.join("session.json");
    let mut v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(&path).unwrap()).unwrap();
    for t in v["takes"].as_array_mut().unwrap() {
        t.as_object_mut().unwrap().remove("subject");
    }
    std::fs::write(&path, serde_json::to_string_pretty(&v).unwrap()).unwrap();
    let out_3 = dir.path().join("raw_3");
    let x = export("walk_2", &out_3);
    assert_eq!(
        std::fs::read_to_string(out_3.join("subjects.csv")).unwrap(),
        format!("{HEADER}S1,F,31,178,27,176,74,7\n")
    );
    assert!(
        x.notes.iter().any(|n| n.contains("the take log's subject")),
        "{:?}",
        x.notes
    );
}
