//! `underfoot session`: a capture day, takes named, started and stopped from
//! the terminal view or from standard input's commands.

use std::io::{BufRead, IsTerminal, Write};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::Result;
use clap::Args;
use underfoot_acquisition::operator::{Command, StopMode, TakeRun, run_session};
use underfoot_acquisition::take_summary::TakeSummary;
use underfoot_acquisition::view::ViewMode;

use crate::cmd::record::{console, open};

#[derive(Args)]
pub struct SessionArgs {
    /// The session config (TOML).
    #[arg(long)]
    pub config: PathBuf,
    /// Log lines and commands on standard input (`start NAME`, `stop`,
    /// `quit`) instead of the terminal view; the default off a terminal.
    #[arg(long)]
    pub plain: bool,
}

/// Standard input's lines as commands, on their own thread.
fn stdin_commands() -> std::sync::mpsc::Receiver<Command> {
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        for line in std::io::stdin().lock().lines() {
            let Ok(line) = line else { break };
            match Command::parse(&line) {
                Ok(Some(c)) => {
                    if tx.send(c).is_err() {
                        return;
                    }
                }
                Ok(None) => {}
                Err(usage) => eprintln!("{usage}"),
            }
        }
        // Dropping the sender tells the session that input has ended.
    });
    rx
}

pub fn run(args: SessionArgs) -> Result<()> {
    let rec = open(&args.config)?;
    let plain =
        args.plain || ViewMode::detect() == ViewMode::Log || !std::io::stdin().is_terminal();
    let rt = crate::listen::runtime()?;
    // The config check holds jump_wait_s to 0-3600 s.
    let wait = Duration::from_secs_f64(rec.config.operator.jump_wait_s);
    let mode = StopMode::AfterEndJump {
        wait,
        prompt: rec.config.operator.prompt_jumps,
    };
    let dir = rec.dir.clone();
    let mut view = console(plain, plain.then(stdin_commands))?;
    let mut print = |run: &TakeRun| -> std::io::Result<()> {
        // The log form's standard output carries one JSON summary per take.
        if plain && let Ok((outcome, reason)) = &run.result {
            let summary = TakeSummary {
                outcome,
                reason: *reason,
                session: &dir,
            };
            let line = summary.json().to_string();
            let mut out = std::io::stdout().lock();
            writeln!(out, "{line}")?;
            out.flush()?;
        }
        Ok(())
    };
    let ended = run_session(&rt, rec, mode, view.as_mut(), &mut print);
    drop(view);
    ended?;
    Ok(())
}
