//! `underfoot eval`: evaluate trained models on a split and write
//! `report.json`, `report.md` and PNG plots.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use plotters::prelude::*;
use underfoot_models::eval::{CATEGORIES, ModelReport, evaluate};
use underfoot_models::model::load_checkpoint;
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
}

/// Evaluates each checkpoint on `split` of `dataset` and writes the report.
pub fn evaluate_all(
    models: &[PathBuf],
    dataset: &Path,
    split: &str,
    backend: Backend,
    out: &Path,
) -> Result<Vec<ModelReport>> {
    let data = underfoot_models::data::load(dataset, &[split])
        .with_context(|| format!("loading split {split} of {}", dataset.display()))?;
    let device = backend.device();
    let mut reports = Vec::new();
    for m in models {
        let (meta, trained) =
            load_checkpoint(m, &device).with_context(|| format!("loading {}", m.display()))?;
        let name = meta.kind.paper_name().to_string();
        reports.push(evaluate(
            &name,
            &trained,
            &data,
            &ContactParams::default(),
            &device,
            7,
        ));
    }
    write_report(out, dataset, split, &reports)?;
    Ok(reports)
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
    let reports = evaluate_all(
        &models,
        &dataset,
        &args.split,
        args.backend.parse()?,
        &args.out,
    )?;
    print!("{}", table(&reports));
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

fn write_report(out: &Path, dataset: &Path, split: &str, reports: &[ModelReport]) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let json = serde_json::json!({
        "dataset": dataset.display().to_string(),
        "split": split,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
        "models": reports,
    });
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
    let plots = plot_all(out, reports);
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

fn plot_all(out: &Path, reports: &[ModelReport]) -> Result<Vec<String>> {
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
        let path = out.join(name);
        let root = BitMapBackend::new(&path, (800, 500)).into_drawing_area();
        root.fill(&WHITE)?;
        let xmax = reports
            .iter()
            .flat_map(|r| pick(r).into_iter().map(|p| p.0 * scale))
            .fold(0.0, f64::max)
            .max(1e-3);
        let ymin = reports
            .iter()
            .flat_map(|r| pick(r).into_iter().map(|p| p.1))
            .fold(1.0, f64::min)
            .min(0.9)
            - 0.02;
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
        for (i, r) in reports.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            chart
                .draw_series(LineSeries::new(
                    pick(r).into_iter().map(|(x, y)| (x * scale, y)),
                    c.stroke_width(2),
                ))?
                .label(r.model.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .label_font(("sans-serif", 12))
            .draw()?;
        root.present()?;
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
