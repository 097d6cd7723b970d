//! The aligned take as CSV (what `underfoot sync --out` writes): one row per
//! frame of the 100 Hz timeline.
//!
//! Columns: `time_s` (four decimals), then per segment (body-model order)
//! `<segment>_x/_y/_z` in metres and `<segment>_qw/_qx/_qy/_qz`, then per
//! insole `<side>_pressure_1..16` (N/cm²), `<side>_acc_x/y/z` (g),
//! `<side>_gyro_x/y/z` (dps), `<side>_force` (N), `<side>_cop_x/y`,
//! `<side>_present`, `<side>_filled` (0 or 1). Missing insole values are empty
//! fields; numbers are printed as Rust prints them (shortest round trip).

use std::fs::File;
use std::io::{self, Write};
use std::path::Path;

use underfoot_drivers::csv_row::CsvRow;
use underfoot_drivers::{CELL_COUNT, SEGMENT_COUNT, Segment};

use crate::resample::AlignedTake;

/// The per-insole quantities after the pressures, in column order.
const INSOLE_COLUMNS: [&str; 11] = [
    "acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z", "force", "cop_x", "cop_y", "present",
    "filled",
];

/// The column names, in order.
pub fn aligned_header() -> Vec<String> {
    let mut header = vec!["time_s".to_string()];
    for s in Segment::ALL {
        for a in ["x", "y", "z"] {
            header.push(format!("{}_{a}", s.label()));
        }
    }
    for s in Segment::ALL {
        for a in ["qw", "qx", "qy", "qz"] {
            header.push(format!("{}_{a}", s.label()));
        }
    }
    for side in ["left", "right"] {
        for c in 1..=CELL_COUNT {
            header.push(format!("{side}_pressure_{c}"));
        }
        for q in INSOLE_COLUMNS {
            header.push(format!("{side}_{q}"));
        }
    }
    header
}

/// Writes the aligned take to a new file at `path`.
pub fn write_aligned(path: &Path, take: &AlignedTake) -> io::Result<()> {
    write_aligned_to(File::create(path)?, take)
}

/// Writes the aligned take as CSV to `out`.
pub fn write_aligned_to(out: impl Write, take: &AlignedTake) -> io::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(aligned_header())?;
    let mut row = CsvRow::default();
    for k in 0..take.frames() {
        row.clear();
        row.push(format_args!("{:.4}", take.time_s[k]));
        for s in 0..SEGMENT_COUNT {
            for v in take.positions_m[k][s].to_array() {
                row.push(v);
            }
        }
        for s in 0..SEGMENT_COUNT {
            let q = take.orientations[k][s];
            for v in [q.w, q.x, q.y, q.z] {
                row.push(v);
            }
        }
        for ins in &take.insoles {
            for p in ins.pressure_n_cm2[k] {
                row.push_finite(p);
            }
            let acc = ins.acceleration_g[k].to_array();
            for v in acc.into_iter().chain(ins.angular_rate_dps[k].to_array()) {
                row.push_finite(v);
            }
            row.push_finite(ins.total_force_n[k]);
            for v in ins.cop[k] {
                row.push_finite(v);
            }
            row.push(u8::from(ins.present[k]));
            row.push(u8::from(ins.filled[k]));
        }
        w.write_byte_record(row.record())?;
    }
    w.flush()
}

#[cfg(test)]
mod tests {
    use glam::{Quat, Vec3};
    use underfoot_drivers::Side;

    use super::*;
    use crate::resample::AlignedInsole;

    /// Two frames: segment `s` at (s, 0.5, -1) m, unrotated; the left insole
    /// present with 2.5 N/cm² on every cell but the first (missing), the right
    /// one absent.
    fn small_take() -> AlignedTake {
        let positions: [Vec3; SEGMENT_COUNT] =
            std::array::from_fn(|s| Vec3::new(s as f32, 0.5, -1.0));
        let mut pressure = [2.5f32; CELL_COUNT];
        pressure[0] = f32::NAN;
        let left = AlignedInsole {
            side: Side::Left,
            pressure_n_cm2: vec![pressure; 2],
            acceleration_g: vec![Vec3::new(0.0, 0.0, 1.0); 2],
            angular_rate_dps: vec![Vec3::new(1.5, -2.0, 0.0); 2],
            total_force_n: vec![700.0, 650.25],
            cop: vec![[0.1, -0.2]; 2],
            present: vec![true; 2],
            filled: vec![false, true],
        };
        let right = AlignedInsole {
            side: Side::Right,
            pressure_n_cm2: vec![[f32::NAN; CELL_COUNT]; 2],
            acceleration_g: vec![Vec3::NAN; 2],
            angular_rate_dps: vec![Vec3::NAN; 2],
            total_force_n: vec![f32::NAN; 2],
            cop: vec![[f32::NAN; 2]; 2],
            present: vec![false; 2],
            filled: vec![false; 2],
        };
        AlignedTake {
            rate_hz: 100.0,
            time_s: vec![12.0, 12.01],
            orientations: vec![[Quat::IDENTITY; SEGMENT_COUNT]; 2],
            positions_m: vec![positions; 2],
            velocities: None,
            accelerations: None,
            insoles: [left, right],
        }
    }

    #[test]
    fn a_small_take_is_written_as_exact_bytes() {
        let mut out = Vec::new();
        write_aligned_to(&mut out, &small_take()).unwrap();
        let text = String::from_utf8(out).unwrap();
        let lines: Vec<&str> = text.split('\n').collect();
        assert_eq!(lines.len(), 4, "header, two rows and the final newline");
        assert_eq!(lines[3], "");
        // 1 + 23 x 7 + 2 x 27 columns.
        assert_eq!(lines[0].split(',').count(), 216);
        assert!(lines[0].starts_with("time_s,Pelvis_x,Pelvis_y,Pelvis_z,L5_x,"));
        assert!(lines[0].contains(",LeftToe_z,Pelvis_qw,Pelvis_qx,"));
        assert!(lines[0].ends_with(",right_cop_x,right_cop_y,right_present,right_filled"));
        let mut body = String::new();
        for s in 0..23 {
            body += &format!(",{s},0.5,-1");
        }
        body += &",1,0,0,0".repeat(23);
        let left = format!(",{}", ",2.5".repeat(15));
        let left_rest =
            |force: &str, filled: u8| format!(",0,0,1,1.5,-2,0,{force},0.1,-0.2,1,{filled}");
        let right = ",".repeat(16 + 9) + ",0,0";
        let row = |t: &str, force: &str, filled: u8| {
            format!("{t}{body}{left}{}{right}", left_rest(force, filled))
        };
        assert_eq!(lines[1], row("12.0000", "700", 0));
        assert_eq!(lines[2], row("12.0100", "650.25", 1));
    }
}
