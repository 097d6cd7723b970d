//! Plays a simulated take as the MVN Network Streamer sends it: per suit
//! frame a pose (02) and a time code (25), optionally linear (21) and angular
//! (22) kinematics and the centre of mass (24), with metadata (12) every
//! second and the scaled body (13) at the start, over UDP or TCP.

use std::io::{self, Write};
use std::net::{SocketAddr, TcpStream, UdpSocket};
use std::sync::atomic::{AtomicBool, Ordering};

use glam::{Quat, Vec3};
use underfoot_drivers::mvn_stream::{
    AngularItem, Body, CentreOfMass, Encoder, Header, LinearItem, MessageType, QuatItem, ScaleInfo,
    Transport,
};
use underfoot_drivers::{SEGMENT_COUNT, Segment};

use super::impair::{Impairer, Impairments, Injected};
use super::pace::{Pacer, SendLog, Sent};
use crate::pose::Pose;
use crate::take::Take;

/// Which optional messages go out with every pose.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct MvnExtras {
    pub linear: bool,
    pub angular: bool,
    pub centre_of_mass: bool,
}

/// An optional message type that is not 21, 22 or 24.
#[derive(Debug, thiserror::Error, PartialEq, Eq)]
#[error("--extras {0}: expected 21, 22 or 24")]
pub struct UnknownExtra(pub u8);

impl MvnExtras {
    /// The extras by their message types, as `sim stream mvn --extras` lists
    /// them: 21 (linear), 22 (angular), 24 (centre of mass).
    pub fn from_types(types: &[u8]) -> Result<MvnExtras, UnknownExtra> {
        let mut extras = MvnExtras::default();
        for &t in types {
            match t {
                21 => extras.linear = true,
                22 => extras.angular = true,
                24 => extras.centre_of_mass = true,
                other => return Err(UnknownExtra(other)),
            }
        }
        Ok(extras)
    }
}

#[derive(Clone, Debug)]
pub struct MvnEmitterConfig {
    pub to: SocketAddr,
    pub transport: Transport,
    /// 1: real time; larger: faster; 0: as fast as possible.
    pub speed: f64,
    /// Stop after this much take time (the whole take if `None`).
    pub seconds: Option<f64>,
    /// Suits, each from its own socket (character IDs 0, 1, ... within one
    /// sender when `characters_per_sender` > 1).
    pub senders: usize,
    pub characters_per_sender: u8,
    pub extras: MvnExtras,
    /// Add 40 finger segments (the hands' poses) to each pose.
    pub fingers: bool,
    /// Fragment messages above this many payload bytes.
    pub max_payload: usize,
    pub impair: Impairments,
    /// Where to record when each pose (02) went out, per sender and
    /// character (`None`: not recorded).
    pub sends: Option<SendLog>,
}

impl MvnEmitterConfig {
    pub fn new(to: SocketAddr) -> MvnEmitterConfig {
        MvnEmitterConfig {
            to,
            transport: Transport::Udp,
            speed: 1.0,
            seconds: None,
            senders: 1,
            characters_per_sender: 1,
            extras: MvnExtras::default(),
            fingers: false,
            max_payload: 1400,
            impair: Impairments::default(),
            sends: None,
        }
    }
}

/// What an emitter sent.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct EmitterReport {
    /// Samples per sender and character (suit frames, insole rows).
    pub samples: u64,
    /// Datagrams (or TCP messages) written, over every sender.
    pub datagrams: u64,
    /// Faults injected, over every sender.
    pub injected: Injected,
    /// UTC of take time 0 at the pace (ns since the Unix epoch): a sample at
    /// take time t was due at `start_utc_ns + t / speed`.
    pub start_utc_ns: i64,
    /// Wall-clock seconds the emitter ran.
    pub wall_s: f64,
    /// The receiver closed its TCP connection, which ended the emitter.
    pub receiver_closed: bool,
}

/// `1200 samples, 2410 datagrams in 5.25 s; injected: dropped 3, reordered
/// 2, duplicated 1, garbage 4`: `sim stream mvn|opengo`'s line.
impl std::fmt::Display for EmitterReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let i = self.injected;
        write!(
            f,
            "{} samples, {} datagrams in {:.2} s; injected: dropped {}, reordered {}, duplicated {}, garbage {}",
            self.samples,
            self.datagrams,
            self.wall_s,
            i.dropped,
            i.reordered,
            i.duplicated,
            i.garbage
        )
    }
}

/// As `sim stream mvn|opengo --json` prints it: `samples`, `datagrams`,
/// `wall_s`, `receiver_closed` and `injected` (`dropped`, `reordered`,
/// `duplicated`, `garbage`).
impl serde::Serialize for EmitterReport {
    fn serialize<S: serde::Serializer>(&self, s: S) -> Result<S::Ok, S::Error> {
        use serde::ser::SerializeStruct;
        #[derive(serde::Serialize)]
        struct Faults {
            dropped: u64,
            reordered: u64,
            duplicated: u64,
            garbage: u64,
        }
        let i = self.injected;
        let mut m = s.serialize_struct("EmitterReport", 5)?;
        m.serialize_field("samples", &self.samples)?;
        m.serialize_field("datagrams", &self.datagrams)?;
        m.serialize_field("wall_s", &self.wall_s)?;
        m.serialize_field("receiver_closed", &self.receiver_closed)?;
        m.serialize_field(
            "injected",
            &Faults {
                dropped: i.dropped,
                reordered: i.reordered,
                duplicated: i.duplicated,
                garbage: i.garbage,
            },
        )?;
        m.end()
    }
}

/// A TCP peer that went away: the end of an emitter's run, not a failure.
pub(crate) fn receiver_closed(e: &io::Error) -> bool {
    matches!(
        e.kind(),
        io::ErrorKind::BrokenPipe
            | io::ErrorKind::ConnectionReset
            | io::ErrorKind::ConnectionAborted
    )
}

pub(crate) enum Sink {
    Udp(UdpSocket),
    Tcp(TcpStream),
}

impl Sink {
    pub(crate) fn open(to: SocketAddr, transport: Transport) -> io::Result<Sink> {
        Ok(match transport {
            Transport::Udp => {
                let local: SocketAddr = if to.is_ipv4() {
                    "0.0.0.0:0".parse().expect("literal address")
                } else {
                    "[::]:0".parse().expect("literal address")
                };
                let s = UdpSocket::bind(local)?;
                s.connect(to)?;
                Sink::Udp(s)
            }
            Transport::Tcp => {
                let s = TcpStream::connect(to)?;
                s.set_nodelay(true)?;
                Sink::Tcp(s)
            }
        })
    }

    pub(crate) fn send(&mut self, bytes: &[u8]) -> io::Result<()> {
        match self {
            Sink::Udp(s) => {
                // A full socket buffer (ENOBUFS) is a loss on the wire, not a
                // reason to stop the emitter.
                match s.send(bytes) {
                    Ok(_) => Ok(()),
                    Err(e) if e.raw_os_error() == Some(105) => Ok(()),
                    Err(e) if e.kind() == io::ErrorKind::ConnectionRefused => Ok(()),
                    Err(e) => Err(e),
                }
            }
            Sink::Tcp(s) => s.write_all(bytes),
        }
    }
}

/// The MVN time code text, "HH:MM:SS.mmm".
pub fn time_code(t_s: f64) -> String {
    let ms = (t_s.max(0.0) * 1000.0).round() as u64;
    format!(
        "{:02}:{:02}:{:02}.{:03}",
        ms / 3_600_000,
        ms / 60_000 % 60,
        ms / 1000 % 60,
        ms % 1000
    )
}

fn arr3(v: Vec3) -> [f32; 3] {
    v.to_array()
}

fn wxyz(q: Quat) -> [f32; 4] {
    [q.w, q.x, q.y, q.z]
}

/// Angular velocity (rad/s, world frame) taking `a` to `b` in `dt` seconds.
fn angular_velocity(a: Quat, b: Quat, dt: f32) -> Vec3 {
    let mut d = b * a.inverse();
    if d.w < 0.0 {
        d = -d;
    }
    let (axis, angle) = d.to_axis_angle();
    if angle.is_finite() && axis.is_finite() {
        axis * angle / dt
    } else {
        Vec3::ZERO
    }
}

/// The messages of one suit frame, from the poses around it.
pub struct FrameMessages {
    /// 02: every segment's position and orientation.
    pub pose: Body,
    /// 22: positions, velocities and accelerations.
    pub linear: Body,
    /// 23: orientations, angular velocities and accelerations.
    pub angular: Body,
    /// 24: the centre of mass with its velocity and acceleration.
    pub com: Body,
}

/// The messages of the frame whose pose is `w[1]`, with `w[0]` and `w[2]` the
/// poses `dt` seconds before and after it (central differences); public so
/// that tests of a recorded stream compare against what was sent.
pub fn frame_messages(w: &[Pose; 3], dt: f32, fingers: bool) -> FrameMessages {
    let [a, b, c] = w;
    let mut pose: Vec<QuatItem> = (0..SEGMENT_COUNT)
        .map(|s| QuatItem {
            segment_id: s as i32 + 1,
            position_m: arr3(b.positions_m[s]),
            orientation_wxyz: wxyz(b.orientations[s]),
        })
        .collect();
    if fingers {
        // The simulator has no fingers: each follows its hand.
        for (hand, first_id) in [(Segment::LeftHand, 24), (Segment::RightHand, 44)] {
            let h = hand.index();
            pose.extend((0..20).map(|k| QuatItem {
                segment_id: first_id + k,
                position_m: arr3(b.positions_m[h]),
                orientation_wxyz: wxyz(b.orientations[h]),
            }));
        }
    }
    let linear = (0..SEGMENT_COUNT)
        .map(|s| LinearItem {
            segment_id: s as i32 + 1,
            position_m: arr3(b.positions_m[s]),
            velocity_m_s: arr3((c.positions_m[s] - a.positions_m[s]) / (2.0 * dt)),
            acceleration_m_s2: arr3(
                (c.positions_m[s] - 2.0 * b.positions_m[s] + a.positions_m[s]) / (dt * dt),
            ),
        })
        .collect();
    let angular = (0..SEGMENT_COUNT)
        .map(|s| {
            let w0 = angular_velocity(a.orientations[s], b.orientations[s], dt);
            let w1 = angular_velocity(b.orientations[s], c.orientations[s], dt);
            AngularItem {
                segment_id: s as i32 + 1,
                orientation_wxyz: wxyz(b.orientations[s]),
                angular_velocity_rad_s: arr3((w0 + w1) / 2.0),
                angular_acceleration_rad_s2: arr3((w1 - w0) / dt),
            }
        })
        .collect();
    let com = CentreOfMass {
        position_m: arr3(b.com_m),
        velocity_m_s: Some(arr3((c.com_m - a.com_m) / (2.0 * dt))),
        acceleration_m_s2: Some(arr3((c.com_m - 2.0 * b.com_m + a.com_m) / (dt * dt))),
    };
    FrameMessages {
        pose: Body::PoseQuaternion(pose),
        linear: Body::LinearKinematics(linear),
        angular: Body::AngularKinematics(angular),
        com: Body::CentreOfMass(com),
    }
}

/// The scaled body as MVN sends it: segment origins in the rest pose
/// (identity orientations), from which a receiver rebuilds the skeleton.
pub fn scale_info(take: &Take) -> ScaleInfo {
    let skeleton = &take.subject.skeleton;
    let rest = skeleton.forward_kinematics(
        skeleton.offsets_m[0],
        &[glam::Quat::IDENTITY; SEGMENT_COUNT],
    );
    ScaleInfo {
        segments: Segment::ALL
            .iter()
            .map(|s| (s.label().to_string(), arr3(rest[s.index()])))
            .collect(),
        points: Vec::new(),
    }
}

/// One sender's faults, kept per character and message type (the streams a
/// receiver tracks by sample counter), so that every fault is observable.
struct Faults {
    by_type: Vec<((u8, MessageType), Impairer)>,
    seed: u64,
    p: Impairments,
}

impl Faults {
    fn get(&mut self, character: u8, t: MessageType) -> &mut Impairer {
        let key = (character, t);
        let i = match self.by_type.iter().position(|(k, _)| *k == key) {
            Some(i) => i,
            None => {
                let mut p = self.p;
                p.seed = self.seed ^ (u64::from(t.code()) << 32) ^ (u64::from(character) << 40);
                self.by_type.push((key, Impairer::new(p)));
                self.by_type.len() - 1
            }
        };
        &mut self.by_type[i].1
    }

    fn injected(&self) -> Injected {
        let mut t = Injected::default();
        for (_, i) in &self.by_type {
            t.add(&i.injected);
        }
        t
    }
}

/// Sends the take until it ends, `cfg.seconds` pass or `stop` is set.
/// Blocking: run it on a thread of its own.
pub fn emit_mvn(
    take: &Take,
    cfg: &MvnEmitterConfig,
    stop: &AtomicBool,
) -> io::Result<EmitterReport> {
    let rate = take.suit_rate_hz();
    let dt = (1.0 / rate) as f32;
    let frames = match cfg.seconds {
        Some(s) => ((s * rate).round() as usize).min(take.suit_frames),
        None => take.suit_frames,
    };
    let mut sinks = (0..cfg.senders.max(1))
        .map(|_| Sink::open(cfg.to, cfg.transport))
        .collect::<io::Result<Vec<_>>>()?;
    let mut faults: Vec<Faults> = (0..sinks.len())
        .map(|k| Faults {
            by_type: Vec::new(),
            seed: cfg.impair.seed.wrapping_add(k as u64),
            p: cfg.impair,
        })
        .collect();
    let mut encoder = Encoder::new();
    let mut packets: Vec<Vec<u8>> = Vec::new();
    let scale = Body::Scale(scale_info(take));
    let pace = Pacer::new(cfg.speed);
    let start_utc_ns = underfoot_drivers::stamp::utc_now_ns();
    let mut report = EmitterReport {
        start_utc_ns,
        ..EmitterReport::default()
    };
    let mut sent: Vec<Sent> = Vec::new();
    let characters = usize::from(cfg.characters_per_sender.max(1));
    let at = |i: isize| take.pose(i as f64 / rate);
    let mut window: [Pose; 3] = [at(-1), at(0), at(1)];
    for i in 0..frames {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let t = i as f64 / rate;
        let last = i + 1 == frames;
        let m = frame_messages(&window, dt, cfg.fingers);
        let mut bodies: Vec<(&Body, bool)> = vec![(&m.pose, true)];
        let tc = Body::TimeCode(time_code(t));
        bodies.push((&tc, true));
        if cfg.extras.linear {
            bodies.push((&m.linear, true));
        }
        if cfg.extras.angular {
            bodies.push((&m.angular, true));
        }
        if cfg.extras.centre_of_mass {
            bodies.push((&m.com, true));
        }
        let meta;
        if i % (rate.round() as usize).max(1) == 0 {
            meta = Body::Metadata(vec![
                ("name".into(), take.subject.subject.id.clone()),
                ("xmid".into(), format!("{:08X}", take.seed as u32)),
                ("color".into(), "FF8000".into()),
            ]);
            bodies.push((&meta, false));
        }
        if i == 0 {
            bodies.push((&scale, false));
        }
        pace.wait(t);
        let mut send_frame = || -> io::Result<()> {
            for (s, sink) in sinks.iter_mut().enumerate() {
                for character in 0..cfg.characters_per_sender.max(1) {
                    for &(body, per_sample) in &bodies {
                        let mut h =
                            Header::new(body.message_type(), i as u32, (t * 1000.0).round() as u32);
                        h.character = character;
                        h.body_segments = SEGMENT_COUNT as u8;
                        h.finger_segments = if cfg.fingers { 40 } else { 0 };
                        packets.clear();
                        encoder
                            .encode(&h, body, cfg.max_payload, |d| packets.push(d.to_vec()))
                            .map_err(|e| io::Error::new(io::ErrorKind::InvalidInput, e))?;
                        if let Some(log) = &cfg.sends
                            && body.message_type() == MessageType::PoseQuaternion
                        {
                            sent.push(Sent {
                                sample: u64::from(h.sample_counter),
                                sender: s * characters + usize::from(character),
                                at_s: log.now_s(),
                            });
                        }
                        if per_sample && !cfg.impair.is_none() {
                            // A message's fragments share its fate.
                            let imp = faults[s].get(character, body.message_type());
                            let mut out: Vec<Vec<u8>> = Vec::new();
                            imp.feed_group(&packets, last, |b, _| out.push(b.to_vec()));
                            for b in out {
                                sink.send(&b)?;
                                report.datagrams += 1;
                            }
                        } else {
                            for p in &packets {
                                sink.send(p)?;
                                report.datagrams += 1;
                            }
                        }
                    }
                }
            }
            Ok(())
        };
        match send_frame() {
            Ok(()) => {}
            Err(e) if receiver_closed(&e) => {
                report.receiver_closed = true;
                break;
            }
            Err(e) => return Err(e),
        }
        report.samples += 1;
        window.rotate_left(1);
        window[2] = at(i as isize + 2);
    }
    for f in &faults {
        report.injected.add(&f.injected());
    }
    if let Some(log) = &cfg.sends {
        log.extend(sent);
    }
    report.wall_s = pace.start().elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod json_tests {
    use super::*;

    #[test]
    fn a_report_serialises_as_sim_stream_prints_it() {
        let report = EmitterReport {
            samples: 1200,
            datagrams: 2410,
            injected: Injected {
                sent: 2400,
                dropped: 3,
                reordered: 2,
                duplicated: 1,
                garbage: 4,
            },
            start_utc_ns: 1_700_000_000_000_000_000,
            wall_s: 5.25,
            receiver_closed: false,
        };
        assert_eq!(
            serde_json::to_string(&report).unwrap(),
            concat!(
                r#"{"samples":1200,"datagrams":2410,"wall_s":5.25,"receiver_closed":false,"#,
                r#""injected":{"dropped":3,"reordered":2,"duplicated":1,"garbage":4}}"#
            )
        );
        assert_eq!(
            report.to_string(),
            "1200 samples, 2410 datagrams in 5.25 s; injected: dropped 3, reordered 2, duplicated 1, garbage 4"
        );
    }

    #[test]
    fn extras_by_their_message_types() {
        assert_eq!(MvnExtras::from_types(&[]), Ok(MvnExtras::default()));
        assert_eq!(
            MvnExtras::from_types(&[24, 21, 21]),
            Ok(MvnExtras {
                linear: true,
                angular: false,
                centre_of_mass: true
            })
        );
        assert_eq!(MvnExtras::from_types(&[22, 23]), Err(UnknownExtra(23)));
        assert_eq!(
            UnknownExtra(23).to_string(),
            "--extras 23: expected 21, 22 or 24"
        );
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn time_codes_are_hours_minutes_seconds_and_milliseconds() {
        assert_eq!(time_code(0.0), "00:00:00.000");
        assert_eq!(time_code(62.345), "00:01:02.345");
        assert_eq!(time_code(3723.0041), "01:02:03.004");
    }

    #[test]
    fn angular_velocity_of_a_known_turn() {
        let a = Quat::IDENTITY;
        let b = Quat::from_rotation_z(0.01);
        let w = angular_velocity(a, b, 0.01);
        assert!((w - Vec3::new(0.0, 0.0, 1.0)).length() < 1e-3, "{w}");
    }
}
