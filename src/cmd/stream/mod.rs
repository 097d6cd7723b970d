//! `underfoot sim stream mvn|opengo|xbus|ble`: plays a simulated take as a
//! device's live traffic, with optional injected faults.

use std::net::SocketAddr;
use std::sync::atomic::AtomicBool;

use crate::arg_value::seconds;
use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use underfoot_drivers::mvn_stream::Transport;
use underfoot_drivers::opengo::UdpLayout;
use underfoot_sim::stream::{
    EmitterReport, Faults, Impairments, MvnEmitterConfig, MvnExtras, OpenGoEmitterConfig, emit_mvn,
    emit_opengo,
};
use underfoot_sim::{Activity, Take};

mod ble;
mod xbus;

#[derive(Subcommand)]
pub enum Stream {
    /// MVN datagrams (02 and 25 per frame; 12 every second, 13 at the start).
    Mvn(StreamMvnArgs),
    /// OpenGo UDP datagrams, both insoles per datagram.
    Opengo(StreamOpenGoArgs),
    /// An MTi tracker on a pseudo-terminal.
    Xbus(xbus::StreamXbusArgs),
    /// The insoles as BLE notifications through the simulated link, into the driver.
    Ble(ble::StreamBleArgs),
}

/// The take to play and the faults to inject.
#[derive(Args, Clone)]
pub struct TakeArgs {
    /// Activity of the simulated take (walk, run, jump, ...).
    #[arg(long, default_value = "walk")]
    pub activity: String,
    /// Seconds of activity (the sync jumps and quiet standing come on top).
    #[arg(long, default_value_t = 30.0, allow_negative_numbers = true, value_parser = seconds)]
    pub seconds: f64,
    /// Random seed of the subject, the take and the faults.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// 1: real time; 2: twice as fast; 0: as fast as possible.
    #[arg(long, default_value_t = 1.0)]
    pub speed: f64,
    #[command(flatten)]
    pub faults: Faults,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
}

impl TakeArgs {
    pub fn take(&self) -> Result<Take> {
        let activity: Activity = self.activity.parse()?;
        // Before the take is simulated: a bad option costs no simulation.
        anyhow::ensure!(self.speed >= 0.0, "--speed must not be negative");
        Ok(Take::of_seed(
            &self.activity,
            activity,
            self.seconds,
            self.seed,
        )?)
    }

    pub fn impairments(&self) -> Result<Impairments> {
        Ok(Impairments::new(self.faults, self.seed)?)
    }
}

#[derive(Args)]
pub struct StreamMvnArgs {
    /// Where MVN sends (the receiver's address).
    #[arg(long, default_value = "127.0.0.1:9763")]
    pub to: SocketAddr,
    /// Connect over TCP instead of sending datagrams.
    #[arg(long)]
    pub tcp: bool,
    /// Suits, each from its own socket.
    #[arg(long, default_value_t = 1)]
    pub suits: usize,
    /// Characters (avatars) per suit's stream.
    #[arg(long, default_value_t = 1)]
    pub characters: u8,
    /// Optional messages per frame: 21 (linear), 22 (angular), 24 (centre of mass).
    #[arg(long, value_delimiter = ',')]
    pub extras: Vec<u8>,
    /// Add the 40 finger segments to each pose.
    #[arg(long)]
    pub fingers: bool,
    /// Fragment messages above this many payload bytes.
    #[arg(long, default_value_t = 1400)]
    pub max_payload: usize,
    #[command(flatten)]
    pub take: TakeArgs,
}

#[derive(Args)]
pub struct StreamOpenGoArgs {
    /// Where the app sends (the receiver's address).
    #[arg(long, default_value = "127.0.0.1:8888")]
    pub to: SocketAddr,
    /// Insole pairs, each from its own socket.
    #[arg(long, default_value_t = 1)]
    pub pairs: usize,
    /// The channel layout (see `underfoot listen opengo --help`); default all 51.
    #[arg(long)]
    pub layout: Option<String>,
    #[command(flatten)]
    pub take: TakeArgs,
}

pub fn run(what: Stream) -> Result<()> {
    match what {
        Stream::Mvn(a) => mvn(a),
        Stream::Opengo(a) => opengo(a),
        Stream::Xbus(a) => xbus::stream(a),
        Stream::Ble(a) => ble::stream(a),
    }
}

fn print_report(what: &str, r: &EmitterReport, as_json: bool) -> Result<()> {
    if as_json {
        println!("{}", serde_json::to_string(r)?);
    } else {
        println!("{what}: {r}");
        if r.receiver_closed {
            println!("{what}: the receiver closed the connection");
        }
    }
    Ok(())
}

fn mvn(a: StreamMvnArgs) -> Result<()> {
    let take = a.take.take()?;
    let mut cfg = MvnEmitterConfig::new(a.to);
    cfg.transport = if a.tcp {
        Transport::Tcp
    } else {
        Transport::Udp
    };
    cfg.speed = a.take.speed;
    anyhow::ensure!(
        a.suits >= 1 && a.characters >= 1,
        "--suits and --characters must be at least 1"
    );
    cfg.senders = a.suits;
    cfg.characters_per_sender = a.characters;
    cfg.extras = MvnExtras::from_types(&a.extras)?;
    cfg.fingers = a.fingers;
    cfg.max_payload = a.max_payload;
    cfg.impair = a.take.impairments()?;
    if !a.take.json {
        eprintln!(
            "sending {:.1} s of {} at {} Hz to {} ({})",
            take.duration_s(),
            a.take.activity,
            take.suit_rate_hz(),
            a.to,
            cfg.transport
        );
    }
    let report = emit_mvn(&take, &cfg, &AtomicBool::new(false))
        .with_context(|| format!("sending to {}", a.to))?;
    print_report("MVN", &report, a.take.json)
}

fn opengo(a: StreamOpenGoArgs) -> Result<()> {
    let take = a.take.take()?;
    let mut cfg = OpenGoEmitterConfig::new(a.to);
    cfg.speed = a.take.speed;
    anyhow::ensure!(a.pairs >= 1, "--pairs must be at least 1");
    cfg.senders = a.pairs;
    if let Some(spec) = &a.layout {
        cfg.layout = UdpLayout::parse(spec)
            .map_err(anyhow::Error::msg)
            .context("--layout")?;
    }
    cfg.impair = a.take.impairments()?;
    let report = emit_opengo(&take, &cfg, &AtomicBool::new(false))
        .with_context(|| format!("sending to {}", a.to))?;
    print_report("OpenGo", &report, a.take.json)
}
