//! `underfoot recover`: finalises the takes a crash or a kill left open.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use underfoot_acquisition::recover::{RecoverLines, recover_session};

#[derive(Args)]
pub struct RecoverArgs {
    /// The session folder (with session.json).
    pub session: PathBuf,
    /// Only this take (by default every take still marked `recording`).
    #[arg(long)]
    pub take: Option<String>,
    #[arg(long)]
    pub json: bool,
}

pub fn run(args: RecoverArgs) -> Result<()> {
    let done = recover_session(&args.session, args.take.as_deref())?;
    if args.json {
        println!("{}", serde_json::to_string(&done)?);
        return Ok(());
    }
    print!(
        "{}",
        RecoverLines {
            session: &args.session,
            report: &done
        }
    );
    Ok(())
}
