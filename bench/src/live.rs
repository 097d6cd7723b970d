//! `underfoot bench live`: parsing throughput of the live protocols on one
//! core, and many simulated devices received on loopback (loss, and the
//! latency from the instant the emitter wrote each datagram to the receiver's
//! stamp, both on one monotonic clock).

use std::collections::HashMap;
use std::hint::black_box;
use std::io::Write;
use std::net::{Ipv4Addr, SocketAddr};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use underfoot_drivers::mvn_stream::{
    Body, Datagram, Encoder, Header, Message, MessageType, MvnReceiver, QuatItem, Transport,
};
use underfoot_drivers::opengo::{OpenGoReceiver, UdpLayout, UdpSample};
use underfoot_drivers::{Counters, HostClock};
use underfoot_sim::stream::opengo::export_row;
use underfoot_sim::stream::{
    EmitterReport, MvnEmitterConfig, OpenGoEmitterConfig, SendLog, Sent, emit_mvn, emit_opengo,
};
use underfoot_sim::{Activity, Take, TakeConfig};

use crate::error::{BenchError, check};
use crate::runtime;
use crate::usage::process_cpu_seconds as cpu_seconds;

fn take(seconds: f64) -> Result<Take, BenchError> {
    let subject = underfoot_sim::session::session_subjects(1, 3)
        .into_iter()
        .next()
        .ok_or_else(|| BenchError::Check("no simulated subject".into()))?;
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

fn parsing(n: u64, out: &mut dyn Write) -> Result<(), BenchError> {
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
    writeln!(
        out,
        "MXTP02 (760 B, 23 segments), one core: {:.2} M datagrams/s decoded in place ({:.0} MB/s), {:.2} M/s into owned samples",
        views / 1e6,
        views * dgram.len() as f64 / 1e6,
        owned / 1e6
    )?;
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
    writeln!(
        out,
        "OpenGo text datagram ({} B, 51 values), one core: {:.2} M datagrams/s",
        text.len(),
        opengo / 1e6
    )?;
    Ok(())
}

fn percentile(v: &mut [f64], p: f64) -> f64 {
    underfoot_drivers::quantile::quantile(v, p).unwrap_or(f64::NAN)
}

/// What a receiver saw: its counters, and when each sample arrived.
struct Seen {
    counters: Counters,
    /// (receive time on the bench's monotonic clock, s; the sample's key:
    /// an MVN sample counter, an OpenGo row) per sample, in arrival order.
    arrivals: Vec<(f64, u64)>,
}

async fn receive_mvn(mut rx: MvnReceiver, done: Arc<AtomicBool>) -> Result<Seen, BenchError> {
    let mut arrivals = Vec::new();
    loop {
        match tokio::time::timeout(std::time::Duration::from_millis(500), rx.next()).await {
            Ok(p) => {
                let p = p?;
                if p.sample.header.message_type == MessageType::PoseQuaternion {
                    arrivals.push((
                        p.stamp.host_time_s,
                        u64::from(p.sample.header.sample_counter),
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

/// The row of `times` (ascending) nearest to `t`.
fn nearest_row(times: &[f64], t: f64) -> u64 {
    let i = times.partition_point(|&x| x < t);
    let best = match (i.checked_sub(1), times.get(i)) {
        (Some(a), Some(&b)) if (t - times[a]).abs() <= (b - t).abs() => a,
        (Some(a), None) => a,
        _ => i,
    };
    best as u64
}

async fn receive_opengo(
    mut rx: OpenGoReceiver,
    times: Arc<Vec<f64>>,
    done: Arc<AtomicBool>,
) -> Result<Seen, BenchError> {
    let mut arrivals = Vec::new();
    loop {
        match tokio::time::timeout(std::time::Duration::from_millis(500), rx.next()).await {
            Ok(s) => {
                let s = s?;
                arrivals.push((s.stamp.host_time_s, nearest_row(&times, s.sample.time_s)));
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

/// Each arrival's latency, ms: its receive time minus the instant the
/// emitter sent it. The senders of one sample send it one after another from
/// one thread, and loopback keeps that order, so a sample's k-th arrival is
/// its k-th send. Also the arrivals that match no send (none, unless
/// something other than the emitter sent to the receiver).
fn latencies_ms(seen: &Seen, sent: &[Sent]) -> (Vec<f64>, usize) {
    let mut by_sample: HashMap<u64, Vec<f64>> = HashMap::new();
    for s in sent {
        by_sample.entry(s.sample).or_default().push(s.at_s);
    }
    for v in by_sample.values_mut() {
        v.sort_by(f64::total_cmp);
    }
    let mut nth: HashMap<u64, usize> = HashMap::new();
    let mut unmatched = 0;
    let mut out = Vec::with_capacity(seen.arrivals.len());
    for &(at, key) in &seen.arrivals {
        let Some(sends) = by_sample.get(&key) else {
            unmatched += 1;
            continue;
        };
        let k = nth.entry(key).or_default();
        out.push((at - sends[(*k).min(sends.len() - 1)]) * 1e3);
        *k += 1;
    }
    (out, unmatched)
}

/// Latency percentiles, ms.
#[derive(serde::Serialize)]
struct Latency {
    samples: usize,
    p50_ms: f64,
    p99_ms: f64,
    max_ms: f64,
    min_ms: f64,
}

fn latency(mut v: Vec<f64>) -> Latency {
    Latency {
        samples: v.len(),
        p50_ms: percentile(&mut v, 0.5),
        p99_ms: percentile(&mut v, 0.99),
        max_ms: percentile(&mut v, 1.0),
        min_ms: percentile(&mut v, 0.0),
    }
}

#[derive(serde::Serialize)]
struct Protocol {
    received: usize,
    expected: u64,
    lost: u64,
    malformed: u64,
    /// From the instant the emitter wrote each datagram to its socket to the
    /// receiver's stamp, on one monotonic clock.
    latency: Latency,
}

/// What the emitters sent and the receivers saw on loopback.
struct Received {
    mvn: Protocol,
    opengo: Protocol,
    cpu_percent: Option<f64>,
    datagrams_per_s: f64,
}

fn receiving(
    suits: usize,
    pairs: usize,
    seconds: f64,
    json: bool,
    out: &mut dyn Write,
) -> Result<(), BenchError> {
    let take = Arc::new(take(seconds + 10.0)?);
    let r = runtime()?.block_on(receive(take, suits, pairs, seconds))?;
    if json {
        writeln!(
            out,
            "{}",
            serde_json::json!({
                "suits": suits,
                "pairs": pairs,
                "seconds": seconds,
                "mvn": r.mvn,
                "opengo": r.opengo,
                "cpu_percent_of_one_core": r.cpu_percent,
                "datagrams_per_s": r.datagrams_per_s,
            })
        )?;
    } else {
        writeln!(
            out,
            "{suits} suits at 240 Hz (MXTP02 + MXTP25) and {pairs} insole pairs at 100 Hz on loopback for {seconds:.0} s; latency from the emitter's write of each datagram to the receiver's stamp (one monotonic clock):"
        )?;
        for (name, p, what) in [
            ("MVN:   ", &r.mvn, "poses"),
            ("OpenGo:", &r.opengo, "samples"),
        ] {
            writeln!(
                out,
                "  {name} {} of {} {what}, lost {}, malformed {}; latency p50 {:.2} ms, p99 {:.2} ms, max {:.2} ms",
                p.received,
                p.expected,
                p.lost,
                p.malformed,
                p.latency.p50_ms,
                p.latency.p99_ms,
                p.latency.max_ms
            )?;
        }
        if let Some(cpu) = r.cpu_percent {
            writeln!(
                out,
                "  CPU (emitters and receivers together): {cpu:.0} % of one core ({:.0} datagrams/s)",
                r.datagrams_per_s
            )?;
        }
    }
    check(
        r.mvn.received as u64 == r.mvn.expected && r.opengo.received as u64 == r.opengo.expected,
        || "samples were lost on loopback".into(),
    )
}

/// An emitter thread's result, or why there is none.
fn emitted(
    joined: Result<std::thread::Result<std::io::Result<EmitterReport>>, tokio::task::JoinError>,
    what: &str,
) -> Result<EmitterReport, BenchError> {
    match joined {
        Ok(Ok(r)) => Ok(r?),
        _ => Err(BenchError::Check(format!("the {what} emitter panicked"))),
    }
}

/// A receiver task's result, or why there is none.
fn seen(
    joined: Result<Result<Seen, BenchError>, tokio::task::JoinError>,
) -> Result<Seen, BenchError> {
    joined.map_err(|e| BenchError::Check(format!("a receiver stopped: {e}")))?
}

async fn receive(
    take: Arc<Take>,
    suits: usize,
    pairs: usize,
    seconds: f64,
) -> Result<Received, BenchError> {
    let times = Arc::new(take.opengo().time_s.clone());
    let any = SocketAddr::from((Ipv4Addr::LOCALHOST, 0));
    // One monotonic origin for the receivers' stamps and the emitters'
    // send instants.
    let origin = Instant::now();
    let clock = HostClock::starting_at(origin);
    let (mvn_sends, og_sends) = (SendLog::new(origin), SendLog::new(origin));
    let mvn_rx = MvnReceiver::bind(any, Transport::Udp, clock).await?;
    let og_rx = OpenGoReceiver::bind(any, UdpLayout::all_channels(), 100.0, clock).await?;
    let mut mcfg = MvnEmitterConfig::new(mvn_rx.local_addr());
    mcfg.senders = suits;
    mcfg.seconds = Some(seconds);
    mcfg.sends = Some(mvn_sends.clone());
    let mut ocfg = OpenGoEmitterConfig::new(og_rx.local_addr()?);
    ocfg.senders = pairs;
    ocfg.seconds = Some(seconds);
    ocfg.sends = Some(og_sends.clone());
    let done = Arc::new(AtomicBool::new(false));
    let stop = Arc::new(AtomicBool::new(false));
    let cpu0 = cpu_seconds();
    let wall = Instant::now();
    let (tm, to) = (take.clone(), take.clone());
    let (sm, so) = (stop.clone(), stop.clone());
    let mvn = std::thread::spawn(move || emit_mvn(&tm, &mcfg, &sm));
    let og = std::thread::spawn(move || emit_opengo(&to, &ocfg, &so));
    let rm = tokio::spawn(receive_mvn(mvn_rx, done.clone()));
    let ro = tokio::spawn(receive_opengo(og_rx, times, done.clone()));
    let mvn_report = emitted(tokio::task::spawn_blocking(move || mvn.join()).await, "MVN")?;
    let og_report = emitted(
        tokio::task::spawn_blocking(move || og.join()).await,
        "OpenGo",
    )?;
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let (m, o) = (seen(rm.await)?, seen(ro.await)?);
    // The receivers wait half a second of silence before they end.
    let wall_s = wall.elapsed().as_secs_f64() - 0.5;
    let cpu = cpu_seconds().zip(cpu0).map(|(a, b)| a - b);
    let (lm, um) = latencies_ms(&m, &mvn_sends.take());
    let (lo, uo) = latencies_ms(&o, &og_sends.take());
    check(um + uo == 0, || {
        format!("{um} MVN and {uo} OpenGo arrivals match no datagram the emitters sent")
    })?;
    let protocol = |seen: &Seen, expected: u64, l: Vec<f64>| Protocol {
        received: seen.arrivals.len(),
        expected,
        lost: seen.counters.lost,
        malformed: seen.counters.malformed,
        latency: latency(l),
    };
    Ok(Received {
        mvn: protocol(&m, mvn_report.samples * suits as u64, lm),
        opengo: protocol(&o, og_report.samples * pairs as u64, lo),
        cpu_percent: cpu.map(|c| 100.0 * c / wall_s),
        datagrams_per_s: (mvn_report.datagrams + og_report.datagrams) as f64 / wall_s,
    })
}

/// The devices on loopback and the datagrams to parse.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    #[arg(long, default_value_t = 50)]
    pub suits: usize,
    /// Insole pairs (one OpenGo datagram carries both sides).
    #[arg(long, default_value_t = 100)]
    pub pairs: usize,
    /// Seconds on loopback (0: parsing only).
    #[arg(
        long,
        default_value_t = 30.0,
        allow_negative_numbers = true,
        value_parser = crate::seconds::parse
    )]
    pub seconds: f64,
    /// Datagrams per parsing run.
    #[arg(long, default_value_t = 4_000_000)]
    pub datagrams: u64,
    /// The loopback figures only, as one JSON object.
    #[arg(long)]
    pub json: bool,
}

/// With `json`, the loopback part only, as one JSON object.
/// Parsing `datagrams` of each protocol, then `suits` and `pairs` received
/// on loopback for `seconds` (none for 0).
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options {
        suits,
        pairs,
        seconds,
        datagrams,
        json,
    } = *options;
    if !json {
        parsing(datagrams.max(1000), out)?;
    }
    if seconds > 0.0 {
        receiving(suits.max(1), pairs.max(1), seconds, json, out)?;
    }
    Ok(())
}
