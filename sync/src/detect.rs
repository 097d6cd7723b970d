//! Finding the sync jumps: flights, where a signal reads about 0.
//!
//! In flight the feet carry no load (the insoles' force and the suit's
//! `1 + a_z / g` of the centre of mass read about 0 body weights) and an
//! accelerometer on the foot is in free fall (about 0 g); ordinary steps never
//! unload both feet at once, and a take's larger peaks (running, hopping
//! landings) do not matter because detection looks for the absence of force,
//! not for a peak. The sync jumps are the first and the last flight bracketed by
//! quiet standing; a hop bout or an activity of jumps in between is not
//! mistaken for them.

use serde::Serialize;

/// Below this a signal is taken to be in flight (body weights of force, or g of
/// an accelerometer).
pub const FLIGHT_G: f32 = 0.35;
/// Takeoff and landing are where the signal crosses this level (same units).
const EDGE_G: f32 = 0.5;
const MIN_FLIGHT_S: f64 = 0.15;
const MAX_FLIGHT_S: f64 = 0.7;

/// A flight in one signal.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Flight {
    pub takeoff_s: f64,
    pub landing_s: f64,
    pub min_g: f32,
}

/// A jump seen by one device (both feet in flight), on that device's clock.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct JumpEvent {
    pub takeoff_s: f64,
    pub landing_s: f64,
    /// 0..1: depth of the free fall, agreement of the feet, quiet standing around.
    pub quality: f64,
}

impl JumpEvent {
    pub fn centre_s(&self) -> f64 {
        0.5 * (self.takeoff_s + self.landing_s)
    }

    pub fn flight_s(&self) -> f64 {
        self.landing_s - self.takeoff_s
    }
}

/// Samples up to this far apart are bridged inside a flight and across its
/// edges, seconds: an export's gaps are 1-7 rows (up to 80 ms between the rows
/// either side), and a gap over an edge still leaves the flight to be paired.
const BRIDGE_S: f64 = 0.1;

/// Free falls of a signal sampled at `t` (NaN where missing; gaps of up to
/// [`BRIDGE_S`] inside a flight are bridged).
pub fn flights(t: &[f64], g: &[f32]) -> Vec<Flight> {
    let n = t.len().min(g.len());
    let mut out = Vec::new();
    let mut i = 0;
    while i < n {
        if g[i].is_nan() || g[i] >= FLIGHT_G {
            i += 1;
            continue;
        }
        let start = i;
        let mut end = i;
        let mut j = i + 1;
        while j < n {
            if g[j] < FLIGHT_G {
                end = j;
            } else if !(g[j].is_nan() && t[j] - t[end] <= BRIDGE_S) {
                break;
            }
            j += 1;
        }
        i = end + 1;
        let takeoff = crossing_before(t, g, start);
        let landing = crossing_after(t, g, end);
        let (Some(takeoff), Some(landing)) = (takeoff, landing) else {
            continue;
        };
        let d = landing - takeoff;
        if (MIN_FLIGHT_S..=MAX_FLIGHT_S).contains(&d) {
            let min_g = g[start..=end]
                .iter()
                .copied()
                .filter(|x| !x.is_nan())
                .fold(f32::INFINITY, f32::min);
            out.push(Flight {
                takeoff_s: takeoff,
                landing_s: landing,
                min_g,
            });
        }
    }
    out
}

/// Time where the signal falls through `EDGE_G` just before sample `i`, across
/// missing samples of up to [`BRIDGE_S`].
fn crossing_before(t: &[f64], g: &[f32], i: usize) -> Option<f64> {
    let mut k = i;
    while k > 0 && i - k <= 20 {
        let j = (0..k).rev().find(|&j| !g[j].is_nan())?;
        if t[k] - t[j] > BRIDGE_S {
            return None;
        }
        let (a, b) = (g[j], g[k]);
        if a >= EDGE_G && b < EDGE_G {
            return Some(lerp_time(t[j], t[k], a, b));
        }
        k = j;
    }
    None
}

/// Time where the signal rises through `EDGE_G` just after sample `i`, across
/// missing samples of up to [`BRIDGE_S`].
fn crossing_after(t: &[f64], g: &[f32], i: usize) -> Option<f64> {
    let n = t.len().min(g.len());
    let mut k = i;
    while k + 1 < n && k - i <= 20 {
        let j = (k + 1..n).find(|&j| !g[j].is_nan())?;
        if t[j] - t[k] > BRIDGE_S {
            return None;
        }
        let (a, b) = (g[k], g[j]);
        if a < EDGE_G && b >= EDGE_G {
            return Some(lerp_time(t[k], t[j], a, b));
        }
        k = j;
    }
    None
}

fn lerp_time(t0: f64, t1: f64, a: f32, b: f32) -> f64 {
    let f = f64::from((EDGE_G - a) / (b - a));
    t0 + f.clamp(0.0, 1.0) * (t1 - t0)
}

/// Standard deviation of the signal over `[a, b]` (seconds), or `None` without data.
fn spread(t: &[f64], g: &[f32], a: f64, b: f64) -> Option<f64> {
    let lo = t.partition_point(|x| *x < a);
    let hi = t.partition_point(|x| *x <= b);
    let v: Vec<f64> = g[lo..hi.min(g.len())]
        .iter()
        .filter(|x| !x.is_nan())
        .map(|x| f64::from(*x))
        .collect();
    if v.len() < 5 {
        return None;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    Some((v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / v.len() as f64).sqrt())
}

/// Quiet standing score of a window: 1 when the signal is still, 0 when it moves.
fn quiet(t: &[f64], g: &[f32], a: f64, b: f64) -> f64 {
    spread(t, g, a, b).map_or(0.0, |s| (-s / 0.05).exp())
}

/// Jumps in one signal of the whole body's vertical force in body weights (the
/// suit's centre of mass, or both insoles' summed load): flights where it is
/// near 0, scored by their depth and the quiet standing around them.
pub fn body_jumps(t: &[f64], s: &[f32]) -> Vec<JumpEvent> {
    flights(t, s)
        .into_iter()
        .map(|f| {
            let depth = f64::from(1.0 - f.min_g.max(0.0) / FLIGHT_G).clamp(0.0, 1.0);
            let before = quiet(t, s, f.takeoff_s - 2.0, f.takeoff_s - 1.1);
            let after = quiet(t, s, f.landing_s + 1.0, f.landing_s + 1.7);
            JumpEvent {
                takeoff_s: f.takeoff_s,
                landing_s: f.landing_s,
                quality: depth * before.max(after),
            }
        })
        .collect()
}

/// A short description of what a body-force signal shows, for error messages.
pub fn describe_body(what: &str, t: &[f64], s: &[f32], all: &[JumpEvent]) -> String {
    let (mut lo, mut at) = (f32::INFINITY, 0.0);
    for (x, y) in t.iter().zip(s) {
        if *y < lo {
            lo = *y;
            at = *x;
        }
    }
    let jumps: Vec<String> = all
        .iter()
        .map(|j| {
            format!(
                "{:.2}-{:.2} s (quality {:.2})",
                j.takeoff_s, j.landing_s, j.quality
            )
        })
        .collect();
    format!(
        "{what} lowest {lo:.2} body weights at {at:.2} s; flights: [{}]",
        jumps.join(", ")
    )
}

/// The sync jumps among a device's jumps: the first and the last of those with
/// quiet standing around them (the same one if there is only one).
pub fn sync_jumps(all: &[JumpEvent]) -> Vec<JumpEvent> {
    let good: Vec<&JumpEvent> = all.iter().filter(|j| j.quality > 0.2).collect();
    match good.as_slice() {
        [] => Vec::new(),
        [one] => vec![**one],
        [first, .., last] => vec![**first, **last],
    }
}
