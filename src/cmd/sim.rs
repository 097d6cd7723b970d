//! `underfoot sim`: a simulated capture session in the UnderPressure raw layout.

use std::path::PathBuf;
use std::time::Instant;

use crate::arg_value::seconds;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use indicatif::ProgressBar;
use underfoot_sim::session::{SessionSummary, simulate_session};
use underfoot_sim::{Activity, SensorModels, SessionConfig};

#[derive(Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct SimArgs {
    /// Play a simulated take as live device traffic instead of writing files.
    #[command(subcommand)]
    pub stream: Option<SimCommand>,
    /// Session folder to write (created if missing).
    #[arg(long, required = true)]
    pub out: Option<PathBuf>,
    /// Number of subjects (S1, S2, ...).
    #[arg(long, default_value_t = 1)]
    pub subjects: usize,
    /// Activities, one take each per subject, comma-separated
    /// (walk-slow, walk, walk-fast, run, walk-backward, run-backward, run-sideways,
    /// hop, stairs-up, stairs-down, obstacle, idle, sit, crouch, jump; or "all").
    #[arg(long, default_value = "walk,run", value_delimiter = ',')]
    pub activities: Vec<String>,
    /// Seconds of activity per take (the sync jumps and quiet standing come on top).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = seconds)]
    pub seconds: f64,
    /// Random seed: the same seed writes the same bytes.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (0: one per core); the output does not depend on it.
    #[arg(long, default_value_t = 0)]
    pub jobs: usize,
    /// Also write each take's true `sync.csv` (UnderPressure's manual alignment).
    #[arg(long)]
    pub sync_csv: bool,
    /// Leave MVN's velocity and acceleration elements out of the MVNX files
    /// (fixed sensor model; a random model draws this per take).
    #[arg(long)]
    pub no_derivatives: bool,
    /// `fixed`: the reference sensor model; `random`: IMU placement, tilt,
    /// filter, gyroscope state, biases, pressure gain, suit rate, derived
    /// elements, noise and dropped frames drawn per take (in its truth file).
    #[arg(long, default_value = "fixed")]
    pub sensor_models: SensorModels,
}

#[derive(Subcommand)]
pub enum SimCommand {
    /// Emit a simulated take as a device's live stream (MVN, OpenGo, Xbus, BLE).
    Stream {
        #[command(subcommand)]
        device: crate::stream::Stream,
    },
}

fn config(args: &SimArgs) -> Result<SessionConfig> {
    anyhow::ensure!(args.subjects > 0, "--subjects must be at least 1");
    anyhow::ensure!(
        args.seconds.is_finite() && args.seconds >= 5.0,
        "--seconds must be at least 5 (got {})",
        args.seconds
    );
    let mut cfg = SessionConfig::new(
        args.subjects,
        Activity::parse_list(&args.activities)?,
        args.seconds,
        args.seed,
    );
    cfg.derivatives = !args.no_derivatives;
    cfg.sync_csv = args.sync_csv;
    cfg.sensors = args.sensor_models;
    Ok(cfg)
}

/// Runs a session with a progress bar; returns what was written.
fn simulate(cfg: &SessionConfig, out: &std::path::Path, jobs: usize) -> Result<SessionSummary> {
    let bar = ProgressBar::new((cfg.subjects * cfg.activities.len()) as u64);
    bar.set_style(crate::build::take_bar_style());
    let summary = simulate_session(cfg, out, jobs, &mut |p| {
        bar.set_position(p.takes_done as u64);
        bar.set_message(format!(
            "{} ({:.0} s simulated)",
            p.last_take, p.seconds_done
        ));
    })
    .with_context(|| format!("simulating into {}", out.display()))?;
    bar.finish_and_clear();
    Ok(summary)
}

pub fn run(args: SimArgs) -> Result<()> {
    if let Some(SimCommand::Stream { device }) = args.stream {
        return crate::stream::run(device);
    }
    let out = args.out.clone().context("--out is required")?;
    let cfg = config(&args)?;
    let start = Instant::now();
    let summary = simulate(&cfg, &out, args.jobs)?;
    let elapsed = start.elapsed().as_secs_f64();
    let seconds = summary.recorded_s();
    println!(
        "wrote {} takes of {} subject(s) to {}: {:.1} min recorded, MVNX {:.1} MB, text {:.1} MB, in {:.1} s ({:.0}x real time)",
        summary.takes.len(),
        cfg.subjects,
        out.display(),
        seconds / 60.0,
        summary.mvnx_bytes() as f64 / 1e6,
        summary.text_bytes() as f64 / 1e6,
        elapsed,
        seconds / elapsed.max(1e-9)
    );
    Ok(())
}
