//! The sync jumps as a figure (`underfoot sync --plot`, feature `plots`): the
//! vertical force around the first and last jump, the suit's from its centre
//! of mass and each insole's from its pressures, on each device's own clock
//! (left column) and after alignment (right column). Forces are in multiples
//! of standing (body weights for the suit, each insole's own standing load).

use std::path::{Path, PathBuf};

use plotters::coord::Shift;
use plotters::prelude::*;
use thiserror::Error;
use underfoot_plot::series::{legend, named_line};

use crate::detect::JumpEvent;
use crate::force::{SuitForce, insole_force, load_level, lowpass_rows};
use crate::track::{InsoleTrack, MotionTrack};
use crate::{ClockFit, SyncReport};

#[derive(Debug, Error)]
pub enum PlotError {
    #[error(transparent)]
    Font(#[from] underfoot_plot::FontError),
    /// The alignment used no jumps (a whole-take match): nothing to draw.
    #[error("the plot draws the sync jumps; this alignment used none ({method})")]
    NoJumps { method: String },
    #[error("{}: {what}", path.display())]
    Draw { path: PathBuf, what: String },
}

/// (seconds from the jump's centre, force in multiples of standing).
type Trace = Vec<(f64, f64)>;

/// Draws the figure into `path` (PNG, 1400 x 900).
pub fn plot_jumps(
    path: &Path,
    report: &SyncReport,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
) -> Result<(), PlotError> {
    underfoot_plot::register_font()?;
    if report.jumps.suit.is_empty() {
        return Err(PlotError::NoJumps {
            method: report.method.clone(),
        });
    }
    let drawn = draw(path, report, motion, insoles);
    drawn.map_err(|e| PlotError::Draw {
        path: path.to_path_buf(),
        what: e.to_string(),
    })
}

type Drawn = Result<(), Box<dyn std::error::Error>>;

fn draw(
    path: &Path,
    report: &SyncReport,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
) -> Drawn {
    let suit = SuitForce::new(motion);
    // Each insole's force in multiples of its own standing load, as the
    // suit's is in body weights.
    let standing = insoles.map(|t| {
        let f = lowpass_rows(&t.time_s, &insole_force(t), suit.sigma_s, 0.5);
        let level = load_level(&f).unwrap_or(1.0);
        f.iter().map(|v| v / level).collect::<Vec<f32>>()
    });
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let title = format!(
        "take {}: vertical force around the sync jumps (standing = 1)",
        report.take
    );
    let root = root.titled(&title, ("sans-serif", 24))?;
    let jumps = &report.jumps;
    let panels = root.split_evenly((jumps.suit.len().min(2), 2));
    for (row, suit_jump) in jumps.suit.iter().take(2).enumerate() {
        let centre_s = suit_jump.centre_s();
        let suit_trace: Trace = (0..=400)
            .filter_map(|i| {
                let x = -1.0 + f64::from(i) * 0.005;
                suit.at(centre_s + x).map(|v| (x, v))
            })
            .collect();
        for (col, aligned) in [false, true].into_iter().enumerate() {
            let mut traces = vec![(
                "suit, centre of mass: 1 + a_z / g",
                BLACK,
                suit_trace.clone(),
            )];
            traces.extend(insole_traces(
                report, insoles, &standing, row, centre_s, aligned,
            ));
            draw_panel(&panels[row * 2 + col], caption(row, aligned), traces)?;
        }
    }
    root.present()?;
    Ok(())
}

/// Each insole's trace around its `row`-th jump: centred on its own
/// detection, or mapped onto the suit's clock by its fit.
fn insole_traces(
    report: &SyncReport,
    insoles: [&InsoleTrack; 2],
    standing: &[Vec<f32>; 2],
    row: usize,
    centre_s: f64,
    aligned: bool,
) -> Vec<(&'static str, RGBColor, Trace)> {
    let fits: [&ClockFit; 2] = [&report.left_insole, &report.right_insole];
    let own: [&Vec<JumpEvent>; 2] = [&report.jumps.left_insole, &report.jumps.right_insole];
    let mut traces = Vec::new();
    for k in 0..2 {
        let Some(jump) = own[k].get(row) else {
            continue;
        };
        let trace: Trace = insoles[k]
            .time_s
            .iter()
            .zip(&standing[k])
            .filter(|(_, v)| v.is_finite())
            .map(|(&tau, &v)| {
                let x = if aligned {
                    fits[k].model.to_suit(tau) - centre_s
                } else {
                    tau - jump.centre_s()
                };
                (x, f64::from(v))
            })
            .filter(|(x, _)| (-1.0..=1.0).contains(x))
            .collect();
        let (name, colour) = [("left insole", BLUE), ("right insole", RED)][k];
        traces.push((name, colour, trace));
    }
    traces
}

fn caption(row: usize, aligned: bool) -> &'static str {
    match (row, aligned) {
        (0, false) => "first jump, each device on its own clock (centred on its detection)",
        (0, true) => "first jump, aligned (suit clock)",
        (_, false) => "last jump, each device on its own clock (centred on its detection)",
        (_, true) => "last jump, aligned (suit clock)",
    }
}

fn draw_panel(
    area: &DrawingArea<BitMapBackend, Shift>,
    caption: &str,
    traces: Vec<(&'static str, RGBColor, Trace)>,
) -> Drawn {
    // Up to 6 times standing: a landing's peak, not an outlier, sets the scale.
    let top = traces
        .iter()
        .flat_map(|t| t.2.iter().map(|p| p.1))
        .fold(2.0f64, f64::max)
        .min(6.0)
        * 1.05;
    let mut chart = ChartBuilder::on(area)
        .caption(caption, ("sans-serif", 16))
        .margin(10)
        .x_label_area_size(35)
        .y_label_area_size(45)
        .build_cartesian_2d(-1.0f64..1.0f64, 0.0f64..top)?;
    chart
        .configure_mesh()
        .x_desc("seconds from the jump's centre")
        .y_desc("vertical force (standing = 1)")
        .label_style(("sans-serif", 12))
        .draw()?;
    for (name, colour, trace) in traces {
        named_line(&mut chart, name, colour, trace)?;
    }
    legend(&mut chart)?;
    Ok(())
}
