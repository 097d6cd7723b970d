//! The report's PNG plots (the `plots` feature): F1 against temporal
//! tolerance, position noise and footskate, and per take Ψ's vGRF and
//! contacts against the measured ones. Labels need a TrueType font
//! (`underfoot_plot::register_font`).

use std::error::Error;
use std::path::Path;

use plotters::coord::Shift;
use plotters::prelude::*;
use underfoot_plot::series::{Chart, legend, named_line};

use crate::eval::{ModelReport, Trace};
use crate::robustness::FootskateRobustness;

/// Why no plot was drawn: a missing font, or what plotters said.
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct PlotError(String);

type Drawn = Result<(), Box<dyn Error>>;

const COLOURS: [RGBColor; 6] = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];

/// Draws every plot of the report into `out`; returns their file names.
pub fn draw_all(
    out: &Path,
    reports: &[ModelReport],
    footskate: Option<&FootskateRobustness>,
) -> Result<Vec<String>, PlotError> {
    underfoot_plot::register_font().map_err(|e| PlotError(e.to_string()))?;
    fn failed(name: &str) -> impl Fn(Box<dyn Error>) -> PlotError + '_ {
        move |e| PlotError(format!("{name}: {e}"))
    }
    let mut files = Vec::new();
    type Pick = fn(&ModelReport) -> &[(f64, f64)];
    let curves: [(&str, &str, &str, Pick, f64); 2] = [
        (
            "f1_tolerance.png",
            "F1 against temporal tolerance",
            "tolerance (s)",
            |r| &r.f1_by_tolerance,
            1.0,
        ),
        (
            "f1_noise.png",
            "F1 against Gaussian noise on positions",
            "noise std (cm)",
            |r| &r.f1_by_noise,
            100.0,
        ),
    ];
    for (name, title, x_desc, pick, scale) in curves {
        let series: Vec<(String, Vec<(f64, f64)>)> = reports
            .iter()
            .map(|r| {
                let line = pick(r).iter().map(|&(x, y)| (x * scale, y)).collect();
                (r.model.clone(), line)
            })
            .collect();
        f1_chart(&out.join(name), title, x_desc, &series).map_err(failed(name))?;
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
        f1_chart(&out.join(name), &title, "footskate (m/s)", &series).map_err(failed(name))?;
        files.push(name.to_string());
    }
    for r in reports.iter().filter(|r| r.force_rmse_percent.is_some()) {
        for tr in &r.traces {
            let name = format!("trace_{}.png", tr.take.replace(['/', ' '], "_"));
            plot_trace(&out.join(&name), r, tr).map_err(failed(&name))?;
            files.push(name);
        }
    }
    Ok(files)
}

/// One line per series, F1 on the y axis (the style of every F1 plot here).
fn f1_chart(path: &Path, title: &str, x_desc: &str, series: &[(String, Vec<(f64, f64)>)]) -> Drawn {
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
        named_line(&mut chart, name, c, line.iter().copied())?;
    }
    legend(&mut chart)?;
    root.present()?;
    Ok(())
}

/// A take's per-foot vGRF (body weights) against time (s), estimated over
/// measured, with the contacts as bars below: one panel per foot.
fn plot_trace(path: &Path, r: &ModelReport, tr: &Trace) -> Drawn {
    let root = BitMapBackend::new(path, (1000, 600)).into_drawing_area();
    root.fill(&WHITE)?;
    let top = tr
        .measured_force
        .iter()
        .chain(tr.estimated_force.iter().flatten())
        .flat_map(|f| f.iter().copied())
        .fold(1.0f32, f32::max) as f64
        * 1.1;
    for (side, area) in root.split_evenly((2, 1)).iter().enumerate() {
        foot_panel(area, r, tr, side, top)?;
    }
    root.present()?;
    Ok(())
}

type Panel<'a, 'b> = Chart<'a, BitMapBackend<'b>>;

/// One foot's panel of [`plot_trace`] (side 0 left, 1 right).
fn foot_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    r: &ModelReport,
    tr: &Trace,
    side: usize,
    top: f64,
) -> Drawn {
    let name = ["left", "right"][side];
    let seconds = tr.measured_force.len() as f64 / 100.0;
    let mut chart = ChartBuilder::on(area)
        .caption(
            format!(
                "{} {}: {name} foot vGRF (body weights), contacts below",
                r.model, tr.take
            ),
            ("sans-serif", 16),
        )
        .margin(8)
        .x_label_area_size(30)
        .y_label_area_size(50)
        .build_cartesian_2d(0.0..seconds, -0.3..top)?;
    chart
        .configure_mesh()
        .x_desc("s")
        .label_style(("sans-serif", 11))
        .draw()?;
    let line = |forces: &[[f32; 2]]| -> Vec<(f64, f64)> {
        forces
            .iter()
            .enumerate()
            .map(|(k, f)| (k as f64 / 100.0, f64::from(f[side])))
            .collect()
    };
    named_line(&mut chart, "measured", BLACK, line(&tr.measured_force))?;
    if let Some(e) = &tr.estimated_force {
        named_line(&mut chart, "estimated", RED, line(e))?;
    }
    contact_bars(&mut chart, tr, side)?;
    legend(&mut chart)?;
    Ok(())
}

/// Contact bars: heel then toe, measured (grey) over estimated (red), one
/// 10 ms bar per frame in contact.
fn contact_bars(chart: &mut Panel, tr: &Trace, side: usize) -> Drawn {
    for (location, y0) in [(0usize, -0.08), (1, -0.22)] {
        let label = 2 * side + location;
        for (k, (m, e)) in tr
            .measured_contact
            .iter()
            .zip(&tr.estimated_contact)
            .enumerate()
        {
            let x = k as f64 / 100.0;
            if m[label] {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x, y0), (x + 0.01, y0 + 0.05)],
                    BLACK.mix(0.5).filled(),
                )))?;
            }
            if e[label] {
                chart.draw_series(std::iter::once(Rectangle::new(
                    [(x, y0 - 0.05), (x + 0.01, y0)],
                    RED.mix(0.5).filled(),
                )))?;
            }
        }
    }
    Ok(())
}
