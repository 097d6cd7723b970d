//! `underfoot listen ble`: a live BLE insole of the underfoot profile
//! (docs/ble-profile.md) through btleplug.

use std::time::Duration;

use anyhow::{Context, Result};
use clap::Args;

use crate::listen::{print_counters, receive_until};
use underfoot_drivers::ble::profile::SERVICE_UUID;
use underfoot_drivers::ble::{
    BleConfig, BleInsoleDriver, BleSample, BtleplugTransport, ScanFilter, Uuid,
};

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
        let next = async || driver.next().await;
        let result = receive_until(args.count, next, |s| {
            print_sample(&s?, args.json)?;
            Ok(true)
        })
        .await;
        print_counters(
            &driver.counters(),
            &[("reconnects", driver.reconnects())],
            args.json,
        );
        result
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
