//! Why a take could not be aligned, with what was seen and what to do.

use thiserror::Error;

const HINT: &str = "align this take by hand with a sync.csv (--sync-csv FILE)";

#[derive(Debug, Error)]
pub enum SyncError {
    #[error(transparent)]
    Mvnx(#[from] underfoot_drivers::mvnx::MvnxError),
    #[error(transparent)]
    OpenGo(#[from] underfoot_drivers::opengo::OpenGoError),
    #[error("{file}: {what}")]
    Input { file: String, what: String },
    #[error(
        "take {take}: no sync jump found in the {device} (a double-leg jump reads near 0 g on both feet at once for 0.15-0.7 s); {seen}; {HINT}"
    )]
    NoJump {
        take: String,
        device: String,
        seen: String,
    },
    #[error("take {take}: the jumps disagree between the suit and the {device}: {seen}; {HINT}")]
    Disagree {
        take: String,
        device: String,
        seen: String,
    },
    #[error(
        "take {take}: implausible clock drift of the {device}: {drift_ppm:+.0} ppm (more than 500 ppm) from jumps at {seen}; {HINT}"
    )]
    Drift {
        take: String,
        device: String,
        drift_ppm: f64,
        seen: String,
    },
    /// Two jumps or more were paired, but no two of them agree on a clock
    /// within the drift bound: each one left is named.
    #[error(
        "take {take}: no two of the {count} jump anchors of the {device} agree on a clock within 500 ppm and a few ms (anchors at {seen}); {HINT}"
    )]
    Inconsistent {
        take: String,
        device: String,
        count: usize,
        seen: String,
    },
    #[error("take {take}: the suit and the {device} overlap for {overlap_s:.1} s only; {HINT}")]
    Overlap {
        take: String,
        device: String,
        overlap_s: f64,
    },
    #[error(
        "take {take}: sync quality {quality:.2}, below the {min_quality:.2} a dataset accepts ({why}); check that both files are of the same take, or {HINT}"
    )]
    LowQuality {
        take: String,
        quality: f64,
        min_quality: f64,
        why: String,
    },
    #[error("take {take}: sync.csv {what}")]
    Spans { take: String, what: String },
}
