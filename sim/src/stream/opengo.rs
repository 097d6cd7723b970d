//! Plays a simulated take's insoles as the OpenGo app's UDP output: one text
//! datagram per row of the app's timeline, both sides in one datagram (a side
//! that is not recording at that row writes `nan`).

use std::io;
use std::net::SocketAddr;
use std::sync::atomic::{AtomicBool, Ordering};

use underfoot_drivers::mvn_stream::Transport;
use underfoot_drivers::opengo::{
    OpenGoExport, Quantity, SideChannel, UdpChannel, UdpLayout, UdpSample,
};

use super::impair::{Impairer, Impairments};
use super::mvn::{EmitterReport, Sink};
use super::pace::{Pacer, SendLog, Sent};
use crate::take::Take;

#[derive(Clone, Debug)]
pub struct OpenGoEmitterConfig {
    pub to: SocketAddr,
    pub speed: f64,
    pub seconds: Option<f64>,
    /// Insole pairs, each from its own socket.
    pub senders: usize,
    pub layout: UdpLayout,
    pub impair: Impairments,
    /// Where to record when each row went out, per sender (`None`: not
    /// recorded).
    pub sends: Option<SendLog>,
}

impl OpenGoEmitterConfig {
    pub fn new(to: SocketAddr) -> OpenGoEmitterConfig {
        OpenGoEmitterConfig {
            to,
            speed: 1.0,
            seconds: None,
            senders: 1,
            layout: UdpLayout::all_channels(),
            impair: Impairments::default(),
            sends: None,
        }
    }
}

fn quantity(c: SideChannel) -> Quantity {
    match c {
        SideChannel::Pressure(i) => Quantity::Pressure(i + 1),
        SideChannel::Acceleration(a) => Quantity::Acceleration(a),
        SideChannel::Angular(a) => Quantity::AngularRate(a),
        SideChannel::TotalForce => Quantity::TotalForce,
        SideChannel::Cop(a) => Quantity::Cop(a),
    }
}

/// Row `j` of an export as a datagram's sample (NaN where a value is missing).
pub fn export_row(export: &OpenGoExport, j: usize) -> UdpSample {
    let mut s = UdpSample::missing();
    s.time_s = export.time_s[j];
    for channel in UdpLayout::all_channels().channels {
        let UdpChannel::Side(side, c) = channel else {
            continue;
        };
        let Some(col) = export.channel(side, quantity(c)) else {
            continue;
        };
        let v = if col.present[j] {
            col.values[j]
        } else {
            f32::NAN
        };
        let values = s.side_mut(side);
        match c {
            SideChannel::Pressure(i) => values.pressure_n_cm2[usize::from(i)] = v,
            SideChannel::Acceleration(a) => values.acceleration_g[usize::from(a)] = v,
            SideChannel::Angular(a) => values.angular_rate_dps[usize::from(a)] = v,
            SideChannel::TotalForce => values.total_force_n = v,
            SideChannel::Cop(a) => values.cop[usize::from(a)] = v,
        }
    }
    s
}

/// The rows an emitter sends of `export`: those of its first `seconds` of
/// time stamps (all for `None`).
fn rows_sent(export: &OpenGoExport, seconds: Option<f64>) -> usize {
    let t0 = export.time_s.first().copied().unwrap_or(0.0);
    match seconds {
        Some(s) => export.time_s.iter().take_while(|t| **t - t0 < s).count(),
        None => export.rows(),
    }
}

/// The time stamps of the app's 100 Hz grid that it skipped, as the real
/// app now and then does, among the rows an emitter with `seconds` sends:
/// never sent, a receiver counts them as lost.
pub fn rows_skipped(export: &OpenGoExport, seconds: Option<f64>) -> u64 {
    let rows = rows_sent(export, seconds);
    match (export.time_s.first(), rows.checked_sub(1)) {
        (Some(first), Some(last)) => {
            let grid = ((export.time_s[last] - first) * 100.0).round() as u64 + 1;
            grid.saturating_sub(rows as u64)
        }
        _ => 0,
    }
}

/// Sends the take's insole rows at the pace of their time column.
/// Blocking: run it on a thread of its own.
pub fn emit_opengo(
    take: &Take,
    cfg: &OpenGoEmitterConfig,
    stop: &AtomicBool,
) -> io::Result<EmitterReport> {
    let export = take.opengo();
    let rows = rows_sent(&export, cfg.seconds);
    let mut sinks = (0..cfg.senders.max(1))
        .map(|_| Sink::open(cfg.to, Transport::Udp))
        .collect::<io::Result<Vec<_>>>()?;
    let mut faults: Vec<Impairer> = (0..sinks.len())
        .map(|k| {
            let mut p = cfg.impair;
            p.seed = p.seed.wrapping_add(k as u64);
            Impairer::new(p)
        })
        .collect();
    let pace = Pacer::new(cfg.speed);
    let mut report = EmitterReport {
        start_utc_ns: underfoot_drivers::stamp::utc_now_ns(),
        ..EmitterReport::default()
    };
    let mut datagram = Vec::with_capacity(512);
    let mut sent: Vec<Sent> = Vec::new();
    for j in 0..rows {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        let sample = export_row(&export, j);
        cfg.layout.write_datagram(&sample, &mut datagram);
        // On the suit's timeline, as a real app streams: emitters started
        // together then send a take's moments together.
        pace.wait(take.schedule.app.to_suit(sample.time_s));
        for (k, (sink, imp)) in sinks.iter_mut().zip(&mut faults).enumerate() {
            if let Some(log) = &cfg.sends {
                sent.push(Sent {
                    sample: j as u64,
                    sender: k,
                    at_s: log.now_s(),
                });
            }
            if cfg.impair.is_none() {
                sink.send(&datagram)?;
                report.datagrams += 1;
            } else {
                let mut out: Vec<Vec<u8>> = Vec::new();
                imp.feed(&datagram, j + 1 == rows, |b, _| out.push(b.to_vec()));
                for b in out {
                    sink.send(&b)?;
                    report.datagrams += 1;
                }
            }
        }
        report.samples += 1;
    }
    for f in &faults {
        report.injected.add(&f.injected);
    }
    if let Some(log) = &cfg.sends {
        log.extend(sent);
    }
    report.wall_s = pace.start().elapsed().as_secs_f64();
    Ok(report)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A simulated take's export with the time column given (all that the
    /// counts read).
    fn export(time_s: Vec<f64>) -> OpenGoExport {
        let subject = &crate::session::session_subjects(1, 1)[0];
        let take = Take::new(
            subject,
            "t",
            &crate::take::TakeConfig::new(crate::Activity::Idle, 1.0),
            1,
        );
        OpenGoExport {
            time_s,
            ..take.opengo()
        }
    }

    #[test]
    fn a_skipped_time_stamp_is_counted_within_the_rows_sent() {
        // 0.00 .. 0.08 s without 0.02, 0.04 and 0.07: three skipped.
        let e = export(vec![0.0, 0.01, 0.03, 0.05, 0.06, 0.08]);
        assert_eq!(rows_skipped(&e, None), 3);
        // The first 0.05 s send 0.00, 0.01, 0.03: 0.02 skipped.
        assert_eq!(rows_sent(&e, Some(0.05)), 3);
        assert_eq!(rows_skipped(&e, Some(0.05)), 1);
        assert_eq!(rows_skipped(&export(Vec::new()), None), 0);
        assert_eq!(rows_skipped(&export(vec![0.0, 0.01, 0.02]), None), 0);
    }
}
