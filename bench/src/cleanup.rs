//! `underfoot bench cleanup`: the time to clean one simulated walk (500
//! frames, 100 iterations by default) with the published settings, on Ψ's
//! architecture (freshly initialised unless a checkpoint is given: the cost
//! does not depend on the weights).

use std::io::Write;
use std::path::PathBuf;

use underfoot_models::cleanup::{CleanupConfig, Motion, cleanup, psi_network};
use underfoot_models::footskate::FootHeights;
use underfoot_models::model::{ModelKind, Network, Trained, load_checkpoint};
use underfoot_models::{Backend, InputConvention};
use underfoot_sim::activity::Activity;
use underfoot_sim::session::session_subjects;
use underfoot_sim::take::{Take, TakeConfig};

use crate::error::BenchError;

/// A simulated walk of `frames` at 100 Hz with a 1 cm, 4 Hz wobble of the
/// whole body, so that there is footskate to clean.
fn wobbled_walk(frames: usize) -> (Motion, FootHeights) {
    let subject = &session_subjects(1, 4)[0];
    let seconds = frames as f64 / 100.0;
    let take = Take::new(
        subject,
        "walk",
        &TakeConfig::new(Activity::Walk, seconds + 2.0),
        3,
    );
    let t0 = take.plan.activity_s.0 + 0.5;
    let (mut orientations, mut pelvis) = (Vec::new(), Vec::new());
    for k in 0..frames {
        let pose = take.pose(t0 + k as f64 / 100.0);
        orientations.extend(pose.orientations.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
        let w = std::f64::consts::TAU * 4.0 * k as f64 / 100.0;
        let p = pose.positions_m[0];
        pelvis.extend([
            p.x + (0.01 * w.sin()) as f32,
            p.y + (0.007 * (1.3 * w).sin()) as f32,
            p.z,
        ]);
    }
    let skeleton = subject.skeleton.clone();
    let heights = FootHeights::from_rest_pose(&skeleton)
        .unwrap_or_else(|| FootHeights::regressed_from_skeleton(&skeleton));
    (
        Motion {
            frames,
            orientations,
            pelvis_m: pelvis,
            skeleton,
        },
        heights,
    )
}

/// The walk to clean and the Ψ to clean it with.
#[derive(clap::Args, Clone, Debug)]
pub struct Options {
    #[arg(long, default_value_t = 500)]
    pub frames: usize,
    #[arg(long, default_value_t = 100)]
    pub iterations: usize,
    #[arg(long, default_value_t = 2)]
    pub runs: usize,
    /// A Ψ checkpoint (default: Ψ freshly initialised; the time is the same).
    #[arg(long)]
    pub checkpoint: Option<PathBuf>,
}

/// Cleans a simulated walk of `frames` for `iterations`, best of `runs`, with
/// Ψ from `checkpoint` (freshly initialised without one).
pub fn run(options: &Options, out: &mut dyn Write) -> Result<(), BenchError> {
    let Options {
        frames,
        iterations,
        runs,
        ..
    } = *options;
    let checkpoint = options.checkpoint.as_deref();
    let device = Backend::Flex.device().autodiff();
    let trained = match checkpoint {
        Some(c) => load_checkpoint(c, &device)?.1,
        None => Trained::Network(
            ModelKind::Vgrf,
            // Only a thresholds kind has no network.
            Network::new(ModelKind::Vgrf, &device)
                .ok_or_else(|| BenchError::Check("Ψ (vGRF) has no network".into()))?,
            InputConvention::Raw,
        ),
    };
    let (net, convention) = psi_network(trained)?;
    let (motion, heights) = wobbled_walk(frames);
    let cfg = CleanupConfig {
        iterations,
        ..CleanupConfig::default()
    };
    let mut best = f64::INFINITY;
    for run in 0..runs.max(1) {
        let cleaned = cleanup(&net, convention, &motion, heights, None, &cfg, &device)?;
        let r = &cleaned.report;
        best = best.min(r.seconds);
        // An untrained Ψ's contacts are arbitrary: its footskate figures mean nothing.
        let skate = match checkpoint {
            Some(_) => format!(
                ", footskate {:.3} -> {:.3} m/s",
                r.footskate_before_m_s.unwrap_or(f64::NAN),
                r.footskate_after_m_s.unwrap_or(f64::NAN)
            ),
            None => String::new(),
        };
        writeln!(
            out,
            "run {}: {:.2} s ({:.1} ms per iteration, {} contact frames{skate})",
            run + 1,
            r.seconds,
            1000.0 * r.seconds / iterations.max(1) as f64,
            r.contact_frames,
        )?;
    }
    writeln!(
        out,
        "cleanup of {frames} frames x {iterations} iterations (+ the 50-iteration smoothing): best {best:.2} s = {:.0} frame-iterations/s (the project's target: 10 s, a goal, not a measurement; the published PyTorch code is not run here)",
        (frames * iterations) as f64 / best
    )?;
    Ok(())
}
