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
        plot(path, &s)?;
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

fn plot(path: &std::path::Path, s: &underfoot_dataset::stats::Stats) -> Result<()> {
    use plotters::prelude::*;
    crate::sync_plot::register_font()?;
    let root = BitMapBackend::new(path, (1200, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let (left, right) = root.split_horizontally(600);
    let activities: Vec<(&String, f64)> = s
        .minutes
        .iter()
        .map(|(a, m)| (a, m.values().sum()))
        .collect();
    let top = activities.iter().map(|a| a.1).fold(0.1, f64::max) * 1.1;
    let mut chart = ChartBuilder::on(&left)
        .caption("minutes per activity", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(60)
        .y_label_area_size(50)
        .build_cartesian_2d(0..activities.len(), 0.0..top)?;
    chart
        .configure_mesh()
        .x_labels(activities.len())
        .x_label_formatter(&|i| activities.get(*i).map_or(String::new(), |a| a.0.clone()))
        .y_desc("minutes")
        .label_style(("sans-serif", 11))
        .draw()?;
    chart.draw_series(
        activities
            .iter()
            .enumerate()
            .map(|(i, a)| Rectangle::new([(i, 0.0), (i + 1, a.1)], BLUE.mix(0.6).filled())),
    )?;
    let bins = 60usize;
    let max = 3.0f64;
    let mut counts = vec![0usize; bins];
    for f in s.forces.iter().filter(|f| **f > 0.01) {
        let b = ((f64::from(*f) / max) * bins as f64).floor() as usize;
        counts[b.min(bins - 1)] += 1;
    }
    let peak = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut hist = ChartBuilder::on(&right)
        .caption("per-foot vGRF when loaded", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..max, 0.0..peak * 1.1)?;
    hist.configure_mesh()
        .x_desc("body weights")
        .y_desc("frames")
        .label_style(("sans-serif", 11))
        .draw()?;
    hist.draw_series(counts.iter().enumerate().map(|(i, c)| {
        let x0 = i as f64 * max / bins as f64;
        Rectangle::new(
            [(x0, 0.0), (x0 + max / bins as f64, *c as f64)],
            RED.mix(0.6).filled(),
        )
    }))?;
    root.present()?;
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
