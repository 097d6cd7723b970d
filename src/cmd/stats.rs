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
    print!("{}", minutes_table(&s));
    let p: Vec<String> = s
        .force_percentiles
        .iter()
        .map(|(p, v)| format!("p{p} {v:.2}"))
        .collect();
    println!(
        "per-foot vGRF when loaded, body weights: {}, max {:.2}",
        p.join(", "),
        s.force_max
    );
    Ok(())
}

/// Minutes per activity and subject (UnderPressure's table of categories) and
/// the contact ratios, as text.
pub fn minutes_table(s: &underfoot_dataset::stats::Stats) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let subjects: Vec<String> = {
        let mut v: Vec<String> = s.minutes.values().flat_map(|m| m.keys().cloned()).collect();
        v.sort_by_key(|id| (id.len(), id.clone()));
        v.dedup();
        v
    };
    let _ = write!(out, "{:<16}", "minutes");
    for id in &subjects {
        let _ = write!(out, " {id:>7}");
    }
    let _ = writeln!(out, " {:>8}", "total");
    let mut per_subject = vec![0.0; subjects.len()];
    for (activity, by) in &s.minutes {
        let _ = write!(out, "{activity:<16}");
        let mut total = 0.0;
        for (k, id) in subjects.iter().enumerate() {
            let m = by.get(id).copied().unwrap_or(0.0);
            per_subject[k] += m;
            total += m;
            let _ = write!(out, " {m:>7.2}");
        }
        let _ = writeln!(out, " {total:>8.2}");
    }
    let _ = write!(out, "{:<16}", "total");
    for m in &per_subject {
        let _ = write!(out, " {m:>7.2}");
    }
    let _ = writeln!(out, " {:>8.2}", per_subject.iter().sum::<f64>());
    let _ = writeln!(out, "contact ratio (fraction of frames):");
    for (label, r) in &s.contact_ratio {
        let _ = writeln!(out, "  {label:<12} {r:.3}");
    }
    out
}
