//! `underfoot eval`: evaluate trained models on a split and write
//! `report.json`, `report.md` and PNG plots.

use std::collections::BTreeSet;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use plotters::prelude::*;
use underfoot_dataset::Split;
use underfoot_models::data::Data;
use underfoot_models::eval::{ModelReport, evaluate};
use underfoot_models::model::{CheckpointMeta, Trained, load_checkpoint};
use underfoot_models::provenance::{
    DatasetOrigin, LeakCheck, check_leak, leak_error, row_label, run_name,
};
use underfoot_models::report::{footskate_table, report_json, report_markdown, table};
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
    #[arg(long, value_enum, default_value_t = Split::Test)]
    pub split: Split,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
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
    /// Evaluate a checkpoint even on subjects it trained or validated on
    /// (to measure how it fits its own training data, say); the report
    /// marks the row. Without it such a checkpoint is refused.
    #[arg(long)]
    pub allow_leak: bool,
}

/// What `evaluate_all` measured.
pub struct Evaluation {
    pub models: Vec<ModelReport>,
    pub footskate: Option<FootskateRobustness>,
    /// The evaluated dataset's folder and hashes.
    pub dataset: Option<DatasetOrigin>,
}

/// A checkpoint loaded for evaluation, with its row's label.
struct Loaded {
    path: PathBuf,
    meta: CheckpointMeta,
    trained: Trained,
    run: String,
    label: String,
    leaked: Vec<String>,
}

/// Checks every loaded checkpoint against the split before any is
/// evaluated (evaluation takes minutes; a refusal should not wait for it):
/// one whose training or validation subjects are in the split is refused
/// unless `allow_leak`; one that does not say what it trained on gets a
/// note. Rows are labelled by model and run, and by path where two runs
/// share a name.
fn check_all(
    checkpoints: Vec<(PathBuf, CheckpointMeta, Trained)>,
    data: &Data,
    dataset: &Path,
    split: Split,
    allow_leak: bool,
) -> Result<Vec<Loaded>> {
    let subjects: BTreeSet<&str> = data.takes.iter().map(|t| t.subject.as_str()).collect();
    let mut loaded = Vec::new();
    for (path, meta, trained) in checkpoints {
        let m = &path;
        let run = run_name(&meta, m);
        let leaked = match check_leak(&meta, subjects.iter().copied()) {
            LeakCheck::Clean => Vec::new(),
            LeakCheck::Unknown => {
                // `import-torch` names its file in the source; the published
                // Ψ trained on the public dataset's subjects, which a split
                // of that dataset may hold.
                let why = if meta.source.starts_with("imported from PyTorch") {
                    "imported with import-torch: the published Ψ trained on the public dataset's own subjects"
                } else {
                    "written before checkpoints recorded it"
                };
                eprintln!(
                    "note: {} does not record what it was trained on ({why}): evaluated without checking that split {split} holds none of its training subjects",
                    m.display()
                );
                Vec::new()
            }
            LeakCheck::Leak {
                run,
                subjects: seen,
            } => {
                let e = leak_error(m, &run, split, dataset, seen.clone());
                if !allow_leak {
                    bail!(
                        "{e}; evaluate it on a split of other subjects, or pass --allow-leak to evaluate it anyway (the report marks the row)"
                    );
                }
                eprintln!(
                    "warning: {e}; evaluated anyway (--allow-leak), the report marks the row"
                );
                seen
            }
        };
        if let (Some(p), Some(here)) = (
            meta.provenance.as_ref().and_then(|p| p.dataset.as_ref()),
            data.origin.as_ref(),
        ) && p.takes_sha256 != here.takes_sha256
        {
            eprintln!(
                "note: {} was trained on {} (takes.parquet {}), not on this dataset (takes.parquet {}): subjects are compared by id",
                m.display(),
                p.path,
                p.short_hash(),
                here.short_hash()
            );
        }
        let label = row_label(meta.kind, &run);
        loaded.push(Loaded {
            path: path.clone(),
            meta,
            trained,
            run,
            label,
            leaked,
        });
    }
    // Two checkpoints of runs that share a name (run folders `a/psi` and
    // `b/psi`): their paths tell the rows apart.
    let labels: Vec<String> = loaded.iter().map(|l| l.label.clone()).collect();
    for l in &mut loaded {
        if labels.iter().filter(|x| **x == l.label).count() > 1 {
            l.label = format!("{} — {}", l.meta.kind.paper_name(), l.path.display());
        }
    }
    Ok(loaded)
}

/// Evaluates each checkpoint on `split` of `dataset` (and, with `footskate`,
/// against footskate on blended chunks of it) and writes the report. A
/// checkpoint trained or validated on subjects of the split is refused
/// unless `allow_leak`.
pub fn evaluate_all(
    models: &[PathBuf],
    dataset: &Path,
    split: Split,
    backend: Backend,
    out: &Path,
    footskate: Option<FootskateConfig>,
    allow_leak: bool,
) -> Result<Evaluation> {
    let data = underfoot_models::data::load(dataset, &[split])
        .with_context(|| format!("loading split {split} of {}", dataset.display()))?;
    let device = backend.device();
    let params = ContactParams::default();
    let mut checkpoints = Vec::new();
    for m in models {
        let (meta, t) =
            load_checkpoint(m, &device).with_context(|| format!("loading {}", m.display()))?;
        checkpoints.push((m.clone(), meta, t));
    }
    let loaded = check_all(checkpoints, &data, dataset, split, allow_leak)?;
    let mut reports = Vec::new();
    let mut trained = Vec::new();
    for l in loaded {
        let mut r = evaluate(&l.label, &l.trained, &data, &params, &device, 7)?;
        r.run = Some(l.run);
        r.checkpoint = Some(l.path.display().to_string());
        r.provenance = l.meta.provenance;
        r.leaked_subjects = l.leaked;
        reports.push(r);
        trained.push((l.label, l.trained));
    }
    let footskate = match footskate {
        Some(config) => {
            let start = std::time::Instant::now();
            let takes: Vec<_> = data.takes.iter().collect();
            let named: Vec<(&str, &_)> = trained.iter().map(|(n, t)| (n.as_str(), t)).collect();
            let r = evaluate_footskate(&named, &takes, &params, &device, &config)?;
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
        dataset: data.origin.clone(),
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
        args.split,
        args.backend,
        &args.out,
        footskate,
        args.allow_leak,
    )?;
    print!("{}", table(&evaluation.models));
    if let Some(f) = &evaluation.footskate {
        print!("{}", footskate_table(f));
    }
    println!("wrote {}", args.out.join("report.md").display());
    Ok(())
}

fn write_report(out: &Path, dataset: &Path, split: Split, evaluation: &Evaluation) -> Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let reports = &evaluation.models;
    let name = dataset.display().to_string();
    let footskate = evaluation.footskate.as_ref();
    let mut json = report_json(&name, split, reports, footskate)?;
    // The evaluated dataset's hashes, to compare with each row's provenance.
    json["dataset_origin"] = underfoot_models::report::as_written(&evaluation.dataset)?;
    std::fs::write(
        out.join("report.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    let mut md = report_markdown(&name, split, reports, footskate);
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
