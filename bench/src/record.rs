//! `bench record`: the recorder under a lab's worst day, suits and insole
//! pairs from the simulator on loopback, every one a device of the session
//! ([`underfoot_acquisition::loopback`]): losses, the recorder's CPU,
//! receive-to-disk latency, bytes per minute.

use std::io::Write;
use std::sync::Arc;
use std::time::{Duration, Instant};

use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use underfoot_acquisition::config::{DeviceKind, SubjectConfig};
use underfoot_acquisition::loopback::{self, LoopbackSession, LoopbackTake, Sender, TakeLimits};
use underfoot_acquisition::recorder::TakeOutcome;
use underfoot_sim::stream::opengo::rows_skipped;
use underfoot_sim::stream::{MvnEmitterConfig, OpenGoEmitterConfig, emit_mvn, emit_opengo};
use underfoot_sim::{Activity, Take, TakeConfig, random_subject};

use crate::error::{BenchError, check};
use crate::usage::{process_cpu_seconds, thread_cpu_seconds};

/// What a simulated device measured of itself: datagrams sent, its
/// thread's CPU seconds.
type Sent = (u64, f64);

/// The devices to record and for how long.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    #[arg(long, default_value_t = 20)]
    pub suits: usize,
    /// Insole pairs (one OpenGo device each: 20 pairs are 40 insoles).
    #[arg(long, default_value_t = 20)]
    pub pairs: usize,
    #[arg(
        long,
        default_value_t = 60.0,
        allow_negative_numbers = true,
        value_parser = crate::seconds::parse
    )]
    pub seconds: f64,
}

/// Records `suits` and `pairs` streaming a walk for `seconds` as one take.
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options {
        suits,
        pairs,
        seconds,
    } = *options;
    let dir = tempfile::tempdir()?;
    let mut rng = ChaCha8Rng::seed_from_u64(1);
    let subject = random_subject(&mut rng, "S1");
    let take = Arc::new(Take::new(
        &subject,
        "bench",
        &TakeConfig::new(Activity::Walk, seconds + 10.0),
        1,
    ));
    let devices: Vec<(String, DeviceKind)> = (0..suits)
        .map(|k| (format!("suit{k}"), DeviceKind::Mvn))
        .chain((0..pairs).map(|k| (format!("insoles{k}"), DeviceKind::OpenGo)))
        .collect();
    let session = LoopbackSession::bind(
        SubjectConfig::from_subject(&subject.subject),
        dir.path().to_path_buf(),
        &devices,
        "bench record: simulated suits and insole pairs on loopback",
    )?;
    let mut rec = session.open()?;
    let senders = devices
        .iter()
        .map(|(name, kind)| sender(name, *kind, &take, seconds))
        .collect();
    // The insoles stream from the app's (late) start: the take waits for
    // their last datagram, within a limit well past it.
    let limits = TakeLimits {
        tail: Duration::from_millis(500),
        limit: Duration::from_secs_f64(seconds + 30.0),
    };
    let cpu0 = process_cpu_seconds();
    let wall = Instant::now();
    let recorded =
        crate::runtime()?.block_on(loopback::record(&mut rec, "bench", senders, limits))?;
    let wall_s = wall.elapsed().as_secs_f64();
    let cpu1 = process_cpu_seconds();
    let skipped = rows_skipped(&take.opengo(), Some(seconds)) * pairs as u64;
    report(
        &recorded,
        Shape {
            suits,
            pairs,
            seconds,
            skipped,
            wall_s,
            cpu_s: cpu0.zip(cpu1).map(|(a, b)| b - a),
        },
        out,
    )
}

/// A simulated device streaming `seconds` of `take`, measuring its CPU.
fn sender(name: &str, kind: DeviceKind, take: &Arc<Take>, seconds: f64) -> Sender<Sent> {
    let take = take.clone();
    Sender {
        device: name.to_string(),
        send: Box::new(move |to, stop| {
            let report = if kind == DeviceKind::Mvn {
                let mut c = MvnEmitterConfig::new(to);
                c.seconds = Some(seconds);
                emit_mvn(&take, &c, &stop)
            } else {
                let mut c = OpenGoEmitterConfig::new(to);
                c.seconds = Some(seconds);
                emit_opengo(&take, &c, &stop)
            };
            let r = report.map_err(|e| e.to_string())?;
            Ok((r.datagrams, thread_cpu_seconds().unwrap_or(0.0)))
        }),
    }
}

/// The bench's sizes and what it measured apart from the take.
struct Shape {
    suits: usize,
    pairs: usize,
    seconds: f64,
    /// Rows the simulated app skipped, over every pair.
    skipped: u64,
    wall_s: f64,
    /// The process's CPU seconds over the take.
    cpu_s: Option<f64>,
}

fn report(
    recorded: &LoopbackTake<Sent>,
    shape: Shape,
    out: &mut dyn Write,
) -> Result<(), BenchError> {
    let Shape {
        suits,
        pairs,
        seconds,
        skipped,
        wall_s,
        cpu_s,
    } = shape;
    let outcome: &TakeOutcome = &recorded.outcome;
    let sent: u64 = recorded.sent.iter().map(|(_, (n, _))| n).sum();
    let emit_cpu: f64 = recorded.sent.iter().map(|(_, (_, c))| c).sum();
    let e = &outcome.entry;
    let received: u64 = e.devices.iter().map(|d| d.raw_records).sum();
    let lost: u64 = e.devices.iter().map(|d| d.lost).sum();
    let malformed: u64 = e.devices.iter().map(|d| d.malformed).sum();
    // A device that has not started yet, or has already ended, is silent
    // too: only gaps between its first and its last datagram are stalls.
    let gaps: usize = e.devices.iter().map(|d| d.gaps.len()).sum();
    let interior: usize = e
        .devices
        .iter()
        .flat_map(|d| &d.gaps)
        .filter(|g| g.start_s > 0.0 && g.stop_s.is_some_and(|t| t < wall_s - 0.2))
        .count();
    writeln!(
        out,
        "{suits} suits (240 Hz, MXTP02 + MXTP25 + 12/13) and {pairs} insole pairs ({} insoles, 100 Hz) recorded for {seconds:.0} s on loopback:",
        2 * pairs
    )?;
    writeln!(
        out,
        "  {received} of {sent} datagrams logged; lost {lost} (the {skipped} rows the simulated app skipped), malformed {malformed}; {interior} stalls ({gaps} gaps with the devices' starts and ends); {} flushes",
        outcome.flushes
    )?;
    writeln!(
        out,
        "  receive-to-disk (fsync) latency: p50 {:.1} ms, p99 {:.1} ms (flush period 250 ms)",
        outcome.latency.quantile(0.5).unwrap_or(f64::NAN),
        outcome.latency.quantile(0.99).unwrap_or(f64::NAN)
    )?;
    writeln!(
        out,
        "  written: {:.1} MB per minute (zstd, raw + JSON samples), {:.0} datagrams/s",
        outcome.bytes as f64 / 1e6 / (wall_s / 60.0),
        received as f64 / wall_s
    )?;
    // The process's CPU less what each emitter thread measured of itself.
    if let Some(cpu) = cpu_s {
        writeln!(
            out,
            "  CPU: recorder {:.0} % of one core (the simulated devices, apart: {:.0} %)",
            100.0 * (cpu - emit_cpu) / wall_s,
            100.0 * emit_cpu / wall_s
        )?;
    }
    if let Some(e) = &outcome.error {
        return Err(BenchError::Check(format!("the take stopped early: {e}")));
    }
    check(interior == 0, || {
        format!("{interior} stalls: a streaming device was taken for silent")
    })?;
    check(received == sent, || {
        format!(
            "{} datagrams were not logged",
            sent.saturating_sub(received)
        )
    })?;
    check(lost == skipped && malformed == 0, || {
        format!("losses on loopback beyond the {skipped} rows the simulated app skipped")
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_suit_and_a_pair_lose_nothing_but_the_rows_the_app_skipped() {
        let mut out = Vec::new();
        let options = Options {
            suits: 1,
            pairs: 1,
            seconds: 2.0,
        };
        run(&options, &mut out).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        assert!(lines[0].starts_with("1 suits (240 Hz"), "{text}");
        assert!(
            lines[0].ends_with("recorded for 2 s on loopback:"),
            "{text}"
        );
        // "  N of N datagrams logged": every datagram sent was logged.
        let counts: Vec<&str> = lines[1].split_whitespace().take(3).collect();
        assert_eq!(counts[1], "of", "{text}");
        assert_eq!(counts[0], counts[2], "{text}");
        assert!(counts[0].parse::<u64>().unwrap() > 400, "{text}");
        assert!(lines[1].contains("malformed 0; 0 stalls"), "{text}");
        assert!(
            lines[2].starts_with("  receive-to-disk (fsync) latency: p50 "),
            "{text}"
        );
    }
}
