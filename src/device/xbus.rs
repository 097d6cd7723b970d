//! Xbus (Xsens MTi) on the command line: the messages of a raw capture
//! (`inspect --format xbus FILE --messages`) and a live tracker on a serial
//! port (`listen xbus`).

use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use underfoot_drivers::xbus::data_id::NumberFormat;
use underfoot_drivers::xbus::{CaptureEntry, CaptureView, XbusDevice, XbusError, list_capture};
use underfoot_sim::stream::xbus::default_outputs;

use crate::listen::receive_until;

/// Every Xbus message of a raw capture as one lowercase hex line (preamble
/// through checksum), or with `json` one object per MTData2 message. Bytes
/// that belong to no message are reported on stderr with their offsets.
pub fn inspect_messages(path: &Path, json: bool) -> Result<()> {
    let bytes = fs::read(path).with_context(|| format!("cannot read {}", path.display()))?;
    let mut out = BufWriter::new(std::io::stdout().lock());
    let view = if json {
        CaptureView::Samples
    } else {
        CaptureView::Messages
    };
    let listed = list_capture(&bytes, view, |entry| match entry {
        CaptureEntry::Message(f) => writeln!(out, "{}", f.hex()),
        CaptureEntry::Sample { sample, .. } => {
            writeln!(out, "{}", serde_json::to_string(&sample)?)
        }
        CaptureEntry::Warning(w) => {
            eprintln!("{}: {w}", path.display());
            Ok(())
        }
    })
    .and_then(|()| out.flush());
    match listed {
        // A closed stdout (`| head`) ends the listing, not in error.
        Err(e) if e.kind() == std::io::ErrorKind::BrokenPipe => Ok(()),
        r => Ok(r?),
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
    let mut out = std::io::stdout().lock();
    let next = async || match dev.next().await {
        // The port is gone (the tracker unplugged): the listing ends.
        Some(Err(XbusError::Io(e))) => {
            eprintln!("{path}: {e}");
            None
        }
        r => r,
    };
    rt.block_on(receive_until(args.count, next, |r| {
        let s = match r {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{path}: {e}");
                return Ok(false);
            }
        };
        if args.json {
            writeln!(out, "{}", serde_json::to_string(&s)?)?;
        } else {
            writeln!(out, "{s}")?;
        }
        Ok(true)
    }))?;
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
