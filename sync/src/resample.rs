//! Resampling onto the common 100 Hz timeline: the suit's poses by slerp
//! (shortest arc) and linear interpolation, the insoles' channels linearly across
//! small gaps with the mask of what was filled.

use glam::{Quat, Vec3};
use serde::Serialize;
use underfoot_drivers::{CELL_COUNT, SEGMENT_COUNT, Side};

use crate::track::{InsoleTrack, MotionTrack};

/// A take on one timeline: the suit's clock at a fixed rate.
#[derive(Clone, Debug)]
pub struct AlignedTake {
    pub rate_hz: f64,
    /// Suit-clock time of each frame, seconds.
    pub time_s: Vec<f64>,
    pub orientations: Vec<[Quat; SEGMENT_COUNT]>,
    pub positions_m: Vec<[Vec3; SEGMENT_COUNT]>,
    pub velocities: Option<Vec<[Vec3; SEGMENT_COUNT]>>,
    pub accelerations: Option<Vec<[Vec3; SEGMENT_COUNT]>>,
    /// Left, right.
    pub insoles: [AlignedInsole; 2],
}

/// One insole on the aligned timeline. Where `present` is false the values are
/// NaN (a gap longer than the fill limit, or outside the insole's recording).
#[derive(Clone, Debug)]
pub struct AlignedInsole {
    pub side: Side,
    pub pressure_n_cm2: Vec<[f32; CELL_COUNT]>,
    pub acceleration_g: Vec<Vec3>,
    pub angular_rate_dps: Vec<Vec3>,
    pub total_force_n: Vec<f32>,
    pub cop: Vec<[f32; 2]>,
    pub present: Vec<bool>,
    /// Interpolated across missing rows (a short gap or the skipped timestamp).
    pub filled: Vec<bool>,
}

impl AlignedTake {
    pub fn frames(&self) -> usize {
        self.time_s.len()
    }
}

/// Poses at fractional frame position `x` (0 = first frame): orientations by
/// slerp; positions by forward kinematics of those orientations on the take's
/// skeleton from the linearly interpolated pelvis (the published
/// preprocessing), or linearly where the take has no skeleton. Interpolating
/// every segment linearly would cut the arcs that fast limbs draw between
/// two frames (2.6 mm on a running foot at 240 Hz).
pub fn motion_at(
    m: &MotionTrack,
    x: f64,
) -> ([Quat; SEGMENT_COUNT], [Vec3; SEGMENT_COUNT], f32, usize) {
    let last = m.len() - 1;
    let x = x.clamp(0.0, last as f64);
    let i = (x.floor() as usize).min(last.saturating_sub(1));
    let f = (x - i as f64) as f32;
    let j = (i + 1).min(last);
    let q: [Quat; SEGMENT_COUNT] =
        std::array::from_fn(|s| slerp_shortest(m.orientations[i][s], m.orientations[j][s], f));
    let p: [Vec3; SEGMENT_COUNT] = match &m.skeleton {
        Some(sk) => {
            let pelvis = m.positions_m[i][0].lerp(m.positions_m[j][0], f);
            sk.forward_kinematics(pelvis, &q)
        }
        None => std::array::from_fn(|s| m.positions_m[i][s].lerp(m.positions_m[j][s], f)),
    };
    (q, p, f, i)
}

/// Slerp along the shorter arc: `q` and `-q` are one rotation, and the long way
/// round would spin the segment through a full turn between two frames.
/// The start is the one negated, as in the published preprocessing, so that the
/// result lies in the end's hemisphere and the stored signs agree with it.
pub fn slerp_shortest(a: Quat, b: Quat, t: f32) -> Quat {
    let a = if a.dot(b) < 0.0 { -a } else { a };
    a.slerp(b, t).normalize()
}

/// Fractional row position of device time `t` on an export's (possibly
/// irregular) time column.
pub fn row_position(time_s: &[f64], t: f64) -> f64 {
    let n = time_s.len();
    if n == 0 {
        return 0.0;
    }
    let j = time_s.partition_point(|x| *x <= t);
    if j == 0 {
        return (t - time_s[0]) / 0.01;
    }
    if j >= n {
        return (n - 1) as f64 + (t - time_s[n - 1]) / 0.01;
    }
    let (a, b) = (time_s[j - 1], time_s[j]);
    // A repeated timestamp (a malformed export) must not make the position NaN.
    if b <= a {
        return (j - 1) as f64;
    }
    (j - 1) as f64 + (t - a) / (b - a)
}

/// One insole sample at fractional row `x`: linear between the nearest present
/// rows if at most `max_gap_rows` rows are missing between them.
pub struct InsoleValue {
    pub pressure: [f32; CELL_COUNT],
    pub acc: Vec3,
    pub gyro: Vec3,
    pub force: f32,
    pub cop: [f32; 2],
    pub filled: bool,
}

/// What the fraction between two rows is measured in.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum RowBasis {
    /// The export's time column: a skipped timestamp is one more row of time.
    Time,
    /// Row indices, as UnderPressure's `sync.csv` mapping reads them.
    Index,
}

pub fn insole_at(
    track: &InsoleTrack,
    x: f64,
    max_gap_rows: usize,
    basis: RowBasis,
) -> Option<InsoleValue> {
    let n = track.rows();
    if n == 0 || x < 0.0 || x > (n - 1) as f64 {
        return None;
    }
    let i = x.floor() as usize;
    // The nearest present rows at or before i and after it.
    let mut a = i;
    while !track.present[a] {
        if a == 0 || i - a > max_gap_rows {
            return None;
        }
        a -= 1;
    }
    if (x - i as f64) < 1e-9 && a == i {
        return Some(value(track, a, a, 0.0, track.filled[a]));
    }
    let mut b = (i + 1).min(n - 1);
    while !track.present[b] {
        if b + 1 >= n || b - i > max_gap_rows {
            return None;
        }
        b += 1;
    }
    if b - a - 1 > max_gap_rows {
        return None;
    }
    let ta = track.time_s[a];
    let tb = track.time_s[b];
    let f = match basis {
        RowBasis::Time => {
            let tx = track.time_s[i]
                + (x - i as f64) * (track.time_s[(i + 1).min(n - 1)] - track.time_s[i]);
            if tb > ta {
                ((tx - ta) / (tb - ta)) as f32
            } else {
                0.0
            }
        }
        RowBasis::Index if b > a => ((x - a as f64) / (b - a) as f64) as f32,
        RowBasis::Index => 0.0,
    };
    let filled = b - a > 1
        || (basis == RowBasis::Time && (tb - ta) > 0.015)
        || (f < 1.0 && track.filled[a])
        || (f > 0.0 && track.filled[b]);
    Some(value(track, a, b, f, filled))
}

fn value(t: &InsoleTrack, a: usize, b: usize, f: f32, filled: bool) -> InsoleValue {
    let lerp = |x: f32, y: f32| x + (y - x) * f;
    InsoleValue {
        pressure: std::array::from_fn(|c| lerp(t.pressure_n_cm2[a][c], t.pressure_n_cm2[b][c])),
        acc: t.acceleration_g[a].lerp(t.acceleration_g[b], f),
        gyro: t.angular_rate_dps[a].lerp(t.angular_rate_dps[b], f),
        force: lerp(t.total_force_n[a], t.total_force_n[b]),
        cop: [0, 1].map(|k| lerp(t.cop[a][k], t.cop[b][k])),
        filled,
    }
}

/// The track with every missing value filled by row index as the published
/// text parser fills it before resampling, channel by channel (a row that
/// lacks one channel keeps its measured others): linearly between the values
/// either side of a gap, the first and last values replicated outwards. Rows
/// where a pressure or IMU channel was filled are marked in `filled`; a
/// channel with no value at all stays missing, and so do its rows.
pub fn filled_by_row(track: &InsoleTrack) -> InsoleTrack {
    let mut out = track.clone();
    let n = track.rows();
    // Pressures and accelerations decide `present`; the angular rates (absent
    // from some exports), the total force and the centre of pressure are
    // filled alongside.
    let channels = CELL_COUNT + 6 + 3;
    let mut complete = vec![true; n];
    for c in 0..channels {
        let get = |r: usize| -> f32 {
            match c {
                c if c < CELL_COUNT => track.pressure_n_cm2[r][c],
                c if c < CELL_COUNT + 3 => track.acceleration_g[r][c - CELL_COUNT],
                c if c < CELL_COUNT + 6 => track.angular_rate_dps[r][c - CELL_COUNT - 3],
                c if c == CELL_COUNT + 6 => track.total_force_n[r],
                c => track.cop[r][c - CELL_COUNT - 7],
            }
        };
        let mut column: Vec<f32> = (0..n).map(get).collect();
        let filled = fill_column_by_index(&mut column);
        let required = c < CELL_COUNT + 3;
        for r in 0..n {
            let v = column[r];
            match c {
                c if c < CELL_COUNT => out.pressure_n_cm2[r][c] = v,
                c if c < CELL_COUNT + 3 => out.acceleration_g[r][c - CELL_COUNT] = v,
                c if c < CELL_COUNT + 6 => out.angular_rate_dps[r][c - CELL_COUNT - 3] = v,
                c if c == CELL_COUNT + 6 => out.total_force_n[r] = v,
                c => out.cop[r][c - CELL_COUNT - 7] = v,
            }
            if required {
                out.filled[r] |= filled[r];
                complete[r] &= v.is_finite();
            }
        }
    }
    out.present = complete;
    out
}

/// Fills a column's NaN values by row index (linear inside, edges
/// replicated); returns which were filled. All-NaN columns stay as they are.
fn fill_column_by_index(column: &mut [f32]) -> Vec<bool> {
    let n = column.len();
    let mut filled = vec![false; n];
    let valid: Vec<usize> = (0..n).filter(|&r| column[r].is_finite()).collect();
    let (Some(&first), Some(&last)) = (valid.first(), valid.last()) else {
        return filled;
    };
    for r in (0..first).chain(last + 1..n) {
        column[r] = column[if r < first { first } else { last }];
        filled[r] = true;
    }
    for pair in valid.windows(2) {
        let (a, b) = (pair[0], pair[1]);
        for r in a + 1..b {
            let w = (r - a) as f32 / (b - a) as f32;
            column[r] = column[a] + (column[b] - column[a]) * w;
            filled[r] = true;
        }
    }
    filled
}

/// A run of aligned frames where an insole has no data, in suit seconds.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct MissingSpan {
    pub side: String,
    pub start_s: f64,
    pub stop_s: f64,
    pub frames: usize,
}

/// The aligned take over the given frame positions: `motion_x[k]` (suit frame
/// position) and `rows_x[side][k]` (insole row positions) for frame `k` at
/// `time_s[k]`.
pub fn resample(
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
    time_s: Vec<f64>,
    motion_x: &[f64],
    rows_x: [&[f64]; 2],
    max_gap_rows: usize,
    basis: RowBasis,
) -> (AlignedTake, Vec<MissingSpan>) {
    let n = time_s.len();
    let mut orientations = Vec::with_capacity(n);
    let mut positions_m = Vec::with_capacity(n);
    let mut velocities = motion.velocities.as_ref().map(|_| Vec::with_capacity(n));
    let mut accelerations = motion.accelerations.as_ref().map(|_| Vec::with_capacity(n));
    for &x in motion_x {
        let (q, p, f, i) = motion_at(motion, x);
        orientations.push(q);
        positions_m.push(p);
        let j = (i + 1).min(motion.len() - 1);
        if let (Some(out), Some(src)) = (velocities.as_mut(), motion.velocities.as_ref()) {
            out.push(std::array::from_fn(|s| src[i][s].lerp(src[j][s], f)));
        }
        if let (Some(out), Some(src)) = (accelerations.as_mut(), motion.accelerations.as_ref()) {
            out.push(std::array::from_fn(|s| src[i][s].lerp(src[j][s], f)));
        }
    }
    let mut missing = Vec::new();
    let aligned = [0, 1].map(|k| {
        let track = insoles[k];
        let mut out = AlignedInsole {
            side: track.side,
            pressure_n_cm2: Vec::with_capacity(n),
            acceleration_g: Vec::with_capacity(n),
            angular_rate_dps: Vec::with_capacity(n),
            total_force_n: Vec::with_capacity(n),
            cop: Vec::with_capacity(n),
            present: Vec::with_capacity(n),
            filled: Vec::with_capacity(n),
        };
        for &x in rows_x[k] {
            match insole_at(track, x, max_gap_rows, basis) {
                Some(v) => {
                    out.pressure_n_cm2.push(v.pressure);
                    out.acceleration_g.push(v.acc);
                    out.angular_rate_dps.push(v.gyro);
                    out.total_force_n.push(v.force);
                    out.cop.push(v.cop);
                    out.present.push(true);
                    out.filled.push(v.filled);
                }
                None => {
                    out.pressure_n_cm2.push([f32::NAN; CELL_COUNT]);
                    out.acceleration_g.push(Vec3::NAN);
                    out.angular_rate_dps.push(Vec3::NAN);
                    out.total_force_n.push(f32::NAN);
                    out.cop.push([f32::NAN; 2]);
                    out.present.push(false);
                    out.filled.push(false);
                }
            }
        }
        out
    });
    for a in &aligned {
        let mut k = 0;
        while k < n {
            if a.present[k] {
                k += 1;
                continue;
            }
            let start = k;
            while k < n && !a.present[k] {
                k += 1;
            }
            missing.push(MissingSpan {
                side: a.side.name().to_string(),
                start_s: time_s[start],
                stop_s: time_s[k - 1],
                frames: k - start,
            });
        }
    }
    (
        AlignedTake {
            rate_hz: 100.0,
            time_s,
            orientations,
            positions_m,
            velocities,
            accelerations,
            insoles: aligned,
        },
        missing,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn slerp_never_takes_the_long_way() {
        let a = Quat::from_rotation_z(3.1);
        let b = -Quat::from_rotation_z(-3.1); // 0.08 rad away, other hemisphere
        let mid = slerp_shortest(a, b, 0.5);
        assert!(mid.angle_between(a) < 0.05 && mid.angle_between(b) < 0.05);
    }

    #[test]
    fn row_positions_follow_a_skipped_timestamp() {
        let t = [0.0, 0.01, 0.02, 0.04, 0.05];
        assert!((row_position(&t, 0.015) - 1.5).abs() < 1e-9);
        assert!((row_position(&t, 0.03) - 2.5).abs() < 1e-9);
        assert!((row_position(&t, 0.05) - 4.0).abs() < 1e-9);
        let repeated = [0.0, 0.01, 0.01, 0.02];
        assert!(row_position(&repeated, 0.01).is_finite());
    }

    fn track(values: &[Option<f32>], time_s: &[f64]) -> InsoleTrack {
        let n = values.len();
        let v = |i: usize| values[i].unwrap_or(f32::NAN);
        InsoleTrack {
            source: "test".into(),
            side: Side::Left,
            time_s: time_s.to_vec(),
            present: values.iter().map(|x| x.is_some()).collect(),
            filled: vec![false; n],
            pressure_n_cm2: (0..n).map(|i| [v(i); CELL_COUNT]).collect(),
            acceleration_g: (0..n).map(|i| Vec3::splat(v(i))).collect(),
            angular_rate_dps: (0..n).map(|i| Vec3::splat(v(i))).collect(),
            total_force_n: (0..n).map(v).collect(),
            cop: (0..n).map(|i| [v(i); 2]).collect(),
        }
    }

    #[test]
    fn rows_fill_by_index_with_edges_replicated() {
        // Rows 0 and 5 missing at the edges, 2..=3 inside; the time column skips
        // a timestamp between rows 3 and 4, which the row-index fill ignores.
        let t = track(
            &[None, Some(1.0), None, None, Some(4.0), None],
            &[0.0, 0.01, 0.02, 0.03, 0.05, 0.06],
        );
        let f = filled_by_row(&t);
        let p: Vec<f32> = f.pressure_n_cm2.iter().map(|c| c[0]).collect();
        assert_eq!(p, [1.0, 1.0, 2.0, 3.0, 4.0, 4.0]);
        assert_eq!(f.filled, [true, false, true, true, false, true]);
        assert!(f.present.iter().all(|x| *x));
        // At row 2.5 by index: 2.5 exactly; marked filled.
        let v = insole_at(&f, 2.5, 0, RowBasis::Index).unwrap();
        assert_eq!(v.pressure[0], 2.5);
        assert!(v.filled);
        // Between two measured rows nothing is filled.
        let v = insole_at(&f, 1.0, 0, RowBasis::Index).unwrap();
        assert!(!v.filled && v.pressure[0] == 1.0);
        // A row that lacks only its IMU keeps its measured pressures.
        let mut t = track(&[Some(1.0), Some(7.0), Some(3.0)], &[0.0, 0.01, 0.02]);
        t.present[1] = false;
        t.acceleration_g[1] = Vec3::NAN;
        let f = filled_by_row(&t);
        assert_eq!(f.pressure_n_cm2[1][0], 7.0);
        assert_eq!(f.acceleration_g[1], Vec3::splat(2.0));
        assert!(f.filled[1] && f.present[1]);
    }
}
