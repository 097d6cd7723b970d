//! `underfoot bench live`: parsing throughput of the live protocols on one
//! core, and many simulated devices received on loopback (loss and the
//! emitter-to-stream latency).

use std::hint::black_box;
use std::net::SocketAddr;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use anyhow::{Context, Result};
use underfoot_drivers::mvn_stream::{
    Body, Datagram, Encoder, Header, Message, MessageType, MvnReceiver, QuatItem, Transport,
};
use underfoot_drivers::opengo::{OpenGoReceiver, UdpLayout, UdpSample};
use underfoot_drivers::{Counters, HostClock};
use underfoot_sim::stream::opengo::export_row;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, Take, TakeConfig};

use crate::listen::runtime;

fn take(seconds: f64) -> Result<Take> {
    let subject = underfoot_sim::session::session_subjects(1, 3)
        .into_iter()
        .next()
        .context("no simulated subject")?;
    Ok(Take::new(
        &subject,
        "bench",
        &TakeConfig::new(Activity::Walk, seconds),
        3,
    ))
}

/// Datagrams per second through `f`, best of three runs of `n`.
fn rate(n: u64, mut f: impl FnMut() -> u64) -> f64 {
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        let mut acc = 0u64;
        for _ in 0..n {
            acc = acc.wrapping_add(f());
        }
        black_box(acc);
        best = best.min(t.elapsed().as_secs_f64());
    }
    n as f64 / best
}

fn parsing(n: u64) -> Result<()> {
    let items: Vec<QuatItem> = (1..=23)
        .map(|id| QuatItem {
            segment_id: id,
            position_m: [0.1 * id as f32, 0.5, 1.0],
            orientation_wxyz: [0.5, 0.5, -0.5, 0.5],
        })
        .collect();
    let mut h = Header::new(MessageType::PoseQuaternion, 1, 0);
    h.body_segments = 23;
    let mut dgram = Vec::new();
    Encoder::new().encode(&h, &Body::PoseQuaternion(items), 1400, |d| {
        dgram = d.to_vec()
    })?;
    let views = rate(n, || {
        let d = Datagram::parse(black_box(&dgram)).expect("valid");
        let Ok(Message::PoseQuaternion(items)) = d.message() else {
            return 0;
        };
        items.map(|i| i.position_m[2].to_bits() as u64).sum::<u64>()
    });
    let owned = rate(n / 4, || {
        let d = Datagram::parse(black_box(&dgram)).expect("valid");
        match d.message().expect("valid").to_body() {
            Body::PoseQuaternion(v) => v.len() as u64,
            _ => 0,
        }
    });
    println!(
        "MXTP02 (760 B, 23 segments), one core: {:.2} M datagrams/s decoded in place ({:.0} MB/s), {:.2} M/s into owned samples",
        views / 1e6,
        views * dgram.len() as f64 / 1e6,
        owned / 1e6
    );
    let take = take(10.0)?;
    let export = take.opengo();
    let layout = UdpLayout::all_channels();
    let mut text = Vec::new();
    layout.write_datagram(&export_row(&export, export.rows() / 2), &mut text);
    let mut s = UdpSample::missing();
    let opengo = rate(n / 8, || {
        layout
            .parse_datagram(black_box(&text), &mut s)
            .expect("valid");
        s.left.total_force_n.to_bits() as u64
    });
    println!(
        "OpenGo text datagram ({} B, 51 values), one core: {:.2} M datagrams/s",
        text.len(),
        opengo / 1e6
    );
    Ok(())
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// What a receiver saw: counters and the latency of every sample (ms) from
/// when the emitter's pace made it due.
struct Seen {
    counters: Counters,
    /// (receive UTC ns, device time s) per sample.
    arrivals: Vec<(i64, f64)>,
}

async fn receive_mvn(mut rx: MvnReceiver, done: Arc<AtomicBool>) -> Result<Seen> {
    let mut arrivals = Vec::new();
    loop {
        match tokio::time::timeout(std::time::Duration::from_millis(500), rx.next()).await {
            Ok(p) => {
                let p = p?;
                if p.sample.header.message_type == MessageType::PoseQuaternion {
                    arrivals.push((
                        p.stamp.utc_ns,
                        f64::from(p.sample.header.time_code_ms) / 1000.0,
                    ));
                }
            }
            Err(_) if done.load(std::sync::atomic::Ordering::Relaxed) => break,
            Err(_) => {}
        }
    }
    Ok(Seen {
        counters: rx.counters(),
        arrivals,
    })
}

async fn receive_opengo(mut rx: OpenGoReceiver, done: Arc<AtomicBool>) -> Result<Seen> {
    let mut arrivals = Vec::new();
    loop {
        match tokio::time::timeout(std::time::Duration::from_millis(500), rx.next()).await {
            Ok(s) => {
                let s = s?;
                arrivals.push((s.stamp.utc_ns, s.sample.time_s));
            }
            Err(_) if done.load(std::sync::atomic::Ordering::Relaxed) => break,
            Err(_) => {}
        }
    }
    Ok(Seen {
        counters: rx.counters(),
        arrivals,
    })
}

fn latencies_ms(seen: &Seen, start_utc_ns: i64, t0: f64) -> Vec<f64> {
    seen.arrivals
        .iter()
        .map(|&(utc, t)| (utc - start_utc_ns) as f64 / 1e6 - (t - t0) * 1000.0)
        .collect()
}

fn receiving(suits: usize, pairs: usize, seconds: f64) -> Result<()> {
    let take = Arc::new(take(seconds + 10.0)?);
    let t0 = take.opengo().time_s.first().copied().unwrap_or(0.0);
    let any: SocketAddr = "127.0.0.1:0".parse()?;
    runtime()?.block_on(async move {
        let clock = HostClock::new();
        let mvn_rx = MvnReceiver::bind(any, Transport::Udp, clock).await?;
        let og_rx = OpenGoReceiver::bind(any, UdpLayout::all_channels(), 100.0, clock).await?;
        let mut mcfg = MvnEmitterConfig::new(mvn_rx.local_addr());
        mcfg.senders = suits;
        mcfg.seconds = Some(seconds);
        let mut ocfg = OpenGoEmitterConfig::new(og_rx.local_addr()?);
        ocfg.senders = pairs;
        ocfg.seconds = Some(seconds);
        let done = Arc::new(AtomicBool::new(false));
        let stop = Arc::new(AtomicBool::new(false));
        let cpu0 = cpu_seconds();
        let wall = Instant::now();
        let (tm, to) = (take.clone(), take.clone());
        let (sm, so) = (stop.clone(), stop.clone());
        let mvn = std::thread::spawn(move || emit_mvn(&tm, &mcfg, &sm));
        let og = std::thread::spawn(move || emit_opengo(&to, &ocfg, &so));
        let rm = tokio::spawn(receive_mvn(mvn_rx, done.clone()));
        let ro = tokio::spawn(receive_opengo(og_rx, done.clone()));
        let mvn_report = tokio::task::spawn_blocking(move || mvn.join()).await?.map_err(|_| anyhow::anyhow!("MVN emitter panicked"))??;
        let og_report = tokio::task::spawn_blocking(move || og.join()).await?.map_err(|_| anyhow::anyhow!("OpenGo emitter panicked"))??;
        done.store(true, std::sync::atomic::Ordering::Relaxed);
        let (m, o) = (rm.await??, ro.await??);
        let wall_s = wall.elapsed().as_secs_f64() - 0.5;
        let cpu = cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
        let expected_poses = mvn_report.samples * suits as u64;
        let expected_rows = og_report.samples * pairs as u64;
        let mut lm = latencies_ms(&m, mvn_report.start_utc_ns, 0.0);
        let mut lo = latencies_ms(&o, og_report.start_utc_ns, t0);
        println!(
            "{suits} suits at 240 Hz (MXTP02 + MXTP25) and {pairs} insole pairs at 100 Hz on loopback for {seconds:.0} s:"
        );
        println!(
            "  MVN:    {} of {expected_poses} poses, lost {}, malformed {}; latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            m.arrivals.len(),
            m.counters.lost,
            m.counters.malformed,
            percentile(&mut lm, 0.5),
            percentile(&mut lm, 0.99),
            percentile(&mut lm, 1.0)
        );
        println!(
            "  OpenGo: {} of {expected_rows} samples, lost {}, malformed {}; latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
            o.arrivals.len(),
            o.counters.lost,
            o.counters.malformed,
            percentile(&mut lo, 0.5),
            percentile(&mut lo, 0.99),
            percentile(&mut lo, 1.0)
        );
        if let Some(cpu) = cpu {
            println!(
                "  CPU (emitters and receivers together): {:.0} % of one core ({:.0} datagrams/s)",
                100.0 * cpu / wall_s,
                (mvn_report.datagrams + og_report.datagrams) as f64 / wall_s
            );
        }
        anyhow::ensure!(
            m.arrivals.len() as u64 == expected_poses && o.arrivals.len() as u64 == expected_rows,
            "samples were lost on loopback"
        );
        Ok(())
    })
}

/// This process's user + system CPU seconds (Linux), from /proc/self/stat.
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    let rest = stat.rsplit_once(')')?.1;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks: f64 = f.get(11)?.parse::<f64>().ok()? + f.get(12)?.parse::<f64>().ok()?;
    Some(ticks / 100.0)
}

pub fn run(suits: usize, pairs: usize, seconds: f64, datagrams: u64) -> Result<()> {
    parsing(datagrams.max(1000))?;
    if seconds > 0.0 {
        receiving(suits.max(1), pairs.max(1), seconds)?;
    }
    Ok(())
}
