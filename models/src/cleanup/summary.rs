//! What a cleanup says of itself: the provenance written into the cleaned
//! file (the input, Ψ, the settings and the report) and the summary a user
//! reads, as text (`underfoot cleanup`'s line) or as one JSON object.

use std::fmt;
use std::path::Path;

use serde_json::{Value, json};

use super::{CleanupConfig, CleanupReport, ContactsFrom};
use crate::footskate::speed_text;
use crate::model::ModelKind;
use crate::network::InputConvention;
use crate::written;

/// The provenance of a cleaned motion, for [`write_cleaned`](super::write_cleaned):
/// what was cleaned with what, the settings and the report (f32 settings and
/// heights as written, not widened).
pub fn provenance(
    input: &Path,
    checkpoint: &Path,
    model: ModelKind,
    convention: InputConvention,
    contacts_from: ContactsFrom,
    cfg: &CleanupConfig,
    report: &CleanupReport,
) -> Value {
    json!({
        "input": input.display().to_string(),
        "checkpoint": checkpoint.display().to_string(),
        "model": model.name(),
        "input_convention": convention.name(),
        "contacts_from": contacts_from.name(),
        "config": written::json(cfg),
        "report": written::json(report),
        "frame_rate_hz": 100.0,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
    })
}

/// The footskate before and after, `B -> A m/s`.
pub struct FootskateChange<'a>(pub &'a CleanupReport);

impl fmt::Display for FootskateChange<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} -> {} m/s",
            speed_text(self.0.footskate_before_m_s),
            speed_text(self.0.footskate_after_m_s)
        )
    }
}

/// The summary of a cleanup of `input` (`frames` at 100 Hz) into `out`:
/// one line as text, or [`CleanupSummary::json`].
pub struct CleanupSummary<'a> {
    pub input: &'a Path,
    pub out: &'a Path,
    pub frames: usize,
    pub report: &'a CleanupReport,
}

impl CleanupSummary<'_> {
    /// The report's headline numbers as one JSON object.
    pub fn json(&self) -> Value {
        let r = self.report;
        json!({
            "footskate_before_m_s": r.footskate_before_m_s,
            "footskate_after_m_s": r.footskate_after_m_s,
            "worse": r.worse,
            "vgrf_msle": r.vgrf_msle,
            "max_joint_displacement_m": r.max_joint_displacement_m,
            "contact_frames": r.contact_frames,
            "iterations": r.iterations,
            "seconds": r.seconds,
        })
    }
}

impl fmt::Display for CleanupSummary<'_> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let r = self.report;
        let change = FootskateChange(r).to_string();
        write!(
            f,
            "{}: {} frames, {} in contact; footskate {}{}; vGRF MSLE {:.2e}; largest joint displacement {:.1} mm; {} iterations in {:.1} s -> {}",
            self.input.display(),
            self.frames,
            r.contact_frames,
            change,
            if r.worse {
                " (worse: more footskate than the input)"
            } else {
                ""
            },
            r.vgrf_msle,
            1000.0 * r.max_joint_displacement_m,
            r.iterations,
            r.seconds,
            self.out.display()
        )
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::footskate::{FootHeights, Footskate, HeightSource};

    fn report(before: Option<f64>, after: Option<f64>) -> CleanupReport {
        let fs = |m_s: Option<f64>| Footskate {
            per_location_m_s: [m_s, None, None, None],
            overall_m_s: m_s,
            steps: [12, 0, 0, 0],
        };
        CleanupReport {
            footskate_before_m_s: before,
            footskate_after_m_s: after,
            footskate_before: fs(before),
            footskate_after: fs(after),
            worse: super::super::is_worse(before, after),
            vgrf_msle: 0.000123,
            max_joint_displacement_m: 0.0125,
            contact_frames: 40,
            iterations: 100,
            seconds: 2.34,
            ..CleanupReport::nothing_done(FootHeights {
                heel_m: 0.1,
                toe_m: 0.02,
                source: HeightSource::Regression,
            })
        }
    }

    #[test]
    fn the_summary_line_names_the_files_and_the_footskate_change() {
        let r = report(Some(0.123456), Some(0.05));
        let s = CleanupSummary {
            input: Path::new("in.mvnx"),
            out: Path::new("out.mvnx"),
            frames: 500,
            report: &r,
        };
        assert_eq!(
            s.to_string(),
            "in.mvnx: 500 frames, 40 in contact; footskate 0.1235 -> 0.0500 m/s; vGRF MSLE 1.23e-4; largest joint displacement 12.5 mm; 100 iterations in 2.3 s -> out.mvnx"
        );
        assert_eq!(
            s.json().to_string(),
            r#"{"footskate_before_m_s":0.123456,"footskate_after_m_s":0.05,"worse":false,"vgrf_msle":0.000123,"max_joint_displacement_m":0.0125,"contact_frames":40,"iterations":100,"seconds":2.34}"#
        );
        let worse = report(Some(0.01), Some(0.02));
        assert!(
            CleanupSummary {
                report: &worse,
                ..s
            }
            .to_string()
            .contains(
                "footskate 0.0100 -> 0.0200 m/s (worse: more footskate than the input); vGRF"
            )
        );
        assert_eq!(
            FootskateChange(&report(None, None)).to_string(),
            "- -> - m/s"
        );
    }

    #[test]
    fn the_provenance_keeps_f32_heights_as_written() {
        let r = report(Some(0.2), Some(0.1));
        let cfg = CleanupConfig {
            iterations: 3,
            ..CleanupConfig::default()
        };
        let p = provenance(
            Path::new("take.parquet"),
            Path::new("runs/vgrf"),
            ModelKind::Vgrf,
            InputConvention::Raw,
            ContactsFrom::Dataset,
            &cfg,
            &r,
        );
        assert_eq!(p["input"], "take.parquet");
        assert_eq!(p["checkpoint"], "runs/vgrf");
        assert_eq!(p["model"], "vgrf");
        assert_eq!(p["input_convention"], "raw");
        assert_eq!(p["contacts_from"], "dataset");
        assert_eq!(p["config"]["iterations"], 3);
        assert_eq!(p["report"]["heights"]["toe_m"].to_string(), "0.02");
        assert_eq!(p["frame_rate_hz"], 100.0);
        assert_eq!(p["underfoot_version"], env!("CARGO_PKG_VERSION"));
    }
}
