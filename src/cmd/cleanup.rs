//! `underfoot cleanup`: footskate cleanup with Ψ in the loop. Inputs are MVNX
//! files at any frame rate or Parquet files with the dataset's `position` and
//! `orientation` columns (`underfoot_models::cleanup::MotionInput`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use underfoot_models::Backend;
use underfoot_models::cleanup::{
    CleanupConfig, CleanupReport, MotionInput, cleanup, psi_network, write_cleaned,
};
use underfoot_models::model::load_checkpoint;

/// Where the contacts come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ContactsFrom {
    /// Γ of Ψ's vGRFs (the checkpoint's).
    Psi,
    /// The input's own `contact_*` labels (a dataset take).
    Dataset,
}

#[derive(Args)]
pub struct CleanupArgs {
    /// Ψ: a vgrf checkpoint (`NAME.json`/`NAME.bpk`) or its run folder.
    pub checkpoint: PathBuf,
    /// MVNX file (any rate) or take Parquet file.
    pub input: PathBuf,
    /// OUT.mvnx (MVNX 4, 100 Hz, the same segments) or OUT.parquet.
    #[arg(long)]
    pub out: PathBuf,
    /// Adam iterations N (published: 100).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Adam's learning rate (published: 1e-2).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// ω_q, quaternion norms (published: 1e-3).
    #[arg(long)]
    pub quaternion_weight: Option<f64>,
    /// ω_t, pelvis velocity deviation (published: 1e2).
    #[arg(long)]
    pub trajectory_weight: Option<f64>,
    /// ω_c, contact points to their targets (published: 1e-5).
    #[arg(long)]
    pub contact_weight: Option<f64>,
    /// ω_v, MSLE of Ψ's vGRFs to the input's (published: 5e-5).
    #[arg(long)]
    pub vgrf_weight: Option<f64>,
    /// The IK-only variant: ω_v = 0.
    #[arg(long)]
    pub no_vgrf_loss: bool,
    /// Frames of each contact range's smoothed edges (published: 5).
    #[arg(long)]
    pub margin: Option<usize>,
    /// Skip the published final smoothing pass.
    #[arg(long)]
    pub no_smoothing: bool,
    #[arg(long, value_enum, default_value = "psi")]
    pub contacts_from: ContactsFrom,
    /// Contact-point heights from the published regression even where the
    /// MVNX identity pose gives them.
    #[arg(long)]
    pub regress_foot_heights: bool,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Exit 0 even when the output has more footskate than the input (it is
    /// written either way; without this the command fails after writing it).
    #[arg(long)]
    pub allow_worse: bool,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

fn config(args: &CleanupArgs) -> CleanupConfig {
    let d = CleanupConfig::default();
    CleanupConfig {
        iterations: args.iterations.unwrap_or(d.iterations),
        learning_rate: args.learning_rate.unwrap_or(d.learning_rate),
        quaternion_weight: args.quaternion_weight.unwrap_or(d.quaternion_weight),
        trajectory_weight: args.trajectory_weight.unwrap_or(d.trajectory_weight),
        contact_weight: args.contact_weight.unwrap_or(d.contact_weight),
        vgrf_weight: if args.no_vgrf_loss {
            0.0
        } else {
            args.vgrf_weight.unwrap_or(d.vgrf_weight)
        },
        margin: args.margin.unwrap_or(d.margin),
        smoothing: if args.no_smoothing { None } else { d.smoothing },
        contact: d.contact,
    }
}

pub fn run(args: CleanupArgs) -> Result<()> {
    let backend = args.backend;
    let device = backend.device().autodiff();
    let (meta, trained) = load_checkpoint(&args.checkpoint, &device)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    let (net, convention) =
        psi_network(trained).with_context(|| args.checkpoint.display().to_string())?;
    let input = MotionInput::read(&args.input, args.regress_foot_heights)?;
    let given = match args.contacts_from {
        ContactsFrom::Psi => None,
        ContactsFrom::Dataset => Some(input.labels.as_deref().with_context(|| {
            format!(
                "{}: --contacts-from dataset needs the four contact_* columns",
                args.input.display()
            )
        })?),
    };
    let cfg = config(&args);
    let out = cleanup(
        &net,
        convention,
        &input.motion,
        input.heights,
        given,
        &cfg,
        &device,
    )?;
    let r = &out.report;
    let provenance = serde_json::json!({
        "input": args.input.display().to_string(),
        "checkpoint": args.checkpoint.display().to_string(),
        "model": meta.kind.name(),
        "input_convention": convention.name(),
        "contacts_from": format!("{:?}", args.contacts_from).to_lowercase(),
        // f32 settings and heights as written, not widened (crate::written).
        "config": crate::written::json(&cfg),
        "report": crate::written::json(r),
        "frame_rate_hz": 100.0,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
    });
    write_cleaned(&args.out, &input, &out, &provenance.to_string())?;
    print_cleanup(&args, out.motion.frames, r)
}

/// The cleanup's summary line (or JSON object); an error after it when the
/// output has more footskate than the input, unless `--allow-worse`.
fn print_cleanup(args: &CleanupArgs, frames: usize, r: &CleanupReport) -> Result<()> {
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    if args.json {
        let summary = serde_json::json!({
            "footskate_before_m_s": r.footskate_before_m_s,
            "footskate_after_m_s": r.footskate_after_m_s,
            "worse": r.worse,
            "vgrf_msle": r.vgrf_msle,
            "max_joint_displacement_m": r.max_joint_displacement_m,
            "contact_frames": r.contact_frames,
            "iterations": r.iterations,
            "seconds": r.seconds,
        });
        println!("{summary}");
    } else {
        println!(
            "{}: {frames} frames, {} in contact; footskate {} -> {} m/s{}; vGRF MSLE {:.2e}; largest joint displacement {:.1} mm; {} iterations in {:.1} s -> {}",
            args.input.display(),
            r.contact_frames,
            f(r.footskate_before_m_s),
            f(r.footskate_after_m_s),
            if r.worse {
                " (worse: more footskate than the input)"
            } else {
                ""
            },
            r.vgrf_msle,
            1000.0 * r.max_joint_displacement_m,
            r.iterations,
            r.seconds,
            args.out.display()
        );
    }
    // The output stays written (its metadata's report says `worse`) so that
    // it can be looked at; the exit status is what a script sees.
    if r.worse && !args.allow_worse {
        bail!(
            "the cleanup left {} with more footskate than it had ({} -> {} m/s); {} was written anyway; --allow-worse accepts it",
            args.input.display(),
            f(r.footskate_before_m_s),
            f(r.footskate_after_m_s),
            args.out.display()
        );
    }
    Ok(())
}
