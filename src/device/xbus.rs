//! Xbus (Xsens MTi) on the command line: the messages of a raw capture
//! (`inspect --format xbus FILE --messages`) and a live tracker on a serial
//! port (`listen xbus`).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use underfoot_drivers::xbus::data_id::NumberFormat;
use underfoot_drivers::xbus::frame::{DecodeEvent, FrameDecoder, MAX_DATA_LEN};
use underfoot_drivers::xbus::{XbusDevice, decode_mtdata2, message_id};
use underfoot_sim::stream::xbus::default_outputs;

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
