//! `underfoot eval`: evaluate trained models on a split and write
//! `report.json`, `report.md` and PNG plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use plotters::prelude::*;
use underfoot_models::eval::{CATEGORIES, ModelReport, evaluate};
use underfoot_models::model::load_checkpoint;
use underfoot_models::robustness::{FootskateConfig, FootskateRobustness, evaluate_footskate};
use underfoot_models::{Backend, ContactParams};

#[derive(Args)]
pub struct EvalArgs {
    /// Run folders or checkpoints (`NAME.json`/`NAME.bpk`); a run folder means its best checkpoint.
    #[arg(required = true, num_args = 1..)]
    pub models: Vec<PathBuf>,
    /// The dataset folder; the last positional argument.
    #[arg(long)]
    pub dataset: Option<PathBuf>,
    #[arg(long, default_value = "test")]
    pub split: String,
    #[arg(long, default_value = "flex")]
    pub backend: String,
    #[arg(long)]
    pub out: PathBuf,
    /// Also measure F1 against footskate (the thesis's Figure 5.10): pairs of
    /// 80-frame chunks of the split with one foot's labels identical, blended
    /// with a random weight ramp; `f1_footskate.png` and a report section.
    #[arg(long)]
    pub footskate: bool,
    /// Blended chunks of `--footskate`.
    #[arg(long, default_value_t = 10_000)]
    pub footskate_chunks: usize,
    /// Seed of `--footskate`'s pairs and weights.
    #[arg(long, default_value_t = 0)]
    pub footskate_seed: u64,
}

/// What `evaluate_all` measured.
pub struct Evaluation {
    pub models: Vec<ModelReport>,
    pub footskate: Option<FootskateRobustness>,
}

/// Evaluates each checkpoint on `split` of `dataset` (and, with `footskate`,
/// against footskate on blended chunks of it) and writes the report.
pub fn evaluate_all(
    models: &[PathBuf],
    dataset: &Path,
    split: &str,
    backend: Backend,
    out: &Path,
    footskate: Option<FootskateConfig>,
) -> Result<Evaluation> {
    let data = underfoot_models::data::load(dataset, &[split])
        .with_context(|| format!("loading split {split} of {}", dataset.display()))?;
    let device = backend.device();
    let params = ContactParams::default();
    let mut reports = Vec::new();
    let mut trained = Vec::new();
    for m in models {
        let (meta, t) =
            load_checkpoint(m, &device).with_context(|| format!("loading {}", m.display()))?;
        let name = meta.kind.paper_name().to_string();
        reports.push(evaluate(&name, &t, &data, &params, &device, 7));
        trained.push((name, t));
    }
    let footskate = match footskate {
        Some(config) => {
            let start = std::time::Instant::now();
            let takes: Vec<_> = data.takes.iter().collect();
            let named: Vec<(&str, &_)> = trained.iter().map(|(n, t)| (n.as_str(), t)).collect();
            let r = evaluate_footskate(&named, &takes, &params, &device, &config);
            anyhow::ensure!(
                r.chunks > 0,
                "--footskate: no two chunks of split {split} (from different takes) share a foot's contact pattern"
            );
            println!(
                "footskate: {} blended chunks from {} distinct pairs, {} models, in {:.1} s",
                r.chunks,
                r.distinct_pairs,
                named.len(),
                start.elapsed().as_secs_f64()
            );
            Some(r)
        }
        None => None,
    };
    let evaluation = Evaluation {
        models: reports,
        footskate,
    };
    write_report(out, dataset, split, &evaluation)?;
    Ok(evaluation)
}

pub fn run(args: EvalArgs) -> Result<()> {
    let mut models = args.models.clone();
    // `eval RUN DATASET` (the form): the last path is the dataset.
    let dataset = match args.dataset {
        Some(d) => d,
        None => {
            anyhow::ensure!(
                models.len() >= 2,
                "expected RUN_DIR_OR_CHECKPOINT... DATASET"
            );
            models.pop().expect("two or more")
        }
    };
    let footskate = args.footskate.then_some(FootskateConfig {
        chunks: args.footskate_chunks,
        seed: args.footskate_seed,
    });
    let evaluation = evaluate_all(
        &models,
        &dataset,
        &args.split,
        args.backend.parse()?,
        &args.out,
        footskate,
    )?;
    print!("{}", table(&evaluation.models));
    if let Some(f) = &evaluation.footskate {
        print!("{}", footskate_table(f));
    }
    println!("wrote {}", args.out.join("report.md").display());
    Ok(())
}

fn cell(v: Option<f64>, digits: usize) -> String {
    match v {
        Some(x) if x.is_finite() => format!("{x:.digits$}"),
        _ => "–".into(),
    }
}

/// The paper's Table 5.2 layout: one row per model, F1 overall and per category.
pub fn table(reports: &[ModelReport]) -> String {
    let mut s = String::from("| model | overall |");
    for c in CATEGORIES {
        let _ = write!(s, " {c} |");
    }
    s.push_str(" vGRF RMSE (% BW) | CoP median error (mm) |\n|---|---|");
    for _ in CATEGORIES {
        s.push_str("---|");
    }
    s.push_str("---|---|\n");
    for r in reports {
        let _ = write!(s, "| {} | {:.3} |", r.model, r.f1);
        for c in CATEGORIES {
            let _ = write!(s, " {} |", cell(r.f1_by_category.get(c).copied(), 3));
        }
        let _ = writeln!(
            s,
            " {} | {} |",
            cell(r.force_rmse_percent, 1),
            cell(r.cop_median_error_mm, 1)
        );
    }
    s
}

/// The footskate bins as a table: one row per bin, F1 per model.
pub fn footskate_table(f: &FootskateRobustness) -> String {
    let mut s = String::from("| footskate (m/s) | chunks |");
    for m in &f.models {
        let _ = write!(s, " {} |", m.model);
    }
    s.push_str("\n|---|---|");
    for _ in &f.models {
        s.push_str("---|");
    }
    s.push('\n');
    // Every model has the same bins: they come from the chunks' footskate.
    let Some(first) = f.models.first() else {
        return s;
    };
    for (b, bin) in first.bins.iter().enumerate() {
        let _ = write!(
            s,
            "| {:.3}–{:.3} | {} |",
            bin.footskate_lo_m_s, bin.footskate_hi_m_s, bin.chunks
        );
        for m in &f.models {
            let _ = write!(s, " {:.3} |", m.bins[b].f1);
        }
        s.push('\n');
    }
    let _ = write!(s, "| all | {} |", f.chunks);
    for m in &f.models {
        let _ = write!(s, " {:.3} |", m.f1_overall);
    }
    s.push('\n');
    s
}

/// The report's footskate section: how the chunks were made, then the table.
fn footskate_section(f: &FootskateRobustness) -> String {
    let mut md = String::from("\n## Robustness to footskate\n\n");
    let _ = write!(
        md,
        "{} blended chunks of {} frames from {} distinct (pair, foot) combinations (of {} qualifying, \
         among {} candidate chunks every {} frames), seed {}. Two chunks from different takes whose \
         heel and toe labels of one foot are identical on every frame are aligned at their first \
         frame (rotated about Z to the same hips' heading, pelvis onto pelvis horizontally plus a \
         random offset of up to {} m) and blended with a weight ramping linearly between two uniform random values, which makes that \
         foot skate while its labels stay true; F1 is on that foot's labels, pooled over bins of \
         equal chunk count, against each blended chunk's footskate (mean horizontal speed of its \
         contact points in contact, m/s).",
        f.chunks,
        f.chunk_frames,
        f.distinct_pairs,
        f.qualifying_pairs,
        f.candidate_chunks,
        f.chunk_step_frames,
        f.seed,
        f.max_offset_m
    );
    if let Some(q) = &f.footskate_m_s {
        let _ = write!(
            md,
            " Footskate: median {:.3} m/s, 10–90 % {:.3}–{:.3} m/s, max {:.3} m/s.",
            q.median, q.p10, q.p90, q.max
        );
    }
    if f.distinct_pairs < f.chunks {
        let _ = write!(
            md,
            " Fewer distinct pairs than chunks: pairs were reused with fresh weights."
        );
    }
    md.push_str("\n\n");
    md.push_str(&footskate_table(f));
    md
}

fn write_report(out: &Path, dataset: &Path, split: &str, evaluation: &Evaluation) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let reports = &evaluation.models;
    let mut json = serde_json::json!({
        "dataset": dataset.display().to_string(),
        "split": split,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
        "models": reports,
    });
    if let Some(f) = &evaluation.footskate {
        json["footskate"] = serde_json::to_value(f)?;
    }
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    let mut md = format!(
        "# Evaluation on split `{split}` of `{}`\n\n## F1 of contact labels (heel and toe, both feet, every frame)\n\n{}\n",
        dataset.display(),
        table(reports)
    );
    md.push_str("## vGRF RMSE per category (% body weight, per-foot total)\n\n| model |");
    for c in CATEGORIES {
        let _ = write!(md, " {c} |");
    }
    md.push_str("\n|---|");
    for _ in CATEGORIES {
        md.push_str("---|");
    }
    md.push('\n');
    for r in reports.iter().filter(|r| r.force_rmse_percent.is_some()) {
        let _ = write!(md, "| {} |", r.model);
        for c in CATEGORIES {
            let _ = write!(
                md,
                " {} |",
                cell(r.force_rmse_by_category.get(c).copied(), 1)
            );
        }
        md.push('\n');
    }
    md.push_str("\n## F1 against temporal tolerance and position noise\n\n| model | tolerance (s): F1 | noise std (cm): F1 |\n|---|---|---|\n");
    for r in reports {
        let tol: Vec<String> = r
            .f1_by_tolerance
            .iter()
            .map(|(t, f)| format!("{t:.2}: {f:.3}"))
            .collect();
        let noise: Vec<String> = r
            .f1_by_noise
            .iter()
            .map(|(n, f)| format!("{:.0}: {f:.3}", n * 100.0))
            .collect();
        let _ = writeln!(
            md,
            "| {} | {} | {} |",
            r.model,
            tol.join(", "),
            noise.join(", ")
        );
    }
    if let Some(f) = &evaluation.footskate {
        md.push_str(&footskate_section(f));
    }
    let plots = plot_all(out, reports, evaluation.footskate.as_ref());
    md.push_str("\n## Plots\n\n");
    match plots {
        Ok(files) => {
            for f in files {
                let _ = writeln!(md, "![{f}]({f})");
            }
        }
        Err(e) => {
            let _ = writeln!(md, "Plots not drawn: {e:#}");
        }
    }
    std::fs::write(out.join("report.md"), md)?;
    Ok(())
}

const COLOURS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// One line per series, F1 on the y axis (the style of every F1 plot here).
fn f1_chart(
    path: &Path,
    title: &str,
    x_desc: &str,
    series: &[(String, Vec<(f64, f64)>)],
) -> Result<()> {
    let root = BitMapBackend::new(path, (800, 500)).into_drawing_area();
    root.fill(&WHITE)?;
    let points = || series.iter().flat_map(|s| s.1.iter().copied());
    let xmax = points().map(|p| p.0).fold(0.0, f64::max).max(1e-3);
    let ymin = points().map(|p| p.1).fold(1.0, f64::min).min(0.9) - 0.02;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 20))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..xmax, ymin.max(0.0)..1.0)?;
    chart
        .configure_mesh()
        .x_desc(x_desc)
        .y_desc("F1")
        .label_style(("sans-serif", 12))
        .draw()?;
    for (i, (name, line)) in series.iter().enumerate() {
        let c = COLOURS[i % COLOURS.len()];
        chart
            .draw_series(LineSeries::new(line.iter().copied(), c.stroke_width(2)))?
            .label(name.clone())
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.8))
        .border_style(BLACK)
        .label_font(("sans-serif", 12))
        .draw()?;
    root.present()?;
    Ok(())
}

fn plot_all(
    out: &Path,
    reports: &[ModelReport],
    footskate: Option<&FootskateRobustness>,
) -> Result<Vec<String>> {
    crate::sync_plot::register_font()?;
    let mut files = Vec::new();
    for (name, title, x_desc, pick, scale) in [
        (
            "f1_tolerance.png",
            "F1 against temporal tolerance",
            "tolerance (s)",
            (|r: &ModelReport| r.f1_by_tolerance.clone()) as fn(&ModelReport) -> Vec<(f64, f64)>,
            1.0,
        ),
        (
            "f1_noise.png",
            "F1 against Gaussian noise on positions",
            "noise std (cm)",
            |r: &ModelReport| r.f1_by_noise.clone(),
            100.0,
        ),
    ] {
        let series: Vec<(String, Vec<(f64, f64)>)> = reports
            .iter()
            .map(|r| {
                let line = pick(r).into_iter().map(|(x, y)| (x * scale, y)).collect();
                (r.model.clone(), line)
            })
            .collect();
        f1_chart(&out.join(name), title, x_desc, &series)?;
        files.push(name.to_string());
    }
    if let Some(f) = footskate {
        let name = "f1_footskate.png";
        let series: Vec<(String, Vec<(f64, f64)>)> = f
            .models
            .iter()
            .map(|m| (m.model.clone(), m.curve.clone()))
            .collect();
        let title = format!(
            "F1 against footskate ({} blended chunks, moving average)",
            f.chunks
        );
        f1_chart(&out.join(name), &title, "footskate (m/s)", &series)?;
        files.push(name.to_string());
    }
    for r in reports.iter().filter(|r| r.force_rmse_percent.is_some()) {
        for tr in &r.traces {
            let name = format!("trace_{}.png", tr.take.replace(['/', ' '], "_"));
            plot_trace(&out.join(&name), r, tr)?;
            files.push(name);
        }
    }
    Ok(files)
}

fn plot_trace(path: &Path, r: &ModelReport, tr: &underfoot_models::eval::Trace) -> Result<()> {
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let n = tr.measured_force.len();
    let top = tr
        .measured_force
        .iter()
        .chain(tr.estimated_force.iter().flatten())
        .flat_map(|f| f.iter().copied())
        .fold(1.0f32, f32::max) as f64
        * 1.1;
    let areas = root.split_evenly((2, 1));
    for (s, area) in areas.iter().enumerate() {
        let side = ["left", "right"][s];
        let mut chart = ChartBuilder::on(area)
            .caption(
                format!(
                    "{} {}: {side} foot vGRF (body weights), contacts below",
                    r.model, tr.take
                ),
                ("sans-serif", 16),
            )
            .margin(8)
            .x_label_area_size(30)
            .y_label_area_size(50)
            .build_cartesian_2d(0.0..n as f64 / 100.0, -0.3..top)?;
        chart
            .configure_mesh()
            .x_desc("s")
            .label_style(("sans-serif", 11))
            .draw()?;
        chart
            .draw_series(LineSeries::new(
                tr.measured_force
                    .iter()
                    .enumerate()
                    .map(|(k, f)| (k as f64 / 100.0, f64::from(f[s]))),
                BLACK.stroke_width(2),
            ))?
            .label("measured")
            .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], BLACK));
        if let Some(e) = &tr.estimated_force {
            chart
                .draw_series(LineSeries::new(
                    e.iter()
                        .enumerate()
                        .map(|(k, f)| (k as f64 / 100.0, f64::from(f[s]))),
                    RED.stroke_width(2),
                ))?
                .label("estimated")
                .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], RED));
        }
        // Contact bars: heel then toe, measured (grey) over estimated (red).
        for (l, y0) in [(0usize, -0.08), (1, -0.22)] {
            for (k, (m, e)) in tr
                .measured_contact
                .iter()
                .zip(&tr.estimated_contact)
                .enumerate()
            {
                let x = k as f64 / 100.0;
                if m[2 * s + l] {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x, y0), (x + 0.01, y0 + 0.05)],
                        BLACK.mix(0.5).filled(),
                    )))?;
                }
                if e[2 * s + l] {
                    chart.draw_series(std::iter::once(Rectangle::new(
                        [(x, y0 - 0.05), (x + 0.01, y0)],
                        RED.mix(0.5).filled(),
                    )))?;
                }
            }
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()?;
    }
    root.present()?;
    Ok(())
}
