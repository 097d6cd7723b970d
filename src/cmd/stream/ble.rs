//! `underfoot sim stream ble`: a simulated take's insoles as BLE
//! notifications through the simulated link, into the driver.

use crate::arg_value::seconds;
use anyhow::Result;
use clap::Args;

use underfoot_sim::stream::ble::SimBleConfig;
use underfoot_sim::stream::ble_pair::stream_pair;
use underfoot_sim::stream::{Faults, Impairments};
use underfoot_sim::{Activity, Take};

#[derive(Args)]
pub struct StreamBleArgs {
    /// Seconds of walking in the simulated take (sync jumps come on top).
    #[arg(long, default_value_t = 10.0, allow_negative_numbers = true, value_parser = seconds)]
    pub seconds: f64,
    /// Pace relative to real time (0: as fast as the driver takes them).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Seed of the subject, the take and the faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub faults: Faults,
    /// Drop the connection after this many samples on each connection.
    #[arg(long)]
    pub drop_after: Option<u64>,
    /// Print one JSON object per side instead of text.
    #[arg(long)]
    pub json: bool,
}

/// `underfoot stream-ble`: a simulated take's insoles through the simulated
/// BLE transport into the driver; what was injected against what was counted.
pub fn stream(args: StreamBleArgs) -> Result<()> {
    // The faults are checked before the take is simulated.
    let impairments = Impairments::new(args.faults, args.seed)?;
    let take = Take::of_seed("ble", Activity::Walk, args.seconds, args.seed)?;
    let config = SimBleConfig {
        speed: args.speed,
        impairments,
        drop_after: args.drop_after,
        serial: format!("SIM{:04}", args.seed % 10_000),
        first_sequence: 0,
    };
    let runs = crate::listen::runtime()?.block_on(stream_pair(&take, &config));
    for run in &runs {
        if args.json {
            println!("{}", serde_json::to_string(run)?);
        } else {
            println!("{run}");
        }
    }
    Ok(())
}
