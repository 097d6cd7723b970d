//! `underfoot cleanup`: footskate cleanup with Ψ in the loop. Inputs are MVNX
//! files at any frame rate or Parquet files with the dataset's `position` and
//! `orientation` columns (`underfoot_models::cleanup::MotionInput`).

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_models::Backend;
use underfoot_models::cleanup::summary::{CleanupSummary, FootskateChange, provenance};
use underfoot_models::cleanup::{
    CleanupOverrides, CleanupReport, ContactsFrom, MotionInput, cleanup, psi_network, write_cleaned,
};
use underfoot_models::model::load_checkpoint;

#[derive(Args)]
pub struct CleanupArgs {
    /// Ψ: a vgrf checkpoint (`NAME.json`/`NAME.bpk`) or its run folder.
    pub checkpoint: PathBuf,
    /// MVNX file (any rate) or take Parquet file.
    pub input: PathBuf,
    /// OUT.mvnx (MVNX 4, 100 Hz, the same segments) or OUT.parquet.
    #[arg(long)]
    pub out: PathBuf,
    #[command(flatten)]
    pub overrides: CleanupOverrides,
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
    let cfg = args.overrides.config();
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
    let provenance = provenance(
        &args.input,
        &args.checkpoint,
        meta.kind,
        convention,
        args.contacts_from,
        &cfg,
        r,
    );
    write_cleaned(&args.out, &input, &out, &provenance.to_string())?;
    print_cleanup(&args, out.motion.frames, r)
}

/// The cleanup's summary line (or JSON object); an error after it when the
/// output has more footskate than the input, unless `--allow-worse`.
fn print_cleanup(args: &CleanupArgs, frames: usize, r: &CleanupReport) -> Result<()> {
    let summary = CleanupSummary {
        input: &args.input,
        out: &args.out,
        frames,
        report: r,
    };
    if args.json {
        println!("{}", summary.json());
    } else {
        println!("{summary}");
    }
    // The output stays written (its metadata's report says `worse`) so that
    // it can be looked at; the exit status is what a script sees.
    if r.worse && !args.allow_worse {
        bail!(
            "the cleanup left {} with more footskate than it had ({}); {} was written anyway; --allow-worse accepts it",
            args.input.display(),
            FootskateChange(r),
            args.out.display()
        );
    }
    Ok(())
}
