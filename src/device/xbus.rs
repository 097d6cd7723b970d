//! Xbus (Xsens MTi) on the command line: the messages of a raw capture
//! (`inspect --format xbus FILE --messages`), a live tracker on a serial port
//! (`listen xbus`) and a simulated one on a pseudo-terminal (`stream xbus`).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::{Context, Result, bail};
use underfoot_drivers::xbus::data_id::NumberFormat;
use underfoot_drivers::xbus::frame::{DecodeEvent, FrameDecoder, MAX_DATA_LEN};
use underfoot_drivers::xbus::{XbusDevice, decode_mtdata2, message_id};
use underfoot_sim::stream::xbus::{MtiConfig, MtiEmitter, PtyPair, default_outputs};
use underfoot_sim::{Activity, Take, TakeConfig};

/// Every Xbus message of a raw capture as one lowercase hex line (preamble
/// through checksum), or with `json` one object per MTData2 message. Bytes
/// that belong to no message are reported on stderr with their offsets.
pub fn inspect_messages(path: &Path, json: bool) -> Result<()> {
    let bytes = fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    let mut decoder = FrameDecoder::with_limits(MAX_DATA_LEN, false);
    let mut failure: Option<anyhow::Error> = None;
    let mut on = |e: DecodeEvent<'_>| {
        if failure.is_some() {
            return;
        }
        let r = match e {
            DecodeEvent::Frame(f) if !json => {
                writeln!(out, "{}", f.hex()).map_err(anyhow::Error::from)
            }
            DecodeEvent::Frame(f) if f.message_id == message_id::MTDATA2 => {
                match decode_mtdata2(f.data) {
                    Ok(s) => serde_json::to_string(&s)
                        .map_err(anyhow::Error::from)
                        .and_then(|line| writeln!(out, "{line}").map_err(anyhow::Error::from)),
                    // One bad message does not hide the rest of the capture.
                    Err(e) => {
                        eprintln!(
                            "{}: MTData2 message at byte {}: {e}",
                            path.display(),
                            f.offset
                        );
                        Ok(())
                    }
                }
            }
            DecodeEvent::Frame(_) => Ok(()),
            DecodeEvent::Skipped { offset, len } => {
                eprintln!(
                    "{}: {len} bytes at byte {offset} belong to no message",
                    path.display()
                );
                Ok(())
            }
            DecodeEvent::BadChecksum { offset } => {
                eprintln!(
                    "{}: bad checksum in the message at byte {offset}",
                    path.display()
                );
                Ok(())
            }
            DecodeEvent::Oversized { offset, len } => {
                eprintln!(
                    "{}: implausible length {len} at byte {offset}",
                    path.display()
                );
                Ok(())
            }
        };
        if let Err(e) = r {
            failure = Some(e);
        }
    };
    decoder.feed(&bytes, &mut on);
    decoder.finish(&mut on);
    // A closed stdout (`| head`) ends the listing, not in error.
    let broken_pipe = |e: &anyhow::Error| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|e| e.kind() == std::io::ErrorKind::BrokenPipe)
    };
    match failure {
        Some(e) if broken_pipe(&e) => Ok(()),
        Some(e) => Err(e),
        None => match out.flush() {
            Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
            r => Ok(r?),
        },
    }
}

#[derive(clap::Args, Debug, Clone)]
pub struct ListenXbusArgs {
    /// Serial device of the tracker (e.g. /dev/ttyUSB0, or a `stream xbus` link).
    #[arg(long)]
    pub serial: PathBuf,
    #[arg(long, default_value_t = 115200)]
    pub baud: u32,
    /// Stop after this many samples (default: run until the port closes).
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per sample.
    #[arg(long)]
    pub json: bool,
}

fn fmt3(v: Option<[f64; 3]>) -> String {
    v.map_or_else(
        || "-".into(),
        |v| format!("[{:.3}, {:.3}, {:.3}]", v[0], v[1], v[2]),
    )
}

/// Configures the tracker (PacketCounter, SampleTimeFine, Quaternion,
/// Acceleration and RateOfTurn at 100 Hz, float32), prints its samples, then
/// the counters.
pub fn listen(args: ListenXbusArgs) -> Result<()> {
    let path = args.serial.to_string_lossy().into_owned();
    let mut dev = XbusDevice::open(&path, args.baud)?;
    let device_id = dev
        .configure(&default_outputs(NumberFormat::Float32, 100))
        .with_context(|| format!("cannot configure the tracker on {path}"))?;
    eprintln!("{path}: device 0x{device_id:08x} measuring");
    let rt = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    let mut n = 0u64;
    let mut out = std::io::stdout().lock();
    rt.block_on(async {
        let ctrl_c = tokio::signal::ctrl_c();
        tokio::pin!(ctrl_c);
        while args.count.is_none_or(|c| n < c) {
            let next = tokio::select! {
                r = dev.next() => r,
                _ = &mut ctrl_c => None,
            };
            let Some(r) = next else { break };
            let s = match r {
                Ok(s) => s,
                Err(underfoot_drivers::xbus::XbusError::Io(e)) => {
                    eprintln!("{path}: {e}");
                    break;
                }
                Err(e) => {
                    eprintln!("{path}: {e}");
                    continue;
                }
            };
            n += 1;
            if args.json {
                writeln!(out, "{}", serde_json::to_string(&s)?)?;
            } else {
                let q = s.sample.quaternion.map_or_else(
                    || "-".into(),
                    |q| format!("[{:.4}, {:.4}, {:.4}, {:.4}]", q[0], q[1], q[2], q[3]),
                );
                writeln!(
                    out,
                    "#{} host {:.3} s device {} q {q} acc {} m/s² gyr {} rad/s",
                    s.sample
                        .packet_counter
                        .map_or_else(|| "-".into(), |c| c.to_string()),
                    s.stamp.host_time_s,
                    s.stamp
                        .device_time_s
                        .map_or_else(|| "-".into(), |t| format!("{t:.4} s")),
                    fmt3(s.sample.acceleration),
                    fmt3(s.sample.rate_of_turn),
                )?;
            }
        }
        anyhow::Ok(())
    })?;
    let st = dev.stats();
    crate::listen::print_counters(
        &st.counters,
        &[
            ("bad_checksums", st.bad_checksums),
            ("undecodable", st.undecodable),
            ("skipped_bytes", st.skipped_bytes),
        ],
        args.json,
    );
    Ok(())
}

#[derive(clap::Args, Debug, Clone)]
pub struct StreamXbusArgs {
    /// Path of a symlink to create, pointing at the pseudo-terminal's slave.
    #[arg(long)]
    pub pty: PathBuf,
    /// Pace: 1 is real time, 10 ten times faster.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Device seconds to stream once measuring.
    #[arg(
        long,
        default_value_t = 30.0,
        allow_negative_numbers = true,
        value_parser = crate::arg_value::seconds
    )]
    pub seconds: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Probability per frame of a garbage burst.
    #[arg(long, default_value_t = 0.0)]
    pub garbage: f64,
    /// PacketCounter of the first sample.
    #[arg(long, default_value_t = 0)]
    pub start_counter: u16,
    /// Number format before a host configures one: float32, fixed1220, fixed1632, float64.
    #[arg(long, default_value_t = NumberFormat::Float32)]
    pub format: NumberFormat,
}

/// Plays a simulated MTi on a pseudo-terminal until `seconds` of data have
/// been streamed (it waits in configuration mode for GoToMeasurement, as a
/// host configures it first), then prints what it injected.
pub fn stream(args: StreamXbusArgs) -> Result<()> {
    if !(args.speed > 0.0 && args.speed.is_finite()) {
        bail!("--speed must be a positive number, not {}", args.speed);
    }
    if !(0.0..=1.0).contains(&args.garbage) {
        bail!("--garbage is a probability in 0..=1, not {}", args.garbage);
    }
    let mut pty = PtyPair::open().context("cannot create a pseudo-terminal pair")?;
    let slave_name = pty.slave_path().to_string();
    if fs::symlink_metadata(&args.pty).is_ok_and(|m| m.file_type().is_symlink()) {
        fs::remove_file(&args.pty)
            .with_context(|| format!("cannot replace {}", args.pty.display()))?;
    }
    std::os::unix::fs::symlink(&slave_name, &args.pty)
        .with_context(|| format!("cannot link {} to {slave_name}", args.pty.display()))?;
    println!("{} -> {slave_name}", args.pty.display());
    let subject = &underfoot_sim::session::session_subjects(1, args.seed)[0];
    // The emitter loops the take: two minutes of walking are plenty.
    let take = Take::new(
        subject,
        "xbus",
        &TakeConfig::new(Activity::Walk, args.seconds.clamp(2.0, 120.0)),
        args.seed,
    );
    let config = MtiConfig {
        format: args.format,
        speed: args.speed,
        start_counter: args.start_counter,
        duration_s: Some(args.seconds),
        wall_limit: Some(Duration::from_secs_f64(args.seconds / args.speed + 600.0)),
        garbage: args.garbage,
        seed: args.seed,
        ..MtiConfig::default()
    };
    let report = MtiEmitter::new(take, config).run_pty(&mut pty);
    let _ = fs::remove_file(&args.pty);
    let r = report?;
    println!(
        "sent {} samples (counters {:?}..{:?}), {} garbage bursts ({} bytes), {} commands answered ({} errors), {} write timeouts, stopped: {:?}",
        r.samples_sent,
        r.first_counter,
        r.last_counter,
        r.garbage_bursts,
        r.garbage_bytes,
        r.commands,
        r.errors_sent,
        r.write_timeouts,
        r.stopped
    );
    Ok(())
}
