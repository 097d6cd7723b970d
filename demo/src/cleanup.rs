//! The demo's footskate cleanup: one walk of a test subject (never trained
//! on) cleaned with the demo's Ψ, as recorded and with footskate injected (a
//! 1 cm, 4 Hz horizontal wobble of the whole body, as tracking jitter or a
//! blend leaves), contacts from Ψ; the figures go into `cleanup.json` and the
//! report.

use std::path::Path;

use serde::Serialize;
use underfoot_models::cleanup::{CleanupConfig, CleanupReport, Motion, cleanup, psi_network};
use underfoot_models::footskate::FootHeights;
use underfoot_models::model::load_checkpoint;
use underfoot_models::{Backend, ModelError};

use crate::DemoError;
use crate::config::CleanupSection;

/// What `cleanup.json` holds: the take cleaned three ways.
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

/// Cleans take `cfg.take` of `subject` in `dataset` with the Ψ of run
/// folder `psi`: as recorded, wobbled, and wobbled with IK only.
pub fn run(
    cfg: &CleanupSection,
    dataset: &Path,
    subject: &str,
    psi: &Path,
    backend: Backend,
) -> Result<DemoCleanup, DemoError> {
    let at = |path: &Path| {
        let path = path.to_path_buf();
        move |source| DemoError::Cleanup {
            path,
            source: Box::new(source),
        }
    };
    let d =
        underfoot_dataset::Dataset::open(dataset).map_err(|e| at(dataset)(ModelError::from(e)))?;
    let row = d
        .find(subject, &cfg.take)
        .ok_or_else(|| DemoError::CleanupTake {
            dataset: dataset.to_path_buf(),
            subject: subject.to_string(),
            take: cfg.take.clone(),
        })?;
    let path = d.take_path(row);
    let c = underfoot_models::infer::read_motion(&path).map_err(at(&path))?;
    let frames = cfg.frames.min(c.frames);
    let motion = Motion::from_poses(&c.positions, &c.orientations, frames).map_err(at(&path))?;
    let heights = FootHeights::regressed_from_positions(&c.positions);
    let device = backend.device().autodiff();
    let (_, trained) = load_checkpoint(psi, &device).map_err(at(psi))?;
    let (net, convention) = psi_network(trained).map_err(at(psi))?;
    let settings = CleanupConfig {
        iterations: cfg.iterations,
        ..CleanupConfig::default()
    };
    let clean = |m: &Motion, s: &CleanupConfig| -> Result<CleanupReport, DemoError> {
        cleanup(&net, convention, m, heights, None, s, &device)
            .map(|c| c.report)
            .map_err(at(&path))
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
