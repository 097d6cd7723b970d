//! `underfoot stats`: what a dataset holds.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

#[derive(Args)]
pub struct StatsArgs {
    /// The dataset folder (from `underfoot build`).
    pub dataset: PathBuf,
    /// Print one JSON object instead of tables.
    #[arg(long)]
    pub json: bool,
    /// Draw minutes per activity and the vGRF distribution as a PNG.
    #[arg(long)]
    pub plot: Option<PathBuf>,
}

pub fn run(args: StatsArgs) -> Result<()> {
    let s = underfoot_dataset::stats::stats(&args.dataset)?;
    if let Some(path) = &args.plot {
        underfoot_dataset::stats_figure::draw_stats(path, &s)?;
    }
    if args.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    println!("{s}");
    Ok(())
}
