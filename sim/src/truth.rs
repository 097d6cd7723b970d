//! The ground truth of a take: what the simulator knows and the files hide.
//!
//! `truth/<take>.json` holds the clocks, artefacts and spans ([`TakeTruth`]);
//! `truth/<take>.csv` holds one row per 100 Hz frame on the suit's clock
//! ([`TruthFrame`]), with the column names of [`TruthFrame::header`].

use std::io::{self, Write};

use serde::Serialize;
use underfoot_drivers::CELL_COUNT;
use underfoot_drivers::csv_row::CsvRow;

use crate::clock::{ClockConfig, ClockModel, Gap};
use crate::insole::InsoleNoise;
use crate::sensor::SensorModel;

/// Rate of the per-frame truth, Hz (the insoles' rate, on the suit's clock).
pub const TRUTH_RATE_HZ: f64 = 100.0;

#[derive(Clone, Debug, Serialize)]
pub struct TakeTruth {
    pub format: &'static str,
    pub version: u32,
    pub take: String,
    pub subject: String,
    pub activity: String,
    pub category: String,
    pub seed: u64,
    pub mass_kg: f32,
    pub insole_size: u8,
    pub suit: SuitTruth,
    /// The app's clock, through which both insoles reach the export.
    pub app: ClockModel,
    pub left_insole: InsoleTruth,
    pub right_insole: InsoleTruth,
    /// App grid times (export `time` values) that are missing from the file.
    pub skipped_timestamps_s: Vec<f64>,
    pub jumps: Vec<JumpTruth>,
    pub activity_span: SpanTruth,
    pub files: FilesTruth,
    pub clock_config: ClockConfig,
    pub insole_noise: InsoleNoise,
    /// What the devices' sensors and software did to the truth.
    pub sensor_model: SensorModel,
}

#[derive(Clone, Debug, Serialize)]
pub struct SuitTruth {
    /// The suit's clock is the reference: offset 0, drift 0.
    pub clock: ClockModel,
    pub rate_hz: f64,
    pub frames: usize,
    /// Frame `i` is at `i / rate_hz` seconds; the MVNX `time` attribute is that
    /// in whole milliseconds, rounded down, as MVN writes it.
    pub time_convention: &'static str,
    /// Frames missing from the file (their indices; the others keep theirs).
    pub dropped_frames: Vec<usize>,
}

#[derive(Clone, Debug, Serialize)]
pub struct InsoleTruth {
    /// `t_suit = t_insole * (1 + drift_ppm * 1e-6) + offset_s`, with `t_insole` the
    /// export's `time` column and `t_suit` the suit's clock.
    pub clock: ClockModel,
    /// The insole's own residual against the app's clock (included in `clock`).
    pub residual: ClockModel,
    pub jitter_std_s: f64,
    /// First export row holding this side's samples (late start).
    pub first_row: usize,
    pub gaps: Vec<Gap>,
}

/// One sync jump: suit-clock times and frames, and the same instants on each
/// insole's clock.
#[derive(Clone, Debug, Serialize)]
pub struct JumpTruth {
    pub start_s: f64,
    pub takeoff_s: f64,
    pub landing_s: f64,
    pub end_s: f64,
    /// Suit frames of start, takeoff, landing, end (nearest).
    pub mocap_frames: [usize; 4],
    /// The takeoff and landing on the left and right insoles' clocks.
    pub left_insole_s: [f64; 2],
    pub right_insole_s: [f64; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct SpanTruth {
    pub start_s: f64,
    pub stop_s: f64,
    /// Suit frames `[start, stop)` at the suit's rate.
    pub mocap_frames: [usize; 2],
    /// Truth frames `[start, stop)` at 100 Hz.
    pub truth_frames: [usize; 2],
}

#[derive(Clone, Debug, Serialize)]
pub struct FilesTruth {
    pub mvnx: String,
    pub opengo: String,
    pub frames: String,
}

/// One 100 Hz frame of truth at suit time `time_s`.
#[derive(Clone, Debug, PartialEq)]
pub struct TruthFrame {
    pub frame: usize,
    pub time_s: f64,
    /// Per-cell vGRF, body-weight fractions, left then right, cells 1..16.
    pub vgrf: [[f32; CELL_COUNT]; 2],
    /// Per-foot total vGRF, body-weight fractions.
    pub force_bw: [f32; 2],
    /// What a chair carries (sitting), body-weight fractions.
    pub chair_bw: f32,
    /// Centre of pressure, Moticon's normalised frame (X toe +, Y medial +).
    pub cop: [[f32; 2]; 2],
    /// The same in millimetres of the insole.
    pub cop_mm: [[f32; 2]; 2],
    /// Heel, toe contact per foot (left, right).
    pub contact: [[bool; 2]; 2],
    pub com_z_m: f32,
    /// Whether the frame is within the activity span (not the sync jumps).
    pub activity: bool,
}

impl TruthFrame {
    pub fn header() -> Vec<String> {
        let mut h: Vec<String> = [
            "frame",
            "time_s",
            "force_left_bw",
            "force_right_bw",
            "chair_bw",
            "cop_left_x",
            "cop_left_y",
            "cop_right_x",
            "cop_right_y",
            "cop_left_x_mm",
            "cop_left_y_mm",
            "cop_right_x_mm",
            "cop_right_y_mm",
            "contact_left_heel",
            "contact_left_toe",
            "contact_right_heel",
            "contact_right_toe",
            "com_z_m",
            "activity",
        ]
        .map(String::from)
        .to_vec();
        for side in ["left", "right"] {
            for c in 1..=CELL_COUNT {
                h.push(format!("vgrf_{side}_{c}"));
            }
        }
        h
    }

    /// Writes frames as CSV with [`TruthFrame::header`]: the time with four
    /// decimals, flags as 0 or 1, other values as Rust prints them (shortest
    /// round trip).
    pub fn write_csv(out: &mut impl Write, frames: &[TruthFrame]) -> io::Result<()> {
        let mut w = csv::Writer::from_writer(out);
        w.write_record(Self::header())?;
        let mut row = CsvRow::default();
        for f in frames {
            row.clear();
            row.push(f.frame);
            row.push(format_args!("{:.4}", f.time_s));
            for v in [f.force_bw[0], f.force_bw[1], f.chair_bw] {
                row.push(v);
            }
            for v in f.cop.iter().chain(&f.cop_mm).flatten() {
                row.push(v);
            }
            for c in f.contact.iter().flatten() {
                row.push(u8::from(*c));
            }
            row.push(f.com_z_m);
            row.push(u8::from(f.activity));
            for v in f.vgrf.iter().flatten() {
                row.push(v);
            }
            w.write_byte_record(row.record())?;
        }
        w.flush()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn truth_frames_are_written_as_exact_csv_bytes() {
        let mut vgrf = [[0.0f32; CELL_COUNT]; 2];
        vgrf[0][0] = 0.125;
        vgrf[1][15] = -0.5;
        let frame = TruthFrame {
            frame: 7,
            time_s: 0.07,
            vgrf,
            force_bw: [0.5, 0.25],
            chair_bw: 0.0,
            cop: [[0.1, -0.2], [0.3, 0.4]],
            cop_mm: [[12.5, -3.0], [f32::NAN, 100.0]],
            contact: [[true, false], [false, true]],
            com_z_m: 0.95,
            activity: true,
        };
        let mut out = Vec::new();
        TruthFrame::write_csv(&mut out, &[frame]).unwrap();
        let mut header = String::from(
            "frame,time_s,force_left_bw,force_right_bw,chair_bw,\
             cop_left_x,cop_left_y,cop_right_x,cop_right_y,\
             cop_left_x_mm,cop_left_y_mm,cop_right_x_mm,cop_right_y_mm,\
             contact_left_heel,contact_left_toe,contact_right_heel,contact_right_toe,\
             com_z_m,activity",
        );
        for side in ["left", "right"] {
            for c in 1..=16 {
                header += &format!(",vgrf_{side}_{c}");
            }
        }
        // Cells: left 1 is 0.125, right 16 is -0.5, the 30 others 0.
        let cells = format!("0.125{}{},-0.5", ",0".repeat(15), ",0".repeat(15));
        let row =
            format!("7,0.0700,0.5,0.25,0,0.1,-0.2,0.3,0.4,12.5,-3,NaN,100,1,0,0,1,0.95,1,{cells}");
        assert_eq!(
            String::from_utf8(out).unwrap(),
            format!("{header}\n{row}\n")
        );
    }

    #[test]
    fn no_frames_is_the_header_alone() {
        let mut out = Vec::new();
        TruthFrame::write_csv(&mut out, &[]).unwrap();
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.lines().count(), 1);
        assert_eq!(text.split(',').count(), 19 + 2 * 16);
        assert!(text.starts_with("frame,time_s,") && text.ends_with("vgrf_right_16\n"));
    }
}
