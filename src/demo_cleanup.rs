//! The demo's footskate cleanup: one walk of a test subject (never trained
//! on) cleaned with the demo's Ψ, as recorded and with footskate injected (a
//! 1 cm, 4 Hz horizontal wobble of the whole body, as tracking jitter or a
//! blend leaves), contacts from Ψ; the figures go into `cleanup.json` and the
//! report.

use std::path::Path;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};
use underfoot_models::Backend;
use underfoot_models::cleanup::{CleanupConfig, CleanupReport, Motion, cleanup, psi_network};
use underfoot_models::footskate::FootHeights;
use underfoot_models::model::load_checkpoint;

/// `[cleanup]` of the demo's config.
#[derive(Clone, Debug, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct CleanupSection {
    pub enabled: bool,
    /// The take cleaned, of the first test subject.
    pub take: String,
    /// Frames of it (from its first), at 100 Hz.
    pub frames: usize,
    /// Amplitude of the injected wobble, metres (0.7 of it sideways).
    pub wobble_m: f64,
    pub wobble_hz: f64,
    pub iterations: usize,
}

impl Default for CleanupSection {
    fn default() -> Self {
        CleanupSection {
            enabled: true,
            take: "walk_1".into(),
            frames: 500,
            wobble_m: 0.01,
            wobble_hz: 4.0,
            iterations: CleanupConfig::default().iterations,
        }
    }
}

#[derive(Clone, Debug, Serialize)]
pub struct DemoCleanup {
    pub subject: String,
    pub take: String,
    pub frames: usize,
    pub as_recorded: CleanupReport,
    pub wobbled: CleanupReport,
    pub wobbled_ik_only: CleanupReport,
}

fn wobble(m: &Motion, amp: f64, hz: f64) -> Motion {
    let mut out = m.clone();
    for f in 0..out.frames {
        let w = std::f64::consts::TAU * hz * f as f64 / 100.0;
        out.pelvis_m[f * 3] += (amp * w.sin()) as f32;
        out.pelvis_m[f * 3 + 1] += (0.7 * amp * (1.3 * w).sin()) as f32;
    }
    out
}

pub fn run(
    cfg: &CleanupSection,
    dataset: &Path,
    subject: &str,
    psi: &Path,
    backend: Backend,
) -> Result<DemoCleanup> {
    let d = underfoot_dataset::Dataset::open(dataset)?;
    let row = d
        .find(subject, &cfg.take)
        .with_context(|| format!("[cleanup] no take {subject}/{} in the dataset", cfg.take))?;
    let path = d.take_path(row);
    let c = underfoot_models::infer::read_motion(&path)
        .with_context(|| format!("[cleanup] take {}", path.display()))?;
    let frames = cfg.frames.min(c.frames);
    let motion = Motion::from_poses(&c.positions, &c.orientations, frames)?;
    let heights = FootHeights::regressed_from_positions(&c.positions);
    let device = backend.device().autodiff();
    let (_, trained) = load_checkpoint(psi, &device)?;
    let (net, convention) = psi_network(trained)?;
    let settings = CleanupConfig {
        iterations: cfg.iterations,
        ..CleanupConfig::default()
    };
    let clean = |m: &Motion, s: &CleanupConfig| -> Result<CleanupReport> {
        Ok(cleanup(&net, convention, m, heights, None, s, &device)?.report)
    };
    let wobbled = wobble(&motion, cfg.wobble_m, cfg.wobble_hz);
    let ik_only = CleanupConfig {
        vgrf_weight: 0.0,
        ..settings.clone()
    };
    Ok(DemoCleanup {
        subject: subject.to_string(),
        take: cfg.take.clone(),
        frames,
        as_recorded: clean(&motion, &settings)?,
        wobbled: clean(&wobbled, &settings)?,
        wobbled_ik_only: clean(&wobbled, &ik_only)?,
    })
}

/// The report's section.
pub fn section(d: &DemoCleanup, cfg: &CleanupSection) -> String {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.3}"));
    let row = |name: &str, r: &CleanupReport| {
        format!(
            "| {name} | {} | {}{} | {:.1e} | {:.1} | {} | {:.1} |\n",
            f(r.footskate_before_m_s),
            f(r.footskate_after_m_s),
            // A clean take can come out with more footskate: say so where
            // the number is, as `underfoot cleanup` does.
            if r.worse { " (worse)" } else { "" },
            r.vgrf_msle,
            1000.0 * r.max_joint_displacement_m,
            r.contact_frames,
            r.seconds
        )
    };
    format!(
        "\n## Footskate cleanup\n\n{subject}/{take} (a test subject: Ψ never saw it), {frames} frames, cleaned with Ψ in the loop (the published weights, {it} iterations, margin 5, the final smoothing; contacts from Γ(Ψ)). \
         Footskate is the mean horizontal speed of the four contact points (under heel and ball) over frame steps in contact. \
         The injected footskate is a {amp:.0} mm, {hz} Hz horizontal wobble of the whole body.\n\n\
         | motion | footskate before (m/s) | after (m/s) | vGRF MSLE | largest joint displacement (mm) | contact frames | seconds |\n|---|---|---|---|---|---|---|\n{}{}{}",
        row("as recorded", &d.as_recorded),
        row("wobbled", &d.wobbled),
        row("wobbled, IK only (ω_v = 0)", &d.wobbled_ik_only),
        subject = d.subject,
        take = d.take,
        frames = d.frames,
        it = cfg.iterations,
        amp = 1000.0 * cfg.wobble_m,
        hz = cfg.wobble_hz,
    )
}
