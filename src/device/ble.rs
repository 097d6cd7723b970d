//! `underfoot listen-ble` and `underfoot stream-ble`: BLE insoles of the
//! underfoot profile (docs/ble-profile.md), live through btleplug or played
//! from a simulated take through the same driver.

use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;

use crate::listen::{counters_text, print_counters};
use underfoot_drivers::ble::profile::SERVICE_UUID;
use underfoot_drivers::ble::{
    BleConfig, BleInsoleDriver, BleSample, BtleplugTransport, ScanFilter, Uuid,
};
use underfoot_sim::session::session_subjects;
use underfoot_sim::stream::ble::SimBleConfig;
use underfoot_sim::stream::ble_pair::{BleSideRun, stream_pair};
use underfoot_sim::{Activity, Take, TakeConfig};

#[derive(Args)]
pub struct ListenBleArgs {
    /// Advertised name (or its prefix) to connect to, e.g. `underfoot-insole-L`.
    #[arg(long)]
    pub name: Option<String>,
    /// Advertised service UUID to look for (default: the underfoot insole
    /// profile's; `any`: no service filter).
    #[arg(long)]
    pub service: Option<String>,
    /// Stop after this many samples.
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per sample, then one with the counters.
    #[arg(long)]
    pub json: bool,
    /// Longest scan per connection attempt, seconds.
    #[arg(
        long,
        default_value_t = 5.0,
        allow_negative_numbers = true,
        value_parser = crate::arg_value::seconds
    )]
    pub scan_seconds: f64,
}

#[derive(Args)]
pub struct StreamBleArgs {
    /// Seconds of walking in the simulated take (sync jumps come on top).
    #[arg(
        long,
        default_value_t = 10.0,
        allow_negative_numbers = true,
        value_parser = crate::arg_value::seconds
    )]
    pub seconds: f64,
    /// Pace relative to real time (0: as fast as the driver takes them).
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    /// Seed of the subject, the take and the faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    #[command(flatten)]
    pub faults: crate::stream::Faults,
    /// Drop the connection after this many samples on each connection.
    #[arg(long)]
    pub drop_after: Option<u64>,
    /// Print one JSON object per side instead of text.
    #[arg(long)]
    pub json: bool,
}

fn parse_service(s: Option<&str>) -> Result<Option<Uuid>> {
    match s {
        None => Ok(Some(Uuid::from_u128(SERVICE_UUID))),
        Some("any") => Ok(None),
        Some(s) => Uuid::parse_str(s)
            .map(Some)
            .with_context(|| format!("--service {s:?} is not a UUID")),
    }
}

/// `underfoot listen-ble`: samples of one live insole until `--count` or
/// until the link is lost for good.
pub fn listen(args: ListenBleArgs) -> Result<()> {
    let filter = ScanFilter {
        name: args.name.clone(),
        service: parse_service(args.service.as_deref())?,
    };
    let scan = Duration::try_from_secs_f64(args.scan_seconds)
        .with_context(|| format!("--scan-seconds {} is not a duration", args.scan_seconds))?;
    crate::listen::runtime()?.block_on(async move {
        let transport = BtleplugTransport::new()
            .await
            .context("opening Bluetooth (BlueZ over the D-Bus system bus on Linux)")?;
        let config = BleConfig {
            filter,
            scan_timeout: scan,
            ..BleConfig::default()
        };
        let mut driver = BleInsoleDriver::new(transport, config);
        let mut n = 0u64;
        let ctrl_c = tokio::signal::ctrl_c();
        tokio::pin!(ctrl_c);
        let result = loop {
            if args.count.is_some_and(|c| n >= c) {
                break Ok(());
            }
            let next = tokio::select! {
                r = driver.next() => r,
                _ = &mut ctrl_c => None,
            };
            match next {
                None => break Ok(()),
                Some(Err(e)) => break Err(e),
                Some(Ok(s)) => {
                    n += 1;
                    print_sample(&s, args.json)?;
                }
            }
        };
        print_counters(
            &driver.counters(),
            &[("reconnects", driver.reconnects())],
            args.json,
        );
        Ok(result?)
    })
}

fn print_sample(s: &BleSample, as_json: bool) -> Result<()> {
    if as_json {
        println!("{}", serde_json::to_string(s)?);
    } else {
        let x = &s.stamped.sample;
        println!(
            "{:10.4} s  {:5}  #{:<10}  F {:6.0} N  COP ({:+.3}, {:+.3})",
            x.device_time_s,
            x.side.name(),
            s.sequence,
            x.total_force_n,
            x.cop.x,
            x.cop.y
        );
    }
    Ok(())
}

/// `underfoot stream-ble`: a simulated take's insoles through the simulated
/// BLE transport into the driver; what was injected against what was counted.
pub fn stream(args: StreamBleArgs) -> Result<()> {
    anyhow::ensure!(
        args.seconds.is_finite() && args.seconds > 0.0,
        "--seconds must be positive"
    );
    let impairments = args.faults.impairments(args.seed)?;
    let subject = session_subjects(1, args.seed)
        .into_iter()
        .next()
        .context("no simulated subject")?;
    let take = Take::new(
        &subject,
        "ble",
        &TakeConfig::new(Activity::Walk, args.seconds),
        args.seed,
    );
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
            print_side_text(run);
        }
    }
    Ok(())
}

fn print_side_text(run: &BleSideRun) {
    let i = run.report.injected;
    println!(
        "{}: {} samples, {} delivered\n  injected: sent {}, dropped {}, reordered {}, duplicated {}, garbage {}, connection drops {}\n  counted:  {}\n  {}",
        run.side.name(),
        run.samples,
        run.delivered,
        i.sent,
        i.dropped,
        i.reordered,
        i.duplicated,
        i.garbage,
        run.report.drops,
        counters_text(&run.counters, &[("reconnects", run.reconnects)]),
        if run.counters_match() {
            "counters match the injected faults"
        } else {
            "counters DIFFER from the injected faults"
        }
    );
    if let Some(e) = run.abnormal_end() {
        println!("  ended: {e}");
    }
}
