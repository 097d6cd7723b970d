//! `underfoot bench`: throughput measurements on generated files.

use std::fs::File;
use std::io::BufWriter;
use std::path::Path;
use std::time::Instant;

use anyhow::Result;
use clap::Subcommand;
use underfoot_drivers::mvnx::MvnxReader;
use underfoot_drivers::opengo::{Decimals, read_opengo, write_opengo};

use crate::standing::{default_skeleton, standing_export, write_standing_mvnx};

#[derive(Subcommand)]
pub enum Bench {
    /// Parse throughput of MVNX and OpenGo text (single thread).
    Formats {
        /// Size of the generated MVNX file, MB.
        #[arg(long, default_value_t = 100)]
        mvnx_mb: u64,
        /// Size of the generated text export, MB.
        #[arg(long, default_value_t = 20)]
        text_mb: u64,
        /// Timed repetitions; the best is reported.
        #[arg(long, default_value_t = 3)]
        runs: usize,
    },
}

pub fn run(what: Bench) -> Result<()> {
    match what {
        Bench::Formats {
            mvnx_mb,
            text_mb,
            runs,
        } => formats(mvnx_mb, text_mb, runs.max(1)),
    }
}

const MB: f64 = 1e6;

fn formats(mvnx_mb: u64, text_mb: u64, runs: usize) -> Result<()> {
    let dir = tempfile::tempdir()?;
    let mvnx = dir.path().join("bench.mvnx");
    let frames = write_mvnx(&mvnx, mvnx_mb * 1_000_000)?;
    let size = std::fs::metadata(&mvnx)?.len() as f64;
    let (best, count) = best_of(runs, || {
        let mut n = 0usize;
        for f in MvnxReader::open(&mvnx)? {
            f?;
            n += 1;
        }
        Ok(n)
    })?;
    anyhow::ensure!(count == frames, "read {count} of {frames} frames");
    println!(
        "MVNX  {:7.1} MB, {frames} frames (all elements): best of {runs} {:.3} s = {:6.1} MB/s, {:.0} frames/s",
        size / MB,
        best,
        size / MB / best,
        frames as f64 / best
    );

    let txt = dir.path().join("bench.txt");
    // Row size is about constant: measure 1000 rows, then write enough.
    write_opengo(&txt, &standing_export(1000, 6, 97), Decimals::Moticon)?;
    let per_row = std::fs::metadata(&txt)?.len() as f64 / 1000.0;
    let rows = ((text_mb as f64 * MB / per_row) as usize).max(1);
    write_opengo(&txt, &standing_export(rows, 6, 97), Decimals::Moticon)?;
    let size = std::fs::metadata(&txt)?.len() as f64;
    let (best, count) = best_of(runs, || Ok(read_opengo(&txt)?.rows()))?;
    anyhow::ensure!(count == rows, "read {count} of {rows} rows");
    println!(
        "text  {:7.1} MB, {rows} rows: best of {runs} {:.3} s = {:6.1} MB/s, {:.0} rows/s",
        size / MB,
        best,
        size / MB / best,
        rows as f64 / best
    );
    if let Some(peak) = peak_rss_mb() {
        println!(
            "peak resident memory of this process: {peak:.0} MB (the MVNX reader holds one frame at a time)"
        );
    }
    Ok(())
}

fn write_mvnx(path: &Path, bytes: u64) -> Result<usize> {
    let skeleton = default_skeleton();
    // Frame size is about constant: measure one, then write enough.
    let one = write_standing_mvnx(Vec::new(), &skeleton, 1)?.len()
        - write_standing_mvnx(Vec::new(), &skeleton, 0)?.len();
    let frames = (bytes as usize / one.max(1)).max(1);
    write_standing_mvnx(BufWriter::new(File::create(path)?), &skeleton, frames)?;
    Ok(frames)
}

fn best_of(runs: usize, mut f: impl FnMut() -> Result<usize>) -> Result<(f64, usize)> {
    let mut best = f64::INFINITY;
    let mut out = 0;
    for _ in 0..runs {
        let t = Instant::now();
        out = f()?;
        best = best.min(t.elapsed().as_secs_f64());
    }
    Ok((best, out))
}

fn peak_rss_mb() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}
