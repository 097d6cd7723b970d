//! `underfoot`: the command-line program (inspect files, run the demo, benchmarks).

// The allocator policy (`allocator`, libc's mallopt) is the only unsafe
// code, its block with the reason it is sound.
#![warn(clippy::undocumented_unsafe_blocks)]

mod allocator;
mod arg_value;
mod cmd;
mod device;
mod written;

// The commands by their names, as `crate::train` and the like.
use cmd::{
    bench, build, cleanup, demo, eval, export, export_take, footskate, import_torch, infer,
    inspect, listen, record, recover, session, sim, split, stats, stream, sync, train, validate,
};

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

#[derive(Parser)]
#[command(
    name = "underfoot",
    version,
    about = "Motion capture synchronised with pressure insoles, from device bytes to trained models"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Simulate, build, split, train, evaluate and report, on embedded defaults.
    Demo {
        /// Folder for the demo's files (`demo-out` by default).
        #[arg(long)]
        out: Option<PathBuf>,
        /// A TOML file replacing the embedded defaults (demo/demo.toml).
        #[arg(long)]
        config: Option<PathBuf>,
    },
    /// Summarise any supported file (MVNX, OpenGo text, subjects.csv, sync.csv).
    Inspect {
        file: PathBuf,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// The file's format where it cannot be told from its contents
        /// (`xbus`: a raw capture of a tracker's serial bytes).
        #[arg(long)]
        format: Option<inspect::Format>,
        /// Every message of a raw capture, one per line (hex, or JSON with `--json`).
        #[arg(long)]
        messages: bool,
    },
    /// Print what a live device sends (MVN, OpenGo, Xbus, BLE), then its counters.
    Listen {
        #[command(subcommand)]
        device: listen::Listen,
    },
    /// Record one take from the devices of a session config (MCAP raw log, manifest).
    Record(record::RecordArgs),
    /// Run a capture day: name, start and stop takes; the sync jumps are confirmed live.
    Session(session::SessionArgs),
    /// Finalise takes a crash or a kill left open (keeps every whole chunk).
    Recover(recover::RecoverArgs),
    /// Write a recorded take as MVNX + OpenGo text + subjects.csv (the raw layout `build` reads).
    ExportTake(export_take::ExportTakeArgs),
    /// Simulate a capture session (suit MVNX, insole text exports, truth).
    Sim(sim::SimArgs),
    /// Align a take: the suit's MVNX and the insoles' text export.
    Sync(sync::SyncArgs),
    /// Build a dataset (Parquet) from the UnderPressure raw layout.
    Build(build::BuildArgs),
    /// Split subject-wise (test subjects, validation windows) into splits.json.
    Split(split::SplitArgs),
    /// Export a split as fixed-length windows (sharded Parquet, dataset card).
    Export(export::ExportArgs),
    /// Minutes per activity and subject, contact ratios, vGRF distribution.
    Stats(stats::StatsArgs),
    /// Check a built dataset: schema, metadata, units, ranges, NaNs, split leaks.
    Validate(validate::ValidateArgs),
    /// Train a model (vgrf, contacts, linear-feet, linear, mlp, thresholds) on a dataset.
    Train(train::TrainArgs),
    /// Evaluate trained models on a split: report.json, report.md, plots.
    Eval(eval::EvalArgs),
    /// vGRFs and contacts of an MVNX file, a take or a dataset from a trained model.
    #[command(alias = "contacts")]
    Infer(infer::InferArgs),
    /// Clean the footskate of a motion with Ψ in the loop (MVNX or take Parquet in, MVNX 4 or Parquet out).
    Cleanup(cleanup::CleanupArgs),
    /// The footskate of a motion: mean horizontal speed of its contact points in contact (m/s).
    Footskate(footskate::FootskateArgs),
    /// Convert the published PyTorch checkpoint of Ψ into an underfoot checkpoint.
    ImportTorch(import_torch::ImportTorchArgs),
    /// Measure throughputs.
    Bench {
        #[command(subcommand)]
        what: bench::Bench,
    },
}

fn main() -> ExitCode {
    allocator::keep_freed_memory();
    let cli = Cli::parse();
    // A recorder whose output pipe closes keeps recording: its writes fail
    // and it finishes the take; every other command ends as `cat` does.
    if !matches!(cli.command, Command::Record(_) | Command::Session(_)) {
        end_quietly_on_a_closed_pipe();
    }
    let result = match cli.command {
        Command::Demo { out, config } => demo::run(out, config),
        Command::Inspect {
            file,
            json,
            format,
            messages,
        } => inspect::run(&file, json, format, messages),
        Command::Listen { device } => listen::run(device),
        Command::Record(args) => record::run(args),
        Command::Session(args) => session::run(args),
        Command::Recover(args) => recover::run(args),
        Command::ExportTake(args) => export_take::run(args),
        Command::Sim(args) => sim::run(args),
        Command::Sync(args) => sync::run(args),
        Command::Build(args) => build::run(args),
        Command::Validate(args) => validate::run(args),
        Command::Stats(args) => stats::run(args),
        Command::Split(args) => split::run(args),
        Command::Export(args) => export::run(args),
        Command::Train(args) => train::run(args),
        Command::Eval(args) => eval::run(args),
        Command::Infer(args) => infer::run(args),
        Command::ImportTorch(args) => import_torch::run(args),
        Command::Cleanup(args) => cleanup::run(args),
        Command::Footskate(args) => footskate::run(args),
        Command::Bench { what } => bench::run(what),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {}", one_line(&e));
            ExitCode::FAILURE
        }
    }
}

/// Rust ignores SIGPIPE, so that `underfoot inspect F | head` would panic
/// in `println!` once `head` has gone; the default action ends the program
/// as it ends `cat`.
fn end_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    // SAFETY: called in `main` before any thread exists, and it
    // installs no handler (the default disposition). Sockets are unaffected:
    // std and tokio send with MSG_NOSIGNAL, so a closed peer is still an
    // EPIPE error; the program writes to no other pipe but its output.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// The error and its causes on one line. Our errors' messages already name
/// their cause, so a cause whose text is in the line so far is left out
/// rather than said twice.
fn one_line(e: &anyhow::Error) -> String {
    let mut line = String::new();
    for cause in e.chain() {
        let text = cause.to_string();
        if line.contains(&text) {
            continue;
        }
        if !line.is_empty() {
            line.push_str(": ");
        }
        line.push_str(&text);
    }
    line
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_error_chain_prints_each_cause_once() {
        let io = std::io::Error::new(std::io::ErrorKind::NotFound, "no such file");
        let e = anyhow::Error::new(underfoot_acquisition::AcqError::io(
            std::path::Path::new("/x/session.json"),
            io,
        ))
        .context("take t1 not recorded");
        assert_eq!(
            one_line(&e),
            "take t1 not recorded: /x/session.json: no such file"
        );
    }
}
