//! An Xsens MTi played over a byte stream (the master side of a
//! pseudo-terminal): it answers the configuration exchange and, in
//! measurement mode, streams MTData2 computed from a simulated take, with the
//! tracker on the pelvis, at real-time pace times a speed factor, with
//! optional garbage bursts between frames.
//!
//! Values: quaternion = pelvis orientation (sensor to world, w, x, y, z);
//! acceleration = specific force in the sensor frame, m/s² (the second central
//! difference of the pelvis position plus gravity, rotated into the sensor);
//! rate of turn = body-frame angular rate from the orientations either side,
//! rad/s. The simulator's world (Z up) is reported as ENU whatever frame a host
//! asks for: the applied configuration sent back has the frame bits cleared.

use std::io::{self, ErrorKind, Read, Write};
use std::time::{Duration, Instant};

use glam::{Quat, Vec3};
use serialport::{SerialPort, TTYPort};
use underfoot_drivers::xbus::data_id::{self, NumberFormat};
use underfoot_drivers::xbus::frame::{DecodeEvent, FrameDecoder, MASTER_BUS_ID, encode_frame};
use underfoot_drivers::xbus::message_id as mid;
use underfoot_drivers::xbus::mtdata2::{push_item, push_values};
use underfoot_drivers::xbus::output_config::{
    OutputSetting, decode_output_config, encode_output_config,
};

use super::impair::{Impairer, Impairments};
use crate::take::Take;

/// Gravity added to the kinematic acceleration, m/s².
pub const GRAVITY_M_S2: f32 = 9.81;

/// How the simulated MTi behaves.
#[derive(Clone, Debug, PartialEq)]
pub struct MtiConfig {
    /// Sent in reply to ReqDID.
    pub device_id: u32,
    /// Output rate before any SetOutputConfiguration, Hz.
    pub rate_hz: u16,
    /// Number format of real values before any SetOutputConfiguration.
    pub format: NumberFormat,
    /// Pace: 1 is real time, 10 ten times faster.
    pub speed: f64,
    /// PacketCounter of the first sample (it wraps at 65536).
    pub start_counter: u16,
    /// SampleTimeFine of the first sample, 10 kHz ticks (it wraps at 2³²).
    pub start_time_fine: u32,
    /// Stop after this much streamed device time, seconds.
    pub duration_s: Option<f64>,
    /// Stop after this many samples.
    pub max_samples: Option<u64>,
    /// Stop after this much wall time whatever happened.
    pub wall_limit: Option<Duration>,
    /// Probability per frame of a garbage burst (1–63 random bytes) before it.
    pub garbage: f64,
    pub seed: u64,
    /// Stream from the start, as an MTi does on power-on, rather than wait
    /// in configuration mode for GoToMeasurement.
    pub measuring_at_start: bool,
}

impl Default for MtiConfig {
    fn default() -> Self {
        MtiConfig {
            device_id: 0x0380_1234,
            rate_hz: 100,
            format: NumberFormat::Float32,
            speed: 1.0,
            start_counter: 0,
            start_time_fine: 0,
            duration_s: None,
            max_samples: None,
            wall_limit: None,
            garbage: 0.0,
            seed: 0,
            measuring_at_start: false,
        }
    }
}

/// Why the emitter stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    Samples,
    Duration,
    WallLimit,
    PortClosed,
}

/// What the emitter did, to compare with what a receiver counted.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct EmitterReport {
    pub samples_sent: u64,
    pub first_counter: Option<u16>,
    pub last_counter: Option<u16>,
    pub garbage_bursts: u64,
    pub garbage_bytes: u64,
    /// Host messages answered (acks, replies and errors).
    pub commands: u64,
    /// Error 0x42 replies to messages the emitter does not know.
    pub errors_sent: u64,
    /// Writes that timed out (nobody reading): those frames were cut or lost.
    pub write_timeouts: u64,
    pub stopped: StopReason,
}

/// `sent 100 samples (counters Some(0)..Some(99)), 2 garbage bursts (30
/// bytes), 5 commands answered (1 errors), 0 write timeouts, stopped:
/// Duration`: `sim stream xbus`'s last line.
impl std::fmt::Display for EmitterReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "sent {} samples (counters {:?}..{:?}), {} garbage bursts ({} bytes), {} commands answered ({} errors), {} write timeouts, stopped: {:?}",
            self.samples_sent,
            self.first_counter,
            self.last_counter,
            self.garbage_bursts,
            self.garbage_bytes,
            self.commands,
            self.errors_sent,
            self.write_timeouts,
            self.stopped
        )
    }
}

/// The outputs a recorder asks for (see the drivers' `recording_outputs`).
pub fn default_outputs(format: NumberFormat, rate_hz: u16) -> Vec<OutputSetting> {
    underfoot_drivers::xbus::output_config::recording_outputs(format, rate_hz)
}

const SUPPORTED: [u16; 5] = [
    data_id::PACKET_COUNTER,
    data_id::SAMPLE_TIME_FINE,
    data_id::QUATERNION,
    data_id::ACCELERATION,
    data_id::RATE_OF_TURN,
];

/// A simulated MTi on the pelvis of a take.
pub struct MtiEmitter {
    pub config: MtiConfig,
    take: Take,
    /// Recent pelvis poses by time bits: each sample needs three instants and
    /// shares two with its neighbours.
    cache: Vec<(u64, Quat, Vec3)>,
}

impl MtiEmitter {
    pub fn new(take: Take, config: MtiConfig) -> MtiEmitter {
        MtiEmitter {
            config,
            take,
            cache: Vec::with_capacity(4),
        }
    }

    fn pelvis(&mut self, t: f64) -> (Quat, Vec3) {
        let key = t.to_bits();
        if let Some(&(_, q, p)) = self.cache.iter().find(|c| c.0 == key) {
            return (q, p);
        }
        let pose = self.take.pose(t);
        let (q, p) = (pose.orientations[0], pose.positions_m[0]);
        if self.cache.len() == 4 {
            self.cache.remove(0);
        }
        self.cache.push((key, q, p));
        (q, p)
    }

    /// Quaternion (w, x, y, z), acceleration (m/s², sensor frame) and rate of
    /// turn (rad/s, sensor frame) of sample `k`.
    pub fn values(&mut self, k: u64, rate_hz: f64) -> ([f64; 4], [f64; 3], [f64; 3]) {
        let h = 1.0 / rate_hz;
        // The take loops; stay a step inside it so that t ± h exists.
        let span = (self.take.duration_s() - 2.0 * h).max(h);
        let t = h + (k as f64 * h) % span;
        let (q0, p0) = self.pelvis(t - h);
        let (q1, p1) = self.pelvis(t);
        let (q2, p2) = self.pelvis(t + h);
        let hf = h as f32;
        let a_world = (p2 - 2.0 * p1 + p0) / (hf * hf);
        let f = q1.inverse() * (a_world + Vec3::new(0.0, 0.0, GRAVITY_M_S2));
        let mut dq = q0.inverse() * q2;
        if dq.w < 0.0 {
            dq = -dq;
        }
        let (axis, angle) = dq.to_axis_angle();
        let w = if angle.is_finite() && axis.is_finite() {
            axis * (angle / (2.0 * hf))
        } else {
            Vec3::ZERO
        };
        let q = q1.normalize();
        (
            [q.w, q.x, q.y, q.z].map(f64::from),
            f.to_array().map(f64::from),
            w.to_array().map(f64::from),
        )
    }

    /// Plays the MTi until a stop condition or the port's end. Reads must time
    /// out quickly (a millisecond or so; [`run_tty`](Self::run_tty) sets it), or
    /// the pace suffers: timeouts and `WouldBlock` count as "nothing yet".
    pub fn run<P: Read + Write>(mut self, mut port: P) -> io::Result<EmitterReport> {
        let cfg = self.config.clone();
        let wall_start = Instant::now();
        let mut st = Playing {
            outputs: default_outputs(cfg.format, cfg.rate_hz),
            rate: f64::from(cfg.rate_hz.max(1)),
            measuring: cfg.measuring_at_start,
            t_start: Instant::now(),
            k_start: 0,
            k: 0,
            impairer: Impairer::new(Impairments {
                garbage: cfg.garbage,
                seed: cfg.seed,
                ..Impairments::default()
            }),
            out: Vec::with_capacity(256),
            payload: Vec::with_capacity(128),
            report: EmitterReport {
                samples_sent: 0,
                first_counter: None,
                last_counter: None,
                garbage_bursts: 0,
                garbage_bytes: 0,
                commands: 0,
                errors_sent: 0,
                write_timeouts: 0,
                stopped: StopReason::PortClosed,
            },
        };
        let mut decoder = FrameDecoder::new();
        let mut buf = [0u8; 512];
        let speed = if cfg.speed > 0.0 { cfg.speed } else { 1.0 };
        let stop = loop {
            if let Some(stop) = st.limit_reached(&cfg, wall_start) {
                break stop;
            }
            let due = st.t_start
                + Duration::from_secs_f64((st.k - st.k_start) as f64 / (st.rate * speed));
            if st.measuring && Instant::now() >= due {
                if !self.send_sample(&mut st, &mut port)? {
                    break StopReason::PortClosed;
                }
                continue;
            }
            let n = match port.read(&mut buf) {
                Ok(0) => break StopReason::PortClosed,
                Ok(n) => n,
                Err(e) if is_transient(&e) => continue,
                Err(_) => break StopReason::PortClosed,
            };
            let mut replies: Vec<(u8, Vec<u8>)> = Vec::new();
            decoder.feed(&buf[..n], |e| {
                let DecodeEvent::Frame(f) = e else { return };
                replies.extend(st.answer(cfg.device_id, f.message_id, f.data));
            });
            for (id, data) in replies {
                st.report.commands += 1;
                if id == mid::ERROR {
                    st.report.errors_sent += 1;
                }
                st.out.clear();
                encode_frame(MASTER_BUS_ID, id, &data, &mut st.out)
                    .map_err(|e| io::Error::new(ErrorKind::InvalidData, e))?;
                if !write(&mut port, &st.out, &mut st.report.write_timeouts) {
                    st.report.stopped = StopReason::PortClosed;
                    return Ok(st.report);
                }
            }
        };
        st.report.stopped = stop;
        Ok(st.report)
    }

    /// Sends sample `st.k` as MTData2 through the impairer; false once the port
    /// is gone.
    fn send_sample<P: Write>(&mut self, st: &mut Playing, port: &mut P) -> io::Result<bool> {
        st.payload.clear();
        let k = st.k;
        let counter = self.config.start_counter.wrapping_add(k as u16);
        let fine = self
            .config
            .start_time_fine
            .wrapping_add((k as f64 * 10_000.0 / st.rate).round() as u64 as u32);
        let (q, acc, gyr) = self.values(k, st.rate);
        let payload = &mut st.payload;
        for o in &st.outputs {
            let r = match data_id::kind(o.data_id) {
                data_id::PACKET_COUNTER => push_item(payload, o.data_id, &counter.to_be_bytes()),
                data_id::SAMPLE_TIME_FINE => push_item(payload, o.data_id, &fine.to_be_bytes()),
                data_id::QUATERNION => push_values(payload, o.data_id, &q),
                data_id::ACCELERATION => push_values(payload, o.data_id, &acc),
                data_id::RATE_OF_TURN => push_values(payload, o.data_id, &gyr),
                _ => Ok(()),
            };
            r.map_err(|e| io::Error::new(ErrorKind::InvalidData, e))?;
        }
        st.out.clear();
        encode_frame(MASTER_BUS_ID, mid::MTDATA2, &st.payload, &mut st.out)
            .map_err(|e| io::Error::new(ErrorKind::InvalidData, e))?;
        let mut closed = false;
        let report = &mut st.report;
        st.impairer.feed(&st.out, false, |bytes, junk| {
            if closed {
                return;
            }
            if junk {
                report.garbage_bursts += 1;
                report.garbage_bytes += bytes.len() as u64;
            }
            closed = !write(&mut *port, bytes, &mut report.write_timeouts);
        });
        if closed {
            return Ok(false);
        }
        report.first_counter.get_or_insert(counter);
        report.last_counter = Some(counter);
        report.samples_sent += 1;
        st.k += 1;
        Ok(true)
    }

    /// Runs on a pseudo-terminal or serial port, with the short read timeout
    /// [`run`](Self::run) needs.
    pub fn run_tty<P: SerialPort>(self, mut port: P) -> io::Result<EmitterReport> {
        port.set_timeout(Duration::from_millis(1))?;
        self.run(port)
    }

    /// Runs on the master side of `pty`; both sides stay open afterwards, so
    /// that a reader on the slave gets every byte before it sees the end.
    pub fn run_pty(self, pty: &mut PtyPair) -> io::Result<EmitterReport> {
        pty.master.set_timeout(Duration::from_millis(1))?;
        self.run(&mut pty.master)
    }
}

/// A pseudo-terminal pair for an emitter: the emitter plays the master, a
/// driver opens [`slave_path`](Self::slave_path). Creating one is not
/// thread-safe (`TTYPort::pair`): serialise the callers.
pub struct PtyPair {
    master: TTYPort,
    /// Held open so that the master does not read EIO before a driver opens the path.
    _slave: TTYPort,
    slave_path: String,
}

impl PtyPair {
    pub fn open() -> io::Result<PtyPair> {
        let (master, slave) = TTYPort::pair()?;
        let slave_path = slave
            .name()
            .ok_or_else(|| io::Error::other("the pseudo-terminal slave has no name"))?;
        Ok(PtyPair {
            master,
            _slave: slave,
            slave_path,
        })
    }

    pub fn slave_path(&self) -> &str {
        &self.slave_path
    }
}

/// The emitter's state while it plays: the mode and configuration the host
/// set, the pace reference, the buffers and the counts.
struct Playing {
    outputs: Vec<OutputSetting>,
    /// Output rate, Hz.
    rate: f64,
    measuring: bool,
    /// Pace reference: when sample `k_start` was due.
    t_start: Instant,
    k_start: u64,
    /// The next sample.
    k: u64,
    impairer: Impairer,
    out: Vec<u8>,
    payload: Vec<u8>,
    report: EmitterReport,
}

impl Playing {
    /// The stop condition met before the next turn, if any.
    fn limit_reached(&self, cfg: &MtiConfig, wall_start: Instant) -> Option<StopReason> {
        if let Some(limit) = cfg.wall_limit
            && wall_start.elapsed() >= limit
        {
            return Some(StopReason::WallLimit);
        }
        if cfg
            .max_samples
            .is_some_and(|n| self.report.samples_sent >= n)
        {
            return Some(StopReason::Samples);
        }
        if cfg
            .duration_s
            .is_some_and(|d| self.report.samples_sent as f64 / self.rate >= d)
        {
            return Some(StopReason::Duration);
        }
        None
    }

    /// The reply to one host message (none to WakeUpAck); the mode and the
    /// outputs follow it.
    fn answer(&mut self, device_id: u32, message_id: u8, data: &[u8]) -> Option<(u8, Vec<u8>)> {
        Some(match message_id {
            mid::GO_TO_CONFIG => {
                self.measuring = false;
                (mid::GO_TO_CONFIG_ACK, vec![])
            }
            mid::GO_TO_MEASUREMENT => {
                self.measuring = true;
                self.t_start = Instant::now();
                self.k_start = self.k;
                (mid::GO_TO_MEASUREMENT_ACK, vec![])
            }
            mid::REQ_DID => (mid::DEVICE_ID, device_id.to_be_bytes().to_vec()),
            mid::REQ_FW_REV => (mid::FIRMWARE_REV, vec![1, 0, 0]),
            mid::SET_BAUDRATE => (mid::SET_BAUDRATE_ACK, vec![]),
            mid::RESET => {
                self.measuring = false;
                (mid::RESET_ACK, vec![])
            }
            mid::WAKE_UP_ACK => return None,
            mid::SET_OUTPUT_CONFIGURATION => match decode_output_config(data) {
                Ok(settings) => {
                    let applied = apply(&settings);
                    if let Some(r) = applied
                        .iter()
                        .filter(|o| {
                            data_id::has_format(data_id::kind(o.data_id)) && !o.is_max_rate()
                        })
                        .map(|o| o.rate_hz)
                        .max()
                    {
                        self.rate = f64::from(r);
                    }
                    let mut p = Vec::new();
                    encode_output_config(&applied, &mut p);
                    self.outputs = applied;
                    (mid::SET_OUTPUT_CONFIGURATION_ACK, p)
                }
                Err(_) => (mid::ERROR, vec![mid::ERR_INVALID_PARAMETER]),
            },
            _ => (mid::ERROR, vec![mid::ERR_INVALID_MESSAGE]),
        })
    }
}

/// The settings the emitter applies: its supported outputs, frame bits cleared.
fn apply(settings: &[OutputSetting]) -> Vec<OutputSetting> {
    settings
        .iter()
        .filter(|o| SUPPORTED.contains(&data_id::kind(o.data_id)))
        .map(|o| OutputSetting::new(o.data_id & !0xC, o.rate_hz))
        .collect()
}

fn is_transient(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        ErrorKind::TimedOut | ErrorKind::WouldBlock | ErrorKind::Interrupted
    )
}

/// Writes all of `bytes`; false once the port is gone. A timeout (nobody
/// reading) cuts the frame and is counted, as a real serial line would lose it.
fn write<P: Write>(port: &mut P, bytes: &[u8], timeouts: &mut u64) -> bool {
    match port.write_all(bytes) {
        Ok(()) => true,
        Err(e) if is_transient(&e) => {
            *timeouts += 1;
            true
        }
        Err(_) => false,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::activity::Activity;
    use crate::session::session_subjects;
    use crate::take::TakeConfig;

    fn take() -> Take {
        let subject = &session_subjects(1, 3)[0];
        Take::new(subject, "walk", &TakeConfig::new(Activity::Walk, 4.0), 3)
    }

    #[test]
    fn the_report_line_says_what_was_sent_and_why_it_stopped() {
        let report = EmitterReport {
            samples_sent: 100,
            first_counter: Some(0),
            last_counter: Some(99),
            garbage_bursts: 2,
            garbage_bytes: 30,
            commands: 5,
            errors_sent: 1,
            write_timeouts: 0,
            stopped: StopReason::Duration,
        };
        assert_eq!(
            report.to_string(),
            "sent 100 samples (counters Some(0)..Some(99)), 2 garbage bursts (30 bytes), 5 commands answered (1 errors), 0 write timeouts, stopped: Duration"
        );
    }

    #[test]
    fn values_are_plausible_for_a_pelvis() {
        let mut e = MtiEmitter::new(take(), MtiConfig::default());
        let mut sum = Vec3::ZERO;
        for k in 0..300 {
            let (q, acc, gyr) = e.values(k, 100.0);
            let qn: f64 = q.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!((qn - 1.0).abs() < 1e-5);
            let a: f64 = acc.iter().map(|v| v * v).sum::<f64>().sqrt();
            assert!(a > 2.0 && a < 40.0, "sample {k}: |acc| {a}");
            assert!(
                gyr.iter().all(|w| w.is_finite() && w.abs() < 20.0),
                "{gyr:?}"
            );
            sum += Vec3::new(acc[0] as f32, acc[1] as f32, acc[2] as f32);
        }
        // On average the specific force is gravity, about 9.81 m/s².
        let mean = sum / 300.0;
        assert!((mean.length() - 9.81).abs() < 1.5, "{mean:?}");
    }
}
