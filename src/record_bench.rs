//! `underfoot bench record`: the recorder under a lab's worst day, suits and
//! insole pairs from the simulator on loopback, every one a device of the
//! session: losses, the recorder's CPU, receive-to-disk latency, bytes per
//! minute.

use std::fmt::Write as _;
use std::net::{SocketAddr, UdpSocket};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use anyhow::{Context, Result, ensure};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use tokio::sync::watch;
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::recorder::Recorder;
use underfoot_acquisition::status::LiveStatus;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};

/// Emitter threads are named with this prefix, so that the recorder's own
/// CPU can be told from theirs.
const EMITTER: &str = "emit";

fn free_port() -> Result<u16> {
    Ok(UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// CPU seconds of this process's threads, split into (emitters, the rest).
fn thread_cpu_seconds() -> Option<(f64, f64)> {
    let (mut emit, mut rest) = (0.0, 0.0);
    for t in std::fs::read_dir("/proc/self/task").ok()? {
        let t = t.ok()?.path();
        let comm = std::fs::read_to_string(t.join("comm")).unwrap_or_default();
        let Ok(stat) = std::fs::read_to_string(t.join("stat")) else {
            continue;
        };
        let Some((_, tail)) = stat.rsplit_once(')') else {
            continue;
        };
        let f: Vec<&str> = tail.split_whitespace().collect();
        let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
        if comm.starts_with(EMITTER) {
            emit += ticks / 100.0;
        } else {
            rest += ticks / 100.0;
        }
    }
    Some((emit, rest))
}

pub fn run(suits: usize, pairs: usize, seconds: f64) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let subject = random_subject(&mut rng, "S1");
    let take = Arc::new(Take::new(
        &subject,
        "bench",
        &TakeConfig::new(Activity::Walk, seconds + 10.0),
        1,
    ));
    let mut devices = String::new();
    let mut suit_ports = Vec::new();
    let mut pair_ports = Vec::new();
    for k in 0..suits {
        let p = free_port()?;
        suit_ports.push(p);
        writeln!(
            devices,
            "[[device]]\nname = \"suit{k}\"\nkind = \"mvn\"\nport = {p}\naddress = \"127.0.0.1\"\n"
        )?;
    }
    for k in 0..pairs {
        let p = free_port()?;
        pair_ports.push(p);
        writeln!(
            devices,
            "[[device]]\nname = \"insoles{k}\"\nkind = \"opengo\"\nport = {p}\naddress = \"127.0.0.1\"\n"
        )?;
    }
    let s = &subject.subject;
    let text = format!(
        "[subject]\nid = \"S1\"\nweight_kg = {}\nheight_m = {}\nshoe_length_cm = {}\ninsole_size = {}\n\n[output]\ndir = \"{}\"\nflush_ms = 250\n\n{devices}",
        s.weight_kg,
        s.height_cm / 100.0,
        s.shoe_length_cm,
        s.insole_size,
        dir.path().display()
    );
    let cfg = SessionConfig::parse(&text, "bench.toml")?;
    let mut rec = Recorder::open(cfg, text)?;
    let stop = Arc::new(AtomicBool::new(false));
    let mut emitters = Vec::new();
    let start_emitters = Instant::now() + Duration::from_millis(500);
    for (k, p) in suit_ports.iter().enumerate() {
        let (take, stop) = (take.clone(), stop.clone());
        let to: SocketAddr = format!("127.0.0.1:{p}").parse()?;
        emitters.push(
            std::thread::Builder::new()
                .name(format!("{EMITTER} suit{k}"))
                .spawn(move || {
                    std::thread::sleep(start_emitters.saturating_duration_since(Instant::now()));
                    let mut c = MvnEmitterConfig::new(to);
                    c.seconds = Some(seconds);
                    emit_mvn(&take, &c, &stop).map(|r| r.datagrams)
                })?,
        );
    }
    for (k, p) in pair_ports.iter().enumerate() {
        let (take, stop) = (take.clone(), stop.clone());
        let to: SocketAddr = format!("127.0.0.1:{p}").parse()?;
        emitters.push(
            std::thread::Builder::new()
                .name(format!("{EMITTER} pair{k}"))
                .spawn(move || {
                    std::thread::sleep(start_emitters.saturating_duration_since(Instant::now()));
                    let mut c = OpenGoEmitterConfig::new(to);
                    c.seconds = Some(seconds);
                    emit_opengo(&take, &c, &stop).map(|r| r.datagrams)
                })?,
        );
    }
    let (_stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("bench"));
    let cpu0 = thread_cpu_seconds();
    let wall = Instant::now();
    // The insoles stream from the app's (late) start: record until their last.
    let og0 = take.opengo().time_s.first().copied().unwrap_or(0.0);
    let late_s = take.schedule.app.to_suit(og0).max(0.0);
    let duration = Duration::from_secs_f64(seconds + late_s + 1.5);
    let rt = crate::listen::runtime()?;
    let (outcome, _) = rt.block_on(rec.record_take("bench", Some(duration), stop_rx, status_tx))?;
    let wall_s = wall.elapsed().as_secs_f64();
    let cpu1 = thread_cpu_seconds();
    stop.store(true, Ordering::Relaxed);
    let mut sent = 0;
    for e in emitters {
        sent += e
            .join()
            .map_err(|_| anyhow::anyhow!("an emitter panicked"))?
            .context("emitter")?;
    }
    // The simulated app skips a time stamp now and then, as the real one
    // does: those rows were never sent and count as lost.
    let export = take.opengo();
    let t0 = export.time_s.first().copied().unwrap_or(0.0);
    let emitted: Vec<f64> = export
        .time_s
        .iter()
        .copied()
        .take_while(|t| t - t0 < seconds)
        .collect();
    let skipped = emitted
        .last()
        .map_or(0, |l| ((l - t0) * 100.0).round() as u64 + 1 - emitted.len() as u64);
    let e = &outcome.entry;
    let received: u64 = e.devices.iter().map(|d| d.raw_records).sum();
    let lost: u64 = e.devices.iter().map(|d| d.lost).sum();
    let malformed: u64 = e.devices.iter().map(|d| d.malformed).sum();
    println!(
        "{suits} suits (240 Hz, MXTP02 + MXTP25 + 12/13) and {pairs} insole pairs ({} insoles, 100 Hz) recorded for {seconds:.0} s on loopback:",
        2 * pairs
    );
    println!(
        "  {received} of {sent} datagrams logged; lost {lost} (the {} rows the simulated app skipped), malformed {malformed}; {} flushes",
        skipped * pairs as u64,
        outcome.flushes
    );
    println!(
        "  receive-to-disk (fsync) latency: p50 {:.1} ms, p99 {:.1} ms (flush period 250 ms)",
        outcome.latency.quantile(0.5).unwrap_or(f64::NAN),
        outcome.latency.quantile(0.99).unwrap_or(f64::NAN)
    );
    println!(
        "  written: {:.1} MB per minute (zstd, raw + JSON samples), {:.0} datagrams/s",
        outcome.bytes as f64 / 1e6 / (wall_s / 60.0),
        received as f64 / wall_s
    );
    if let (Some((e0, r0)), Some((e1, r1))) = (cpu0, cpu1) {
        println!(
            "  CPU: recorder {:.0} % of one core, emitters {:.0} %",
            100.0 * (r1 - r0) / wall_s,
            100.0 * (e1 - e0) / wall_s
        );
    }
    ensure!(received == sent, "{} datagrams were not logged", sent - received);
    ensure!(
        lost == skipped * pairs as u64 && malformed == 0,
        "losses on loopback beyond the {} rows the simulated app skipped",
        skipped * pairs as u64
    );
    Ok(())
}
