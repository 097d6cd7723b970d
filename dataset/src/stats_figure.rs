//! What a dataset holds as a figure (`underfoot stats --plot`, feature
//! `plots`): minutes per activity (left) and the histogram of per-foot vGRF
//! in body weights over loaded frames (right).

use std::path::{Path, PathBuf};

use plotters::prelude::*;
use thiserror::Error;

use crate::stats::Stats;

#[derive(Debug, Error)]
pub enum FigureError {
    #[error(transparent)]
    Font(#[from] underfoot_plot::FontError),
    #[error("{}: {what}", path.display())]
    Draw { path: PathBuf, what: String },
}

/// The histogram's range, body weights: 0 to 3 (a run's peaks reach about
/// 2.5); heavier frames go into the last bin.
const FORCE_MAX_BW: f64 = 3.0;
const BINS: usize = 60;
/// A foot counts as loaded above this many body weights.
const LOADED_BW: f32 = 0.01;

/// Draws the figure into `path` (PNG, 1200 x 500).
pub fn draw_stats(path: &Path, s: &Stats) -> Result<(), FigureError> {
    underfoot_plot::register_font()?;
    draw(path, s).map_err(|e| FigureError::Draw {
        path: path.to_path_buf(),
        what: e.to_string(),
    })
}

/// Per bin of [`FORCE_MAX_BW`] / [`BINS`] body weights, the loaded frames
/// whose per-foot vGRF falls in it.
pub fn force_histogram(forces: &[f32]) -> Vec<usize> {
    let mut counts = vec![0usize; BINS];
    for f in forces.iter().filter(|f| **f > LOADED_BW) {
        let b = ((f64::from(*f) / FORCE_MAX_BW) * BINS as f64).floor() as usize;
        counts[b.min(BINS - 1)] += 1;
    }
    counts
}

fn draw(path: &Path, s: &Stats) -> Result<(), Box<dyn std::error::Error>> {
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
    let counts = force_histogram(&s.forces);
    let peak = counts.iter().copied().max().unwrap_or(1).max(1) as f64;
    let mut hist = ChartBuilder::on(&right)
        .caption("per-foot vGRF when loaded", ("sans-serif", 18))
        .margin(10)
        .x_label_area_size(40)
        .y_label_area_size(60)
        .build_cartesian_2d(0.0..FORCE_MAX_BW, 0.0..peak * 1.1)?;
    hist.configure_mesh()
        .x_desc("body weights")
        .y_desc("frames")
        .label_style(("sans-serif", 11))
        .draw()?;
    let width = FORCE_MAX_BW / BINS as f64;
    hist.draw_series(counts.iter().enumerate().map(|(i, c)| {
        let x0 = i as f64 * width;
        Rectangle::new([(x0, 0.0), (x0 + width, *c as f64)], RED.mix(0.6).filled())
    }))?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_histogram_bins_loaded_frames_by_a_twentieth_of_a_body_weight() {
        // 0.05 body weights per bin; unloaded frames (<= 0.01) are left out,
        // the heaviest go into the last bin.
        let forces = [0.0, 0.01, 0.02, 0.049, 0.051, 1.0, 2.999, 3.0, 7.5];
        let counts = force_histogram(&forces);
        assert_eq!(counts.len(), 60);
        assert_eq!(counts[0], 2);
        assert_eq!(counts[1], 1);
        assert_eq!(counts[20], 1);
        assert_eq!(counts[59], 3);
        assert_eq!(counts.iter().sum::<usize>(), 7);
    }
}
