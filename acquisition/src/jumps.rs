//! Live confirmation of the sync jumps: each device's body-weight signal
//! goes through the sync crate's own flight detector, so that the operator
//! knows during the take that the jump the sync will need was seen.

use std::collections::VecDeque;

use underfoot_sync::detect::body_jumps;
use underfoot_sync::force::lowpass_rows;

use crate::samples::G_M_S2;

/// Seconds of signal kept: a jump with quiet standing on either side.
const WINDOW_S: f64 = 8.0;
/// How often the detector runs, s.
const EVERY_S: f64 = 0.25;
/// A jump is judged once this much signal follows its landing (the quiet
/// standing after it), s.
const SETTLE_S: f64 = 1.8;
/// The low-pass before detection, s: the sync's own scale.
const SIGMA_S: f64 = 0.02;
/// Below this quality a flight is a step or a hop, not a sync jump (the
/// sync's own cut).
const MIN_QUALITY: f64 = 0.2;

/// What the signal of a device is.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Signal {
    /// Body weights directly (insole force, an accelerometer's specific force in g).
    BodyWeights,
    /// A height in metres whose second derivative is the body's acceleration
    /// (the suit's segment origins).
    Height,
}

/// A jump seen live, host seconds since the take's start.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LiveJump {
    pub takeoff_s: f64,
    pub landing_s: f64,
    pub quality: f64,
}

pub struct JumpWatch {
    signal: Signal,
    /// (device time s, host time s, value).
    buf: VecDeque<(f64, f64, f32)>,
    last_run_host_s: f64,
    last_landing_host_s: f64,
}

impl JumpWatch {
    pub fn new(signal: Signal) -> JumpWatch {
        JumpWatch {
            signal,
            buf: VecDeque::new(),
            last_run_host_s: f64::NEG_INFINITY,
            last_landing_host_s: f64::NEG_INFINITY,
        }
    }

    /// Adds a sample; returns a jump when one has just been confirmed.
    /// `device_s` is the device's time where it has one (regular, so that a
    /// second derivative is not amplified host jitter).
    pub fn push(&mut self, device_s: Option<f64>, host_s: f64, value: f32) -> Option<LiveJump> {
        let t = device_s.unwrap_or(host_s);
        if let Some(&(last, _, _)) = self.buf.back()
            && t <= last
        {
            // A device clock that stepped back starts a new window.
            if t < last - 1.0 {
                self.buf.clear();
            } else {
                return None;
            }
        }
        self.buf.push_back((t, host_s, value));
        while self.buf.front().is_some_and(|&(a, _, _)| t - a > WINDOW_S) {
            self.buf.pop_front();
        }
        if host_s - self.last_run_host_s < EVERY_S {
            return None;
        }
        self.last_run_host_s = host_s;
        self.detect()
    }

    fn detect(&mut self) -> Option<LiveJump> {
        let n = self.buf.len();
        let (t0, tn) = (self.buf.front()?.0, self.buf.back()?.0);
        if n < 20 || tn - t0 < 4.0 {
            return None;
        }
        let t: Vec<f64> = self.buf.iter().map(|x| x.0).collect();
        let v: Vec<f32> = self.buf.iter().map(|x| x.2).collect();
        let smooth = lowpass_rows(&t, &v, SIGMA_S, 0.5);
        let bw: Vec<f32> = match self.signal {
            Signal::BodyWeights => smooth,
            Signal::Height => (0..n)
                .map(|i| {
                    if i == 0 || i + 1 == n {
                        return f32::NAN;
                    }
                    let (h0, h1) = (t[i] - t[i - 1], t[i + 1] - t[i]);
                    let d1 = f64::from(smooth[i] - smooth[i - 1]) / h0;
                    let d2 = f64::from(smooth[i + 1] - smooth[i]) / h1;
                    let a = 2.0 * (d2 - d1) / (h0 + h1);
                    1.0 + (a as f32) / G_M_S2
                })
                .collect(),
        };
        // Device time to host time: the least-delayed arrival's offset.
        let offset = self
            .buf
            .iter()
            .map(|&(d, h, _)| h - d)
            .fold(f64::INFINITY, f64::min);
        let mut found = None;
        for j in body_jumps(&t, &bw) {
            let landing_host = j.landing_s + offset;
            if j.quality > MIN_QUALITY
                && j.landing_s < tn - SETTLE_S
                && landing_host > self.last_landing_host_s + 0.3
            {
                self.last_landing_host_s = landing_host;
                found = Some(LiveJump {
                    takeoff_s: j.takeoff_s + offset,
                    landing_s: landing_host,
                    quality: j.quality,
                });
            }
        }
        found
    }
}

/// Jumps seen by several devices within `tolerance_s` of each other, as take
/// times (their mean landing): the recorder's confirmation. With one device
/// able to see jumps, its own jumps are confirmed.
pub fn confirmed(per_device: &[Vec<LiveJump>], tolerance_s: f64) -> Vec<f64> {
    let watching: Vec<&Vec<LiveJump>> = per_device.iter().filter(|v| !v.is_empty()).collect();
    let need = per_device.len().min(2);
    let mut all: Vec<f64> = watching
        .iter()
        .flat_map(|v| v.iter().map(|j| j.landing_s))
        .collect();
    all.sort_by(f64::total_cmp);
    let mut out: Vec<f64> = Vec::new();
    let mut i = 0;
    while i < all.len() {
        let mut k = i;
        while k + 1 < all.len() && all[k + 1] - all[i] <= tolerance_s {
            k += 1;
        }
        let devices = per_device
            .iter()
            .filter(|v| {
                v.iter()
                    .any(|j| (j.landing_s - all[i]).abs() <= tolerance_s)
            })
            .count();
        if devices >= need.max(1) {
            out.push(all[i..=k].iter().sum::<f64>() / (k - i + 1) as f64);
        }
        i = k + 1;
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Standing, a 0.4 s flight at 5 s, standing: a body weight trace.
    fn trace(t: f64) -> f32 {
        if (5.0..5.4).contains(&t) { 0.0 } else { 1.0 }
    }

    #[test]
    fn a_jump_in_body_weights_is_confirmed_once_after_it_settles() {
        let mut w = JumpWatch::new(Signal::BodyWeights);
        let mut seen = Vec::new();
        for i in 0..1000 {
            let t = i as f64 / 100.0;
            if let Some(j) = w.push(Some(t), t + 0.003, trace(t)) {
                seen.push((t, j));
            }
        }
        assert_eq!(seen.len(), 1, "{seen:?}");
        let (when, j) = seen[0];
        assert!((j.takeoff_s - 5.003).abs() < 0.03, "{j:?}");
        assert!((j.landing_s - 5.403).abs() < 0.03, "{j:?}");
        assert!(
            when > 5.4 + SETTLE_S && when < 5.4 + SETTLE_S + 0.3,
            "{when}"
        );
    }

    #[test]
    fn a_free_fall_in_height_reads_as_a_flight() {
        // Ballistic flight of 0.4 s: h = v t - g t² / 2 with v = g 0.2.
        let g = f64::from(G_M_S2);
        let h = |t: f64| -> f32 {
            if (5.0..5.4).contains(&t) {
                let s = t - 5.0;
                (1.0 + g * 0.2 * s - 0.5 * g * s * s) as f32
            } else {
                1.0
            }
        };
        let mut w = JumpWatch::new(Signal::Height);
        let mut n = 0;
        for i in 0..(10 * 240) {
            let t = i as f64 / 240.0;
            if w.push(Some(t), t, h(t)).is_some() {
                n += 1;
            }
        }
        assert_eq!(n, 1);
    }

    #[test]
    fn walking_steps_are_not_jumps() {
        // One foot's force drops to zero in each swing: never both at once.
        let mut w = JumpWatch::new(Signal::BodyWeights);
        for i in 0..1000 {
            let t = i as f64 / 100.0;
            let v = 1.0 + 0.2 * (t * 2.0 * std::f64::consts::PI).sin() as f32;
            assert!(w.push(Some(t), t, v).is_none());
        }
    }

    #[test]
    fn confirmation_needs_two_devices_to_agree() {
        let j = |l: f64| LiveJump {
            takeoff_s: l - 0.4,
            landing_s: l,
            quality: 1.0,
        };
        let a = vec![j(5.0), j(30.0)];
        let b = vec![j(5.2)];
        let c = confirmed(&[a.clone(), b], 1.0);
        assert_eq!(c.len(), 1);
        assert!((c[0] - 5.1).abs() < 1e-9);
        assert_eq!(confirmed(&[a], 1.0), vec![5.0, 30.0]);
    }
}
