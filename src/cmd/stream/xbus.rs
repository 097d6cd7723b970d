//! `underfoot sim stream xbus`: a simulated MTi on a pseudo-terminal.

use std::fs;
use std::path::PathBuf;
use std::time::Duration;

use crate::arg_value::seconds;
use anyhow::{Context, Result, bail};
use underfoot_drivers::xbus::data_id::NumberFormat;
use underfoot_sim::stream::xbus::{MtiConfig, MtiEmitter, PtyPair};
use underfoot_sim::{Activity, Take};

#[derive(clap::Args, Debug, Clone)]
pub struct StreamXbusArgs {
    /// Path of a symlink to create, pointing at the pseudo-terminal's slave.
    #[arg(long)]
    pub pty: PathBuf,
    /// Pace: 1 is real time, 10 ten times faster.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Device seconds to stream once measuring.
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = seconds)]
    pub seconds: f64,
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Probability per frame of a garbage burst.
    #[arg(long, default_value_t = 0.0)]
    pub garbage: f64,
    /// PacketCounter of the first sample.
    #[arg(long, default_value_t = 0)]
    pub start_counter: u16,
    /// Number format before a host configures one: float32, fixed1220, fixed1632, float64.
    #[arg(long, default_value_t = NumberFormat::Float32)]
    pub format: NumberFormat,
}

/// Plays a simulated MTi on a pseudo-terminal until `seconds` of data have
/// been streamed (it waits in configuration mode for GoToMeasurement, as a
/// host configures it first), then prints what it injected.
pub fn stream(args: StreamXbusArgs) -> Result<()> {
    if !(args.speed > 0.0 && args.speed.is_finite()) {
        bail!("--speed must be a positive number, not {}", args.speed);
    }
    if !(0.0..=1.0).contains(&args.garbage) {
        bail!("--garbage is a probability in 0..=1, not {}", args.garbage);
    }
    let mut pty = PtyPair::open().context("cannot create a pseudo-terminal pair")?;
    let slave_name = pty.slave_path().to_string();
    if fs::symlink_metadata(&args.pty).is_ok_and(|m| m.file_type().is_symlink()) {
        fs::remove_file(&args.pty)
            .with_context(|| format!("cannot replace {}", args.pty.display()))?;
    }
    std::os::unix::fs::symlink(&slave_name, &args.pty)
        .with_context(|| format!("cannot link {} to {slave_name}", args.pty.display()))?;
    println!("{} -> {slave_name}", args.pty.display());
    // The emitter loops the take: two minutes of walking are plenty.
    let take = Take::of_seed(
        "xbus",
        Activity::Walk,
        args.seconds.clamp(2.0, 120.0),
        args.seed,
    )?;
    let config = MtiConfig {
        format: args.format,
        speed: args.speed,
        start_counter: args.start_counter,
        duration_s: Some(args.seconds),
        wall_limit: Some(Duration::from_secs_f64(args.seconds / args.speed + 600.0)),
        garbage: args.garbage,
        seed: args.seed,
        ..MtiConfig::default()
    };
    let report = MtiEmitter::new(take, config).run_pty(&mut pty);
    let _ = fs::remove_file(&args.pty);
    println!("{}", report?);
    Ok(())
}
