//! `underfoot export-take`: a recorded take as the raw layout `build` reads.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use underfoot_acquisition::export::ExportOptions;

#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Layout {
    /// `subjects.csv` and `<subject>/{xsens.mvnx,moticon.txt}/<take>`, as `build` reads.
    Underpressure,
}

#[derive(Args)]
pub struct ExportTakeArgs {
    /// The session folder (with session.json).
    pub session: PathBuf,
    /// The take's name.
    pub take: String,
    #[arg(long, value_enum, default_value = "underpressure")]
    pub layout: Layout,
    /// The raw folder to write into (subjects.csv is merged).
    #[arg(long)]
    pub out: PathBuf,
    /// The suit device (by name) when the session has several.
    #[arg(long)]
    pub suit: Option<String>,
    /// The insole devices: one OpenGo device, or two BLE devices (left and right).
    #[arg(long, value_delimiter = ',')]
    pub insoles: Vec<String>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: ExportTakeArgs) -> Result<()> {
    let Layout::Underpressure = args.layout;
    let opts = ExportOptions {
        suit: args.suit,
        insoles: args.insoles,
        ..ExportOptions::default()
    };
    let s =
        underfoot_acquisition::export::export_take(&args.session, &args.take, &args.out, &opts)?;
    if args.json {
        println!("{}", serde_json::to_string(&s)?);
        return Ok(());
    }
    print!("{s}");
    Ok(())
}
