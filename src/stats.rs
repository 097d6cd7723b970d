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
}

pub fn run(args: StatsArgs) -> Result<()> {
    let s = underfoot_dataset::stats::stats(&args.dataset)?;
    if args.json {
        println!("{}", serde_json::to_string_pretty(&s)?);
        return Ok(());
    }
    let subjects: Vec<String> = {
        let mut v: Vec<String> = s.minutes.values().flat_map(|m| m.keys().cloned()).collect();
        v.sort_by_key(|id| (id.len(), id.clone()));
        v.dedup();
        v
    };
    print!("{:<16}", "minutes");
    for id in &subjects {
        print!(" {id:>7}");
    }
    println!(" {:>8}", "total");
    let mut per_subject = vec![0.0; subjects.len()];
    for (activity, by) in &s.minutes {
        print!("{activity:<16}");
        let mut total = 0.0;
        for (k, id) in subjects.iter().enumerate() {
            let m = by.get(id).copied().unwrap_or(0.0);
            per_subject[k] += m;
            total += m;
            print!(" {m:>7.2}");
        }
        println!(" {total:>8.2}");
    }
    print!("{:<16}", "total");
    for m in &per_subject {
        print!(" {m:>7.2}");
    }
    println!(" {:>8.2}", per_subject.iter().sum::<f64>());
    println!("contact ratio (fraction of frames):");
    for (label, r) in &s.contact_ratio {
        println!("  {label:<12} {r:.3}");
    }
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
