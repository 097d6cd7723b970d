//! `underfoot recover`: finalises the takes a crash or a kill left open.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;
use underfoot_acquisition::recover::recover_session;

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
    if done.recovered.is_empty() && done.skipped.is_empty() {
        println!("{}: no interrupted take", args.session.display());
    }
    for s in &done.skipped {
        println!("take {}: {}", s.take, s.message);
    }
    for t in &done.recovered {
        let s = &t.recovery.scan;
        let original = match &t.recovery.original {
            Some(o) => format!("; the original is {}", o.display()),
            None => String::new(),
        };
        println!(
            "take {}: kept {} messages in {} chunks ({} of {} bytes readable){original}",
            t.take, s.messages, s.chunks, s.readable_bytes, s.file_bytes,
        );
        for r in &t.resolved {
            println!("  {r}");
        }
        for (topic, n) in &t.recovery.per_topic {
            println!("  {topic}: {n}");
        }
    }
    Ok(())
}
