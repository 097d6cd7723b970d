//! `underfoot footskate`: the footskate of a motion, the mean horizontal speed
//! of its contact points while in contact (m/s), with the contacts from Ψ or
//! from the input's own labels.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_models::Backend;
use underfoot_models::cleanup::{ContactsFrom, MotionInput};
use underfoot_models::footskate::{FootskateSummary, contact_points, footskate};
use underfoot_models::model::load_checkpoint;

#[derive(Args)]
pub struct FootskateArgs {
    /// MVNX file (any rate) or Parquet file with `position` and `orientation`.
    pub input: PathBuf,
    /// Ψ for the contacts (Γ of its vGRFs).
    #[arg(long, conflicts_with = "contacts_from")]
    pub checkpoint: Option<PathBuf>,
    /// `dataset`: the input's own contact labels.
    #[arg(long, value_enum)]
    pub contacts_from: Option<ContactsFrom>,
    #[arg(long)]
    pub regress_foot_heights: bool,
    #[arg(long)]
    pub json: bool,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

pub fn run(args: FootskateArgs) -> Result<()> {
    let input = MotionInput::read(&args.input, args.regress_foot_heights)?;
    let frames = input.motion.frames;
    let contacts = match (&args.checkpoint, args.contacts_from) {
        (Some(ck), _) => {
            let device = args.backend.device();
            let (_, model) = load_checkpoint(ck, &device)
                .with_context(|| format!("loading {}", ck.display()))?;
            model
                .estimate(
                    &input.positions_m,
                    frames,
                    &underfoot_models::ContactParams::default(),
                    &device,
                )?
                .contact
        }
        (None, Some(ContactsFrom::Dataset)) => input.labels.clone().with_context(|| {
            format!(
                "{}: no contact_* columns to take the contacts from",
                args.input.display()
            )
        })?,
        _ => bail!("give --checkpoint C (contacts from Ψ) or --contacts-from dataset"),
    };
    let points = contact_points(
        &input.positions_m,
        &input.motion.orientations,
        frames,
        &input.heights,
    );
    let fs = footskate(&points, &contacts, 100.0);
    let summary = FootskateSummary {
        input: &args.input,
        frames,
        footskate: &fs,
        heights: &input.heights,
    };
    if args.json {
        println!("{}", summary.json());
    } else {
        println!("{summary}");
    }
    Ok(())
}
