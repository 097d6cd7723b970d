//! Where the activity is: between the quiet standing after the first sync jump
//! and the quiet standing before the last one.

use underfoot_drivers::Segment;

use crate::detect::JumpEvent;
use crate::track::MotionTrack;

/// Still when the pelvis and both ankles move slower than this, m/s.
const STILL_MPS: f32 = 0.06;
/// A quiet standing lasts at least this, seconds.
const QUIET_S: f64 = 0.3;
/// How far from a jump the activity is looked for, seconds.
const SEARCH_S: f64 = 5.0;
/// Margin kept when no movement marks the activity's edge (idle takes), seconds.
const IDLE_MARGIN_S: f64 = 2.0;

/// Speeds are differences over ± this, seconds: long enough that 0.5 mm of
/// position noise reads below a centimetre per second.
const SPEED_HALF_SPAN_S: f64 = 0.05;

fn movement(m: &MotionTrack) -> Vec<f32> {
    let n = m.len();
    let segs = [Segment::Pelvis, Segment::LeftFoot, Segment::RightFoot].map(|s| s.index());
    let h = ((SPEED_HALF_SPAN_S * m.rate_hz).round() as usize).max(1);
    (0..n)
        .map(|i| {
            let a = i.saturating_sub(h);
            let b = (i + h).min(n - 1);
            if b == a {
                return 0.0;
            }
            let dt = (b - a) as f32 / m.rate_hz as f32;
            segs.iter()
                .map(|&s| (m.positions_m[b][s] - m.positions_m[a][s]).length() / dt)
                .fold(0.0, f32::max)
        })
        .collect()
}

/// First movement after a quiet standing, scanning from frame `from` in
/// direction `step` (+1 forward, -1 backward), within `limit` frames.
fn edge(
    moving: &[bool],
    from: usize,
    step: isize,
    quiet_frames: usize,
    limit: usize,
) -> Option<usize> {
    let n = moving.len() as isize;
    let mut i = from as isize;
    let mut k = 0;
    // Leave the jump's own movement (recovery or countermovement).
    while i >= 0 && i < n && moving[i as usize] && k < limit {
        i += step;
        k += 1;
    }
    let mut quiet = 0;
    while i >= 0 && i < n && k < limit {
        if moving[i as usize] {
            if quiet >= quiet_frames {
                return Some(i as usize);
            }
            quiet = 0;
        } else {
            quiet += 1;
        }
        i += step;
        k += 1;
    }
    None
}

/// The activity's span in suit seconds given the sync jumps (suit clock): after
/// the first jump when it opens the take, before the last when it closes it.
pub fn activity_span(m: &MotionTrack, jumps: &[JumpEvent]) -> (f64, f64) {
    let moving: Vec<bool> = movement(m).iter().map(|v| *v > STILL_MPS).collect();
    let frame = |t: f64| {
        ((t - m.t0_s) * m.rate_hz)
            .round()
            .clamp(0.0, (m.len() - 1) as f64) as usize
    };
    let quiet_frames = (QUIET_S * m.rate_hz) as usize;
    let limit = (SEARCH_S * m.rate_hz) as usize;
    let (mut start, mut stop) = (m.time_s(0), m.end_s());
    let mid = 0.5 * (start + stop);
    let first = jumps.first().filter(|j| j.centre_s() < mid);
    let last = jumps.last().filter(|j| j.centre_s() >= mid);
    if let Some(j) = first {
        start = match edge(&moving, frame(j.landing_s), 1, quiet_frames, limit) {
            Some(i) => m.time_s(i),
            None => j.landing_s + IDLE_MARGIN_S,
        };
    }
    if let Some(j) = last {
        stop = match edge(&moving, frame(j.takeoff_s), -1, quiet_frames, limit) {
            Some(i) => m.time_s(i),
            None => j.takeoff_s - IDLE_MARGIN_S - 1.0,
        };
    }
    if stop <= start {
        // Nothing between the jumps: keep what lies between them.
        let a = first.map_or(m.time_s(0), |j| j.landing_s + 0.5);
        let b = last.map_or(m.end_s(), |j| j.takeoff_s - 1.0);
        return (a.min(b), b.max(a));
    }
    (start, stop)
}
