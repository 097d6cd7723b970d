//! The insoles' side of an export: OpenGo datagrams or BLE notifications on one time grid.

use super::*;
use underfoot_drivers::Side;
use underfoot_drivers::ble::InsoleFrame;
use underfoot_drivers::insole::InsoleSample;
use underfoot_drivers::opengo::{OpenGoExport, UdpLayout, UdpSample};

/// The insoles on one time grid: row k at the grid's k-th instant.
pub(super) struct InsoleGrid {
    pub(super) time_s: Vec<f64>,
    /// Per side (left, right) and row: the sample, if it arrived.
    pub(super) sides: [Vec<Option<InsoleSample>>; 2],
    pub(super) malformed: u64,
    pub(super) duplicates: u64,
}

impl InsoleGrid {
    pub(super) fn present_rows(&self, side: usize) -> u64 {
        self.sides[side].iter().filter(|s| s.is_some()).count() as u64
    }

    /// Every per-side column for both sides, empty where a side's sample is
    /// missing (or a value is NaN: a channel the layout lacks), as the sim and
    /// the OpenGo software write them.
    pub(super) fn to_export(&self, header: OpenGoHeader) -> OpenGoExport {
        OpenGoExport::from_samples(
            header,
            self.time_s.clone(),
            [&self.sides[0], &self.sides[1]],
            |_, x, quantity| Some(x.value(quantity)).filter(|v| !v.is_nan()),
        )
    }
}

pub(super) fn rate_of(device: &RawDevice, notes: &mut Vec<String>) -> Result<f64, AcqError> {
    match device.metadata.get("rate_hz") {
        Some(r) => match r.parse::<f64>() {
            Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
            _ => Err(AcqError::device(
                &device.name,
                format!("channel metadata rate_hz `{r}`: expected a positive number of Hz"),
            )),
        },
        None => {
            notes.push(format!(
                "{}: no rate_hz in the channel metadata: a 100 Hz grid is assumed",
                device.name
            ));
            Ok(100.0)
        }
    }
}

/// The rows of a grid whose last row is `span - 1`, refused where the samples
/// could fill less than half of it: a corrupt time or sequence number must
/// give an error naming it, not an allocation of its size.
fn grid_rows(
    device: &str,
    path: &Path,
    span: u64,
    held: usize,
    what: impl FnOnce() -> String,
) -> Result<usize, AcqError> {
    let bound = 2 * held as u64 + 1000;
    if span > bound {
        return Err(AcqError::device(
            device,
            format!(
                "{}: {} for {held} samples would make {span} rows (at most {bound} expected): a corrupt time or counter",
                path.display(),
                what()
            ),
        ));
    }
    Ok(span as usize)
}

/// An OpenGo device's datagrams on its own clock: row k at `t0 + k / rate`,
/// where `t0` is the earliest datagram's time; a datagram goes to the nearest
/// row, and rows no datagram reached keep empty fields.
pub(super) fn opengo_grid(
    device: &RawDevice,
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<InsoleGrid, AcqError> {
    let layout = match device.metadata.get("layout") {
        Some(l) => UdpLayout::parse(l).map_err(|e| {
            AcqError::device(
                &device.name,
                format!("{}: channel metadata layout: {e}", path.display()),
            )
        })?,
        None => UdpLayout::all_channels(),
    };
    let rate = rate_of(device, notes)?;
    let mut malformed = 0;
    let mut samples: Vec<UdpSample> = Vec::with_capacity(device.messages.len());
    let mut s = UdpSample::missing();
    for m in &device.messages {
        match layout.parse_datagram(&m.data, &mut s) {
            Ok(()) => samples.push(s),
            Err(_) => malformed += 1,
        }
    }
    let Some(t0) = samples.iter().map(|s| s.time_s).min_by(f64::total_cmp) else {
        return Err(AcqError::device(
            &device.name,
            format!(
                "{}: no datagram that parses among {} ({malformed} malformed)",
                path.display(),
                device.messages.len()
            ),
        ));
    };
    let mut rows: BTreeMap<u64, UdpSample> = BTreeMap::new();
    let mut duplicates = 0;
    for s in samples {
        let k = ((s.time_s - t0) * rate).round() as u64;
        // The first datagram of a row is kept, as the receiver keeps it.
        match rows.entry(k) {
            std::collections::btree_map::Entry::Vacant(slot) => {
                slot.insert(s);
            }
            std::collections::btree_map::Entry::Occupied(_) => duplicates += 1,
        }
    }
    let last = rows.keys().next_back().copied().unwrap_or(0);
    let n = grid_rows(
        &device.name,
        path,
        last.saturating_add(1),
        rows.len(),
        || {
            let late = rows.get(&last).map_or(f64::NAN, |s| s.time_s);
            format!("datagram times {t0} s to {late} s")
        },
    )?;
    let mut grid = InsoleGrid {
        time_s: (0..n).map(|k| t0 + k as f64 / rate).collect(),
        sides: [vec![None; n], vec![None; n]],
        malformed,
        duplicates,
    };
    for (k, s) in rows {
        let k = k as usize;
        // The device's own time where it sent one; the grid's elsewhere.
        grid.time_s[k] = s.time_s;
        for (i, side) in Side::BOTH.into_iter().enumerate() {
            grid.sides[i][k] = s.side(side).to_sample(side, s.time_s);
        }
    }
    if duplicates > 0 {
        notes.push(format!(
            "{}: {duplicates} datagrams repeated a row's time and were left out",
            device.name
        ));
    }
    Ok(grid)
}

/// BLE insoles, one device per side, each with its own clock and counter:
/// a side's frame goes to row `sequence - first sequence + offset`, where the
/// offset between the sides comes from the host receive times (the earliest
/// arrival relative to its row, the least-delayed frame); the time column is
/// row / rate from the first row.
pub(super) fn ble_grid(
    devices: &[&RawDevice],
    path: &Path,
    notes: &mut Vec<String>,
) -> Result<InsoleGrid, AcqError> {
    struct SideFrames {
        rate: f64,
        /// (row relative to the first sequence, host time s, frame)
        frames: Vec<(i64, f64, InsoleFrame)>,
        /// The host time of row 0: min over frames of host time − row / rate.
        anchor_s: f64,
    }
    let mut malformed = 0;
    let mut sides: [Option<SideFrames>; 2] = [None, None];
    let mut names: [Option<&str>; 2] = [None, None];
    for d in devices {
        let rate = rate_of(d, notes)?;
        let mut frames = Vec::new();
        let mut side = None;
        let mut first_seq = None;
        for m in &d.messages {
            let Ok(f) = InsoleFrame::decode(&m.data) else {
                malformed += 1;
                continue;
            };
            let s = *side.get_or_insert(f.side);
            if f.side != s {
                // One peripheral is one side: a frame of the other is corrupt.
                malformed += 1;
                continue;
            }
            let first = *first_seq.get_or_insert(f.sequence);
            // Relative to the first frame within ±2³¹, so a wrap of the
            // counter or a late frame keeps its place.
            let k = i64::from(f.sequence.wrapping_sub(first) as i32);
            frames.push((k, m.log_ns as f64 * 1e-9, f));
        }
        let Some(side) = side else {
            notes.push(format!("{}: no valid frame", d.name));
            continue;
        };
        let i = if side == Side::Left { 0 } else { 1 };
        if let Some(other) = names[i] {
            return Err(AcqError::Export {
                path: path.to_path_buf(),
                what: format!(
                    "ble devices {other} and {} are both the {side} insole: pick one",
                    d.name
                ),
            });
        }
        names[i] = Some(d.name.as_str());
        let anchor_s = frames
            .iter()
            .map(|(k, t, _)| t - *k as f64 / rate)
            .fold(f64::INFINITY, f64::min);
        sides[i] = Some(SideFrames {
            rate,
            frames,
            anchor_s,
        });
    }
    let present: Vec<&SideFrames> = sides.iter().flatten().collect();
    let Some(rate) = present.first().map(|s| s.rate) else {
        return Err(AcqError::Export {
            path: path.to_path_buf(),
            what: format!(
                "no valid BLE insole frame from {}",
                list(devices.iter().map(|d| d.name.as_str()))
            ),
        });
    };
    for (i, side) in Side::BOTH.into_iter().enumerate() {
        if names[i].is_none() {
            notes.push(format!("no {side} BLE insole: its columns are empty"));
        }
    }
    let t_anchor = present
        .iter()
        .map(|s| s.anchor_s)
        .fold(f64::INFINITY, f64::min);
    let mut placed: [Vec<(i64, InsoleFrame)>; 2] = [Vec::new(), Vec::new()];
    for (i, s) in sides.iter().enumerate() {
        let Some(s) = s else { continue };
        let offset = ((s.anchor_s - t_anchor) * rate).round() as i64;
        placed[i] = s.frames.iter().map(|(k, _, f)| (k + offset, *f)).collect();
    }
    let k0 = placed.iter().flatten().map(|(k, _)| *k).min().unwrap_or(0);
    let span = placed
        .iter()
        .flatten()
        .map(|(k, _)| k - k0 + 1)
        .max()
        .unwrap_or(0);
    let held = placed.iter().map(Vec::len).sum::<usize>();
    let n = grid_rows(
        &list(devices.iter().map(|d| d.name.as_str())),
        path,
        span.max(0) as u64,
        held,
        || format!("frame sequence numbers spanning {span}"),
    )?;
    let mut grid = InsoleGrid {
        time_s: (0..n).map(|k| k as f64 / rate).collect(),
        sides: [vec![None; n], vec![None; n]],
        malformed,
        duplicates: 0,
    };
    for (i, frames) in placed.iter().enumerate() {
        for (k, f) in frames {
            let row = (k - k0) as usize;
            if grid.sides[i][row].is_some() {
                grid.duplicates += 1;
                continue;
            }
            grid.sides[i][row] = Some(f.to_sample(grid.time_s[row]));
        }
    }
    notes.push(format!(
        "BLE insoles: rows from the sequence numbers at {rate} Hz, the sides aligned by host receive time"
    ));
    Ok(grid)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn datagram(layout: &UdpLayout, time_s: f64) -> Vec<u8> {
        let mut s = UdpSample::missing();
        s.time_s = time_s;
        s.left.total_force_n = 400.0;
        let mut buf = Vec::new();
        layout.write_datagram(&s, &mut buf);
        buf
    }

    #[test]
    fn a_corrupt_datagram_time_is_an_error_not_a_huge_grid() {
        let layout = UdpLayout::all_channels();
        let mut times: Vec<f64> = (0..50).map(|i| f64::from(i) / 100.0).collect();
        let device = |times: &[f64]| RawDevice {
            name: "insoles".into(),
            kind: "opengo".into(),
            metadata: BTreeMap::from([("rate_hz".to_string(), "100".to_string())]),
            messages: times
                .iter()
                .enumerate()
                .map(|(i, t)| RawMessage {
                    log_ns: i as u64 * 10_000_000,
                    data: datagram(&layout, *t),
                })
                .collect(),
        };
        let path = Path::new("day1/walk_1.mcap");
        let grid = opengo_grid(&device(&times), path, &mut Vec::new()).unwrap();
        assert_eq!(grid.time_s.len(), 50);
        // One datagram a day late: 8.6 million rows for 51 samples.
        times.push(86_400.0);
        let e = opengo_grid(&device(&times), path, &mut Vec::new())
            .err()
            .expect("a corrupt time must be refused")
            .to_string();
        assert!(
            e.contains("insoles") && e.contains("walk_1.mcap") && e.contains("86400"),
            "{e}"
        );
    }
}
