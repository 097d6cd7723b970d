//! `underfoot footskate`: the footskate of a motion, the mean horizontal speed
//! of its contact points while in contact (m/s), with the contacts from Ψ or
//! from the input's own labels.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_models::Backend;
use underfoot_models::cleanup::MotionInput;
use underfoot_models::footskate::{LOCATIONS, contact_points, footskate};
use underfoot_models::model::load_checkpoint;

use crate::cmd::cleanup::ContactsFrom;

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
    if args.json {
        let per: serde_json::Map<String, serde_json::Value> = LOCATIONS
            .iter()
            .enumerate()
            .map(|(l, n)| {
                (
                    format!("{n}_m_s"),
                    serde_json::json!(fs.per_location_m_s[l]),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "footskate_m_s": fs.overall_m_s,
                "per_location": per,
                "steps_in_contact": fs.steps,
                "frames": frames,
                "heights": crate::written::json(&input.heights),
            })
        );
    } else {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
        println!(
            "{}: {frames} frames at 100 Hz; footskate {} m/s (mean horizontal speed of the contact points in contact)",
            args.input.display(),
            f(fs.overall_m_s)
        );
        for (l, n) in LOCATIONS.iter().enumerate() {
            println!(
                "  {n:<10} {} m/s over {} steps",
                f(fs.per_location_m_s[l]),
                fs.steps[l]
            );
        }
    }
    Ok(())
}
