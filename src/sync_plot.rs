//! `underfoot sync --plot`: the vertical force around both sync jumps (the
//! suit's from its centre of mass, each insole's from its pressures), on each
//! device's own clock and after alignment.

use std::path::Path;

use anyhow::{Context, Result, bail};
use plotters::prelude::*;
use underfoot_sync::force::{SuitForce, insole_force, load_level, lowpass_rows};
use underfoot_sync::{ClockFit, InsoleTrack, JumpEvent, MotionTrack, SyncReport};

const FONT_PATHS: [&str; 2] = [
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
];

/// Registers a TrueType font for the labels (plotters draws no text without one).
pub fn register_font() -> Result<()> {
    let candidates: Vec<String> = std::env::var("UNDERFOOT_FONT")
        .ok()
        .into_iter()
        .chain(FONT_PATHS.iter().map(|s| s.to_string()))
        .collect();
    for path in &candidates {
        if let Ok(bytes) = std::fs::read(path) {
            let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
            if register_font_bytes(bytes) {
                return Ok(());
            }
        }
    }
    bail!(
        "--plot needs a TrueType font for its labels; none at {} (install fonts-dejavu-core, or set UNDERFOOT_FONT to a .ttf file)",
        candidates.join(", ")
    )
}

fn register_font_bytes(bytes: &'static [u8]) -> bool {
    plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
}

type Trace = Vec<(f64, f64)>;

pub fn plot(
    path: &Path,
    report: &SyncReport,
    motion: &MotionTrack,
    insoles: [&InsoleTrack; 2],
) -> Result<()> {
    register_font()?;
    let jumps = &report.jumps;
    if jumps.suit.is_empty() {
        bail!(
            "--plot draws the sync jumps; this alignment used none ({})",
            report.method
        );
    }
    let suit = SuitForce::new(motion);
    // Each insole's force in multiples of its own standing load, as the
    // suit's is in body weights.
    let g = insoles.map(|t| {
        let f = lowpass_rows(&t.time_s, &insole_force(t), suit.sigma_s, 0.5);
        let level = load_level(&f).unwrap_or(1.0);
        f.iter().map(|v| v / level).collect::<Vec<f32>>()
    });
    let fits: [&ClockFit; 2] = [&report.left_insole, &report.right_insole];
    let own: [&Vec<JumpEvent>; 2] = [&jumps.left_insole, &jumps.right_insole];
    let root = BitMapBackend::new(path, (1400, 900)).into_drawing_area();
    root.fill(&WHITE)?;
    let root = root.titled(
        &format!(
            "take {}: vertical force around the sync jumps (standing = 1)",
            report.take
        ),
        ("sans-serif", 24),
    )?;
    let rows = jumps.suit.len().min(2);
    let panels = root.split_evenly((rows, 2));
    for (row, suit_jump) in jumps.suit.iter().take(2).enumerate() {
        let c = suit_jump.centre_s();
        let suit_trace: Trace = (0..=400)
            .filter_map(|i| {
                let x = -1.0 + i as f64 * 0.005;
                suit.at(c + x).map(|v| (x, v))
            })
            .collect();
        for (col, aligned) in [false, true].into_iter().enumerate() {
            let mut traces: Vec<(String, RGBColor, Trace)> = vec![(
                "suit, centre of mass: 1 + a_z / g".into(),
                BLACK,
                suit_trace.clone(),
            )];
            for k in 0..2 {
                let Some(j) = own[k].get(row) else { continue };
                let t = &insoles[k].time_s;
                let trace: Trace = t
                    .iter()
                    .zip(&g[k])
                    .filter(|(_, v)| v.is_finite())
                    .map(|(&tau, &v)| {
                        let x = if aligned {
                            fits[k].model.to_suit(tau) - c
                        } else {
                            tau - j.centre_s()
                        };
                        (x, f64::from(v))
                    })
                    .filter(|(x, _)| (-1.0..=1.0).contains(x))
                    .collect();
                let (name, colour) = if k == 0 {
                    ("left insole", BLUE)
                } else {
                    ("right insole", RED)
                };
                traces.push((name.into(), colour, trace));
            }
            let caption = match (row, aligned) {
                (0, false) => "first jump, each device on its own clock (centred on its detection)",
                (0, true) => "first jump, aligned (suit clock)",
                (_, false) => "last jump, each device on its own clock (centred on its detection)",
                (_, true) => "last jump, aligned (suit clock)",
            };
            let top = traces
                .iter()
                .flat_map(|t| t.2.iter().map(|p| p.1))
                .fold(2.0f64, f64::max)
                .min(6.0)
                * 1.05;
            let mut chart = ChartBuilder::on(&panels[row * 2 + col])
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
                chart
                    .draw_series(LineSeries::new(trace, colour.stroke_width(2)))?
                    .label(name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                    });
            }
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 12))
                .draw()?;
        }
    }
    root.present()
        .with_context(|| format!("writing {}", path.display()))?;
    Ok(())
}
