//! `underfoot listen mvn|opengo|xbus|ble`: prints what a live device sends,
//! then the stream's counters.

use std::net::{Ipv4Addr, SocketAddr};

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use underfoot_drivers::counters::CountersWith;
use underfoot_drivers::mvn_stream::{MessageType, MvnReceiver, Transport};
use underfoot_drivers::opengo::{OpenGoReceiver, UdpLayout};
use underfoot_drivers::{Counters, HostClock};

use crate::device::{ble, xbus};

#[derive(Subcommand)]
pub enum Listen {
    /// Xsens MVN network stream (UDP by default, `--tcp`).
    Mvn(NetArgs),
    /// Moticon OpenGo UDP output.
    Opengo(OpenGoArgs),
    /// An Xsens MTi/MTw tracker on a serial port (configured first).
    Xbus(xbus::ListenXbusArgs),
    /// A BLE insole of underfoot's profile, through BlueZ.
    Ble(ble::ListenBleArgs),
}

#[derive(Args)]
pub struct NetArgs {
    /// Local port (MVN's default 9763).
    #[arg(long, default_value_t = 9763)]
    pub port: u16,
    /// Accept MVN's TCP stream instead of datagrams.
    #[arg(long)]
    pub tcp: bool,
    /// Stop after this many pose samples (Ctrl-C otherwise).
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per line per pose sample; counters to standard error.
    #[arg(long)]
    pub json: bool,
}

#[derive(Args)]
pub struct OpenGoArgs {
    /// Local port (the app's default 8888).
    #[arg(long, default_value_t = 8888)]
    pub port: u16,
    /// Stop after this many samples (Ctrl-C otherwise).
    #[arg(long)]
    pub count: Option<u64>,
    /// One JSON object per line per sample; counters to standard error.
    #[arg(long)]
    pub json: bool,
    /// The channel layout of the app's filter: names separated by commas
    /// (time, left.pressure.1..16, left.acceleration.x|y|z, left.angular.x|y|z,
    /// left.cop.x|y, left.force, the same for right, skip). Default: all 51.
    #[arg(long)]
    pub layout: Option<String>,
    /// The insoles' sample rate, Hz: losses are counted on this time grid.
    #[arg(long, default_value_t = 100.0)]
    pub rate_hz: f64,
}

pub fn run(what: Listen) -> Result<()> {
    match what {
        Listen::Mvn(a) => runtime()?.block_on(mvn(a)),
        Listen::Opengo(a) => runtime()?.block_on(opengo(a)),
        Listen::Xbus(a) => xbus::listen(a),
        Listen::Ble(a) => ble::listen(a),
    }
}

/// The async runtime of the live commands (two workers: receivers and the
/// BLE stack's own tasks).
pub fn runtime() -> Result<tokio::runtime::Runtime> {
    tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")
}

/// Every listener ends with its counters on standard error (one JSON object
/// `{"counters": {...}}` with `--json`), so that standard output holds
/// only samples.
pub fn print_counters(c: &Counters, extra: &[(&str, u64)], as_json: bool) {
    let counters = CountersWith { counters: c, extra };
    if as_json {
        eprintln!("{}", serde_json::json!({ "counters": counters }));
    } else {
        eprintln!("{counters}");
    }
}

/// The listeners' loop: takes what `next` receives until it ends (`None`),
/// `count` items have counted or Ctrl-C is pressed; `each` prints an item
/// and says whether it counts towards `count`.
pub async fn receive_until<T>(
    count: Option<u64>,
    mut next: impl AsyncFnMut() -> Option<T>,
    mut each: impl FnMut(T) -> Result<bool>,
) -> Result<()> {
    let ctrl_c = tokio::signal::ctrl_c();
    tokio::pin!(ctrl_c);
    let mut counted = 0u64;
    while count.is_none_or(|c| counted < c) {
        let item = tokio::select! {
            item = next() => item,
            _ = &mut ctrl_c => None,
        };
        let Some(item) = item else { break };
        counted += u64::from(each(item)?);
    }
    Ok(())
}

async fn mvn(a: NetArgs) -> Result<()> {
    let addr = SocketAddr::from((Ipv4Addr::UNSPECIFIED, a.port));
    let transport = if a.tcp {
        Transport::Tcp
    } else {
        Transport::Udp
    };
    let mut rx = MvnReceiver::bind(addr, transport, HostClock::new())
        .await
        .with_context(|| format!("binding {transport} port {}", a.port))?;
    eprintln!("listening for MVN on {} ({transport})", rx.local_addr());
    let next = async || Some(rx.next().await);
    receive_until(a.count, next, |p| {
        let p = p.context("receiving MVN datagrams")?;
        if a.json {
            if let Some(pose) = p.pose_record() {
                println!("{}", serde_json::to_string(&pose)?);
            }
        } else {
            println!("{:10.3} s  {}", p.stamp.host_time_s, p.sample);
        }
        // --count counts poses: the metadata and time codes between them do not.
        Ok(p.sample.header.message_type == MessageType::PoseQuaternion)
    })
    .await?;
    print_counters(&rx.counters(), &[], a.json);
    Ok(())
}

async fn opengo(a: OpenGoArgs) -> Result<()> {
    let layout = match &a.layout {
        Some(spec) => UdpLayout::parse(spec)
            .map_err(anyhow::Error::msg)
            .context("--layout")?,
        None => UdpLayout::all_channels(),
    };
    let addr = SocketAddr::from((Ipv4Addr::UNSPECIFIED, a.port));
    let mut rx = OpenGoReceiver::bind(addr, layout, a.rate_hz, HostClock::new())
        .await
        .with_context(|| format!("binding UDP port {}", a.port))?;
    eprintln!("listening for OpenGo on {}", rx.local_addr()?);
    let next = async || Some(rx.next().await);
    receive_until(a.count, next, |s| {
        let s = s.context("receiving OpenGo datagrams")?;
        if a.json {
            println!("{}", serde_json::to_string(&s)?);
        } else {
            println!("{s}");
        }
        Ok(true)
    })
    .await?;
    print_counters(&rx.counters(), &[], a.json);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// What `each` saw of `items` under `count`, even items counting.
    fn received(count: Option<u64>, items: Vec<u32>, fail_at: u32) -> (Vec<u32>, Result<()>) {
        let rt = tokio::runtime::Builder::new_current_thread()
            .enable_all()
            .build()
            .unwrap();
        let mut items = items.into_iter();
        let mut seen = Vec::new();
        let next = async || items.next();
        let r = rt.block_on(receive_until(count, next, |x| {
            seen.push(x);
            anyhow::ensure!(x != fail_at, "item {x}");
            Ok(x % 2 == 0)
        }));
        (seen, r)
    }

    #[test]
    fn the_loop_ends_at_count_counted_items_at_the_end_or_at_an_error() {
        // Odd items do not count: the fourth even one is 8.
        let (seen, r) = received(Some(4), (1..=20).collect(), 0);
        assert_eq!(seen, [1, 2, 3, 4, 5, 6, 7, 8]);
        assert!(r.is_ok());
        let (seen, r) = received(None, vec![1, 2, 3], 0);
        assert_eq!(seen, [1, 2, 3]);
        assert!(r.is_ok());
        let (seen, _) = received(Some(0), vec![1], 0);
        assert!(seen.is_empty());
        let (seen, r) = received(None, (1..=20).collect(), 3);
        assert_eq!(seen, [1, 2, 3]);
        assert_eq!(r.unwrap_err().to_string(), "item 3");
    }
}
