//! `underfoot bench recover`: a take the recorder died in, recovered. A
//! session of 60 devices recorded for an hour is written with the recorder's
//! own raw-log writer (its chunk size and 250 ms flush period), the writer is
//! then dropped without finishing as a crash would drop it and the file is
//! torn inside its last chunk, and `underfoot recover`'s code rebuilds it.
//! Scanning and recovering each run in a child process of the program
//! (`underfoot bench recover --child-scan FILE` and `--child-recover DIR`,
//! which call [`child_scan`] and [`child_recover`]), so that each one's peak
//! resident memory (the kernel's high-water mark, `VmHWM`) is its own and
//! not the synthesis's.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Instant;

use serde::{Deserialize, Serialize};
use underfoot_acquisition::SessionConfig;
use underfoot_acquisition::config::{Compression, DeviceKind};
use underfoot_acquisition::manifest::{Manifest, TakeEntry};
use underfoot_acquisition::rawlog::{LogOptions, RawLog, Times, scan};
use underfoot_acquisition::recover::recover_session;
use underfoot_acquisition::samples::channel_spec;

use crate::error::{BenchError, check};
use crate::usage::status_kb;

/// The take to tear and recover, or the child's step to take.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    /// Minutes of recording in the take.
    #[arg(long, default_value_t = 60.0)]
    pub minutes: f64,
    /// Devices: a third MVN suits at 60 Hz, a third OpenGo insole pairs at
    /// 100 Hz, a third Xbus trackers at 100 Hz.
    #[arg(long, default_value_t = 60)]
    pub devices: usize,
    /// Folder to write the session into (a temporary folder by default,
    /// removed after); it needs about twice the take's size.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// (Internal) scan this raw log and print what it took, as JSON.
    #[arg(long, hide = true)]
    pub child_scan: Option<PathBuf>,
    /// (Internal) recover this session and print what it took, as JSON.
    #[arg(long, hide = true)]
    pub child_recover: Option<PathBuf>,
}

/// What a child measured.
#[derive(Serialize, Deserialize)]
struct Measured {
    seconds: f64,
    messages: u64,
    chunks: u64,
    readable_bytes: u64,
    file_bytes: u64,
    /// Resident kB when the child started its step, and the most it ever had.
    rss_start_kb: Option<u64>,
    peak_rss_kb: Option<u64>,
}

/// Scans the raw log at `path` and writes what it took as one JSON line
/// (the child process's step).
pub fn child_scan(path: &Path, out: &mut dyn Write) -> Result<(), BenchError> {
    child(out, || {
        let s = scan(path, |_| {})?;
        Ok((s.messages, s.chunks, s.readable_bytes, s.file_bytes))
    })
}

/// Recovers the session in `dir` and writes what it took as one JSON line
/// (the child process's step).
pub fn child_recover(dir: &Path, out: &mut dyn Write) -> Result<(), BenchError> {
    child(out, || {
        let done = recover_session(dir, None)?;
        let [t] = &done.recovered[..] else {
            return Err(BenchError::Check(format!(
                "{}: expected one interrupted take",
                dir.display()
            )));
        };
        let s = &t.recovery.scan;
        Ok((s.messages, s.chunks, s.readable_bytes, s.file_bytes))
    })
}

/// Writes the torn take, then has `program` (underfoot) scan and recover it
/// in child processes; with `child_scan` or `child_recover`, that child's
/// step ([`child_scan`], [`child_recover`]) instead.
pub fn run(args: &Options, program: &Path, out: &mut dyn Write) -> Result<(), BenchError> {
    if let Some(path) = &args.child_scan {
        return child_scan(path, out);
    }
    if let Some(dir) = &args.child_recover {
        return child_recover(dir, out);
    }
    check(args.minutes > 0.0 && args.devices > 0, || {
        "--minutes and --devices must be positive".into()
    })?;
    let tmp;
    let dir = match &args.out {
        Some(d) => {
            std::fs::create_dir_all(d).map_err(BenchError::file(d))?;
            d.clone()
        }
        None => {
            tmp = tempfile::tempdir()?;
            tmp.path().to_path_buf()
        }
    };
    let file = dir.join("t1.mcap");
    check(!file.exists(), || {
        format!("{} exists: give an empty folder", file.display())
    })?;
    let w = write_crashed_take(&dir, &file, args.minutes, args.devices)?;
    let torn = std::fs::metadata(&file)
        .map_err(BenchError::file(&file))?
        .len();
    let scanned = spawn(program, "--child-scan", &file)?;
    let recovered = spawn(program, "--child-recover", &dir)?;
    check(
        scanned.messages == recovered.messages && scanned.chunks == recovered.chunks,
        || "the scan and the recovery disagree".to_string(),
    )?;
    let recovered_bytes = std::fs::metadata(&file)
        .map_err(BenchError::file(&file))?
        .len();

    let gb = |b: u64| b as f64 / 1e9;
    let mb_kb = |kb: Option<u64>| {
        kb.map_or("not measured (no /proc)".into(), |k| {
            format!("{:.1} MB", k as f64 / 1024.0)
        })
    };
    writeln!(
        out,
        "a {}-minute take of {} devices ({}) torn by a crash inside its last chunk:",
        args.minutes, args.devices, w.mix
    )?;
    writeln!(
        out,
        "  written: {:.2} GB, {} messages (raw + JSON samples, zstd, {} MB chunks flushed every {} ms: {:.0} MB per minute of recording) in {:.0} s; {:.2} GB left on disk after the crash",
        gb(w.bytes),
        w.messages,
        LogOptions::default().chunk_bytes >> 20,
        LogOptions::default().flush_period.as_millis(),
        w.bytes as f64 / 1e6 / args.minutes,
        w.seconds,
        gb(torn),
    )?;
    let line = |what: &str, m: &Measured| {
        format!(
            "  {what}: {} messages in {} chunks, {} of {} bytes readable, in {:.1} s ({:.0} MB/s of the torn file); peak RSS {} (at its start {}; the file is {:.2} GB)",
            m.messages,
            m.chunks,
            m.readable_bytes,
            m.file_bytes,
            m.seconds,
            m.file_bytes as f64 / 1e6 / m.seconds,
            mb_kb(m.peak_rss_kb),
            mb_kb(m.rss_start_kb),
            gb(m.file_bytes),
        )
    };
    writeln!(out, "{}", line("scan", &scanned))?;
    writeln!(out, "{}", line("recover", &recovered))?;
    writeln!(
        out,
        "  recovered file: {:.2} GB, complete; kept {:.2} % of the messages written",
        gb(recovered_bytes),
        100.0 * recovered.messages as f64 / w.messages as f64
    )?;
    writeln!(
        out,
        "  peak RSS is the kernel's high-water mark (VmHWM) of a child process that runs only that step (`underfoot recover`'s code), program and libraries included"
    )?;
    Ok(())
}

/// Runs a step in this (child) process and prints its [`Measured`].
fn child(
    out: &mut dyn Write,
    step: impl FnOnce() -> Result<(u64, u64, u64, u64), BenchError>,
) -> Result<(), BenchError> {
    let rss_start_kb = status_kb("VmRSS:");
    let t = Instant::now();
    let (messages, chunks, readable_bytes, file_bytes) = step()?;
    let m = Measured {
        seconds: t.elapsed().as_secs_f64(),
        messages,
        chunks,
        readable_bytes,
        file_bytes,
        rss_start_kb,
        peak_rss_kb: status_kb("VmHWM:"),
    };
    writeln!(out, "{}", serde_json::to_string(&m)?)?;
    Ok(())
}

fn spawn(exe: &Path, flag: &str, path: &Path) -> Result<Measured, BenchError> {
    let command = format!("{} bench recover {flag} {}", exe.display(), path.display());
    let o = Command::new(exe)
        .args(["bench", "recover", flag])
        .arg(path)
        .output()
        .map_err(|e| BenchError::Child {
            command: command.clone(),
            what: format!("cannot run it: {e}"),
        })?;
    if !o.status.success() {
        return Err(BenchError::Child {
            command,
            what: format!("{}\n{}", o.status, String::from_utf8_lossy(&o.stderr)),
        });
    }
    let out = String::from_utf8_lossy(&o.stdout);
    let last = out.lines().last().unwrap_or_default();
    serde_json::from_str(last).map_err(|e| BenchError::Child {
        command,
        what: format!("its figures `{last}` do not read: {e}"),
    })
}

/// One device's messages: templates of the sizes the real ones have, whose
/// sensor-noise bytes (the low byte of each raw float, the last digits of
/// each JSON number) change from message to message, so that the file
/// compresses about as recorded data does (the recorder's own bench writes
/// about 1.3 MB per device-minute) rather than as a repeated string.
struct Synth {
    rate_hz: f64,
    raw: Vec<u8>,
    raw_noise: Vec<usize>,
    json: Vec<u8>,
    json_noise: Vec<usize>,
    /// The sample in the take of the next message.
    next: u64,
}

/// xorshift64*: the noise, fast and reproducible.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 ^= self.0 >> 12;
        self.0 ^= self.0 << 25;
        self.0 ^= self.0 >> 27;
        self.0.wrapping_mul(0x2545_F491_4F6C_DD1D)
    }
}

/// A JSON object of `fields` (name, how many numbers; 0 for a scalar), its
/// numbers like serde_json writes f32s; the offsets of their noisy digits.
fn json_template(fields: &[(&str, usize)], rng: &mut Rng) -> (Vec<u8>, Vec<usize>) {
    let mut s = String::from("{");
    let mut noise = Vec::new();
    let mut number = |s: &mut String, noise: &mut Vec<usize>| {
        let v = (rng.next() % 2_000_000) as f64 / 1e6 - 1.0;
        let _ = write!(s, "{v:.7}");
        // The last three digits are the noise.
        noise.extend(s.len() - 3..s.len());
    };
    for (k, (name, n)) in fields.iter().enumerate() {
        if k > 0 {
            s.push(',');
        }
        let _ = write!(s, "\"{name}\":");
        if *n == 0 {
            number(&mut s, &mut noise);
        } else {
            s.push('[');
            for i in 0..*n {
                if i > 0 {
                    s.push(',');
                }
                number(&mut s, &mut noise);
            }
            s.push(']');
        }
    }
    s.push('}');
    (s.into_bytes(), noise)
}

impl Synth {
    fn new(kind: DeviceKind, rng: &mut Rng) -> Synth {
        let side: [(&str, usize); 5] = [
            ("pressure_n_cm2", 16),
            ("acceleration_g", 3),
            ("angular_rate_dps", 3),
            ("total_force_n", 0),
            ("cop", 2),
        ];
        // (rate, raw bytes, raw floats, JSON fields)
        let (rate_hz, raw_len, floats, fields): (f64, usize, usize, Vec<(&str, usize)>) = match kind
        {
            // MXTP02 pose, 23 segments: 24-byte header, 23 x (id + 3 + 4 f32).
            DeviceKind::Mvn => (
                60.0,
                24 + 23 * 32,
                23 * 7,
                vec![
                    ("character", 0),
                    ("sample_counter", 0),
                    ("time_s", 0),
                    ("pelvis_height_m", 0),
                    ("positions_m", 23 * 3),
                    ("orientations_wxyz", 23 * 4),
                ],
            ),
            // The app's text datagram, 51 values of about 6 characters.
            DeviceKind::OpenGo => (100.0, 51 * 6, 0, {
                let mut f = vec![("time_s", 0)];
                f.extend(side.iter().map(|(n, k)| (*n, *k)));
                f.extend(side.iter().map(|(n, k)| (*n, *k)));
                f
            }),
            // MTData2: counter, time, acceleration, free acceleration,
            // rate of turn, quaternion; 3-byte item headers, checksum.
            DeviceKind::Xbus => (
                100.0,
                4 + 5 + 7 + 3 * (3 + 12) + (3 + 16) + 1,
                16,
                vec![
                    ("packet_counter", 0),
                    ("time_s", 0),
                    ("acceleration_m_s2", 3),
                    ("free_acceleration_m_s2", 3),
                    ("rate_of_turn_rad_s", 3),
                    ("quaternion_wxyz", 4),
                ],
            ),
            DeviceKind::Ble => (100.0, 60, 10, vec![("pressure_n_cm2", 16)]),
        };
        let raw: Vec<u8> = (0..raw_len).map(|_| rng.next() as u8).collect();
        let raw_noise = if kind == DeviceKind::OpenGo {
            // Text: the last digit of each value.
            (0..51).map(|k| k * 6 + 4).collect()
        } else {
            (0..floats).map(|k| raw_len - 1 - 4 * k - 3).collect()
        };
        let (json, json_noise) = json_template(&fields, rng);
        Synth {
            rate_hz,
            raw,
            raw_noise,
            json,
            json_noise,
            next: 0,
        }
    }

    fn vary(&mut self, rng: &mut Rng) {
        for &i in &self.raw_noise {
            self.raw[i] = rng.next() as u8;
        }
        let mut bits = 0u64;
        for (k, &i) in self.json_noise.iter().enumerate() {
            if k % 16 == 0 {
                bits = rng.next();
            }
            self.json[i] = b'0' + ((bits & 0xf) % 10) as u8;
            bits >>= 4;
        }
    }
}

struct Written {
    bytes: u64,
    messages: u64,
    seconds: f64,
    mix: String,
}

/// Writes the session: its manifest (the take marked `recording`, as a crash
/// leaves it) and the take, flushed every period, then torn.
fn write_crashed_take(
    dir: &Path,
    file: &Path,
    minutes: f64,
    devices: usize,
) -> Result<Written, BenchError> {
    let kinds = [DeviceKind::Mvn, DeviceKind::OpenGo, DeviceKind::Xbus];
    let mut toml = String::from(
        "[subject]\nid = \"S1\"\nweight_kg = 70\nheight_m = 1.75\nshoe_length_cm = 27\ninsole_size = 42\n\n[output]\ndir = \".\"\nflush_ms = 250\n\n",
    );
    let mut counts = [0usize; 3];
    for k in 0..devices {
        let kind = kinds[k * 3 / devices];
        counts[k * 3 / devices] += 1;
        let _ = match kind {
            DeviceKind::Mvn => writeln!(
                toml,
                "[[device]]\nname = \"suit{k}\"\nkind = \"mvn\"\nport = {}\n",
                9000 + k
            ),
            DeviceKind::OpenGo => writeln!(
                toml,
                "[[device]]\nname = \"insoles{k}\"\nkind = \"opengo\"\nport = {}\n",
                9000 + k
            ),
            _ => writeln!(
                toml,
                "[[device]]\nname = \"imu{k}\"\nkind = \"xbus\"\npath = \"/dev/ttyUSB{k}\"\n"
            ),
        };
    }
    let cfg = SessionConfig::parse(&toml, "bench.toml")?;
    let specs: Vec<_> = cfg.devices.iter().map(channel_spec).collect();
    let mut rng = Rng(0x9E37_79B9_7F4A_7C15);
    let mut synth: Vec<Synth> = cfg
        .devices
        .iter()
        .map(|d| Synth::new(d.kind, &mut rng))
        .collect();

    let mut manifest = Manifest::new(serde_json::json!({"id": "S1"}), toml.clone());
    manifest.takes.push(TakeEntry::recording(
        "t1",
        "t1.mcap".into(),
        chrono::Utc::now().to_rfc3339(),
        &cfg,
    ));
    manifest.save(dir)?;

    let options = LogOptions {
        compression: Compression::Zstd,
        ..LogOptions::default()
    };
    let take_meta = BTreeMap::from([("take".to_string(), "t1".to_string())]);
    let mut log = RawLog::create(file, options, &specs, take_meta)?;
    let t0 = Instant::now();
    let start_ns: u64 = 1_766_000_000_000_000_000;
    let period = options.flush_period;
    let periods = (minutes * 60.0 / period.as_secs_f64()).ceil() as u64;
    let mut messages = 0u64;
    // Half a period after the last flush is written and then lost: the
    // crash comes between flushes.
    for p in 0..=periods {
        let end_s = (p + 1) as f64 * period.as_secs_f64()
            - if p == periods {
                period.as_secs_f64() / 2.0
            } else {
                0.0
            };
        // Devices in turn, a sample each, as datagrams arrive interleaved.
        loop {
            let mut any = false;
            for (d, s) in synth.iter_mut().enumerate() {
                let t_s = s.next as f64 / s.rate_hz;
                if t_s >= end_s {
                    continue;
                }
                any = true;
                s.vary(&mut rng);
                let t = Times {
                    log_ns: start_ns + (t_s * 1e9) as u64 + 2_000_000,
                    publish_ns: start_ns + (t_s * 1e9) as u64,
                };
                log.write_raw(d, t, &s.raw)?;
                log.write_sample(d, t, &s.json)?;
                s.next += 1;
                messages += 2;
            }
            if !any {
                break;
            }
        }
        if p < periods {
            log.flush()?;
        }
    }
    let seconds = t0.elapsed().as_secs_f64();
    // The crash: the writer's buffers are lost, no summary is written; what
    // reached the disk ends inside the chunk that was being written.
    std::mem::forget(log);
    let len = std::fs::metadata(file)?.len();
    let f = std::fs::OpenOptions::new().write(true).open(file)?;
    f.set_len(len.saturating_sub(4096).max(8))?;
    f.sync_all()?;
    drop(f);
    Ok(Written {
        bytes: len,
        messages,
        seconds,
        mix: format!(
            "{} MVN suits at 60 Hz, {} OpenGo insole pairs at 100 Hz, {} Xbus trackers at 100 Hz",
            counts[0], counts[1], counts[2]
        ),
    })
}
