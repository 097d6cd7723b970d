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

/// Emitter threads are named with this prefix (each measures its own CPU,
/// so that the recorder's can be told from theirs).
const EMITTER: &str = "emit";

/// CPU seconds of the calling thread so far.
fn this_thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/stat")
        .ok()
        .and_then(|stat| {
            let f: Vec<String> = stat
                .rsplit_once(')')?
                .1
                .split_whitespace()
                .map(String::from)
                .collect();
            Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
        })
        .unwrap_or(0.0)
}

fn free_port() -> Result<u16> {
    Ok(UdpSocket::bind("127.0.0.1:0")?.local_addr()?.port())
}

/// CPU seconds of this whole process so far, exited threads included.
fn process_cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let f: Vec<&str> = stat.rsplit_once(')')?.1.split_whitespace().collect();
    Some((f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?) / 100.0)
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
                    emit_mvn(&take, &c, &stop).map(|r| (r.datagrams, this_thread_cpu_seconds()))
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
                    emit_opengo(&take, &c, &stop).map(|r| (r.datagrams, this_thread_cpu_seconds()))
                })?,
        );
    }
    let (_stop_tx, stop_rx) = watch::channel(false);
    let (status_tx, _status_rx) = watch::channel(LiveStatus::idle("bench"));
    let cpu0 = process_cpu_seconds();
    let wall = Instant::now();
    // The insoles stream from the app's (late) start: record until their last.
    let og0 = take.opengo().time_s.first().copied().unwrap_or(0.0);
    let late_s = take.schedule.app.to_suit(og0).max(0.0);
    let duration = Duration::from_secs_f64(seconds + late_s + 1.5);
    let rt = crate::listen::runtime()?;
    let (outcome, _) = rt.block_on(rec.record_take("bench", Some(duration), stop_rx, status_tx))?;
    let wall_s = wall.elapsed().as_secs_f64();
    let cpu1 = process_cpu_seconds();
    stop.store(true, Ordering::Relaxed);
    let (mut sent, mut emit_cpu) = (0, 0.0);
    for e in emitters {
        let (n, cpu) = e
            .join()
            .map_err(|_| anyhow::anyhow!("an emitter panicked"))?
            .context("emitter")?;
        sent += n;
        emit_cpu += cpu;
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
    let skipped = emitted.last().map_or(0, |l| {
        ((l - t0) * 100.0).round() as u64 + 1 - emitted.len() as u64
    });
    let e = &outcome.entry;
    let received: u64 = e.devices.iter().map(|d| d.raw_records).sum();
    let lost: u64 = e.devices.iter().map(|d| d.lost).sum();
    let malformed: u64 = e.devices.iter().map(|d| d.malformed).sum();
    // A device that has not started yet, or has already ended, is silent
    // too: only gaps between its first and its last datagram are stalls.
    let gaps: usize = e.devices.iter().map(|d| d.gaps.len()).sum();
    let end_s = wall_s;
    let interior: usize = e
        .devices
        .iter()
        .flat_map(|d| &d.gaps)
        .filter(|g| g.start_s > 0.0 && g.stop_s.is_some_and(|t| t < end_s - 0.2))
        .count();
    println!(
        "{suits} suits (240 Hz, MXTP02 + MXTP25 + 12/13) and {pairs} insole pairs ({} insoles, 100 Hz) recorded for {seconds:.0} s on loopback:",
        2 * pairs
    );
    println!(
        "  {received} of {sent} datagrams logged; lost {lost} (the {} rows the simulated app skipped), malformed {malformed}; {interior} stalls ({gaps} gaps with the devices' starts and ends); {} flushes",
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
    // The process's CPU less what each emitter thread measured of itself.
    if let (Some(c0), Some(c1)) = (cpu0, cpu1) {
        println!(
            "  CPU: recorder {:.0} % of one core (the simulated devices, apart: {:.0} %)",
            100.0 * (c1 - c0 - emit_cpu) / wall_s,
            100.0 * emit_cpu / wall_s
        );
    }
    ensure!(
        interior == 0,
        "{interior} stalls: a streaming device was taken for silent"
    );
    ensure!(
        received == sent,
        "{} datagrams were not logged",
        sent - received
    );
    ensure!(
        lost == skipped * pairs as u64 && malformed == 0,
        "losses on loopback beyond the {} rows the simulated app skipped",
        skipped * pairs as u64
    );
    Ok(())
}
