//! The ground truth of a take: what the simulator knows and the files hide.
//!
//! `truth/<take>.json` holds the clocks, artefacts and spans ([`TakeTruth`]);
//! `truth/<take>.csv` holds one row per 100 Hz frame on the suit's clock
//! ([`TruthFrame`]), with the column names of [`TruthFrame::header`].

use std::io::{self, Write};

use serde::Serialize;
use underfoot_drivers::CELL_COUNT;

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

    /// Writes frames as CSV with [`TruthFrame::header`].
    pub fn write_csv(out: &mut impl Write, frames: &[TruthFrame]) -> io::Result<()> {
        writeln!(out, "{}", Self::header().join(","))?;
        let b = |x: bool| if x { 1 } else { 0 };
        for f in frames {
            write!(
                out,
                "{},{:.4},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{},{}",
                f.frame,
                f.time_s,
                f.force_bw[0],
                f.force_bw[1],
                f.chair_bw,
                f.cop[0][0],
                f.cop[0][1],
                f.cop[1][0],
                f.cop[1][1],
                f.cop_mm[0][0],
                f.cop_mm[0][1],
                f.cop_mm[1][0],
                f.cop_mm[1][1],
                b(f.contact[0][0]),
                b(f.contact[0][1]),
                b(f.contact[1][0]),
                b(f.contact[1][1]),
                f.com_z_m,
                b(f.activity),
            )?;
            for side in &f.vgrf {
                for v in side {
                    write!(out, ",{v}")?;
                }
            }
            writeln!(out)?;
        }
        Ok(())
    }
}
