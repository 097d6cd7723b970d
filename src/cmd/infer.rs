//! `underfoot infer` (alias `contacts`): vGRFs and contacts of a motion from a
//! trained model. The input is an MVNX file at any frame rate (resampled to
//! 100 Hz), a take Parquet file of a dataset, or a dataset folder (every take).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::Args;
use underfoot_dataset::Dataset;
use underfoot_dataset::columns::read_take_columns;
use underfoot_models::infer::{INFERENCE_UNITS, InferenceMeta, write_estimate};
use underfoot_models::model::load_checkpoint;
use underfoot_models::{Backend, ContactParams};
use underfoot_sync::{MotionTrack, resample_motion};

#[derive(Args)]
pub struct InferArgs {
    /// A checkpoint (`NAME.json`/`NAME.bpk`) or a run folder (its best checkpoint).
    pub checkpoint: PathBuf,
    /// MVNX file, take Parquet file, or dataset folder.
    pub input: PathBuf,
    /// OUT.parquet (for a dataset folder: a folder of per-take files).
    #[arg(long)]
    pub out: PathBuf,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

/// Positions (frames x 69) and times at 100 Hz from an MVNX file at any rate.
fn mvnx_positions(path: &Path) -> Result<(Vec<f64>, Vec<f32>)> {
    let file = std::fs::File::open(path).with_context(|| format!("opening {}", path.display()))?;
    let track = MotionTrack::read(std::io::BufReader::new(file), &path.display().to_string())?;
    let motion = resample_motion(&track)?;
    Ok((motion.time_s, motion.positions_m))
}

fn take_positions(path: &Path) -> Result<(Vec<f64>, Vec<f32>)> {
    let c = read_take_columns(path)?;
    Ok((
        (0..c.frames).map(|k| k as f64 / 100.0).collect(),
        c.position,
    ))
}

pub fn run(args: InferArgs) -> Result<()> {
    let backend = args.backend;
    let device = backend.device();
    let (meta, model) = load_checkpoint(&args.checkpoint, &device)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    let mut jobs: Vec<(PathBuf, PathBuf)> = Vec::new();
    if args.input.is_dir() {
        let dataset = Dataset::open(&args.input)?;
        for t in dataset.takes() {
            jobs.push((
                dataset.take_path(t),
                args.out.join(format!("{}_{}.parquet", t.subject, t.take)),
            ));
        }
        std::fs::create_dir_all(&args.out)?;
    } else {
        jobs.push((args.input.clone(), args.out.clone()));
    }
    for (input, out) in jobs {
        let ext = input
            .extension()
            .and_then(|e| e.to_str())
            .unwrap_or("")
            .to_ascii_lowercase();
        let (time, positions) = match ext.as_str() {
            "mvnx" => mvnx_positions(&input)?,
            "parquet" => take_positions(&input)?,
            _ => bail!(
                "{}: expected an .mvnx or .parquet file, or a dataset folder",
                input.display()
            ),
        };
        let frames = time.len();
        let est = model.estimate(&positions, frames, &ContactParams::default(), &device)?;
        let m = InferenceMeta {
            model: meta.kind.name().to_string(),
            checkpoint: args.checkpoint.display().to_string(),
            input: input.display().to_string(),
            input_convention: meta.input.name(),
            frame_rate_hz: 100.0,
            underfoot_version: env!("CARGO_PKG_VERSION"),
            units: INFERENCE_UNITS.to_vec(),
        };
        write_estimate(&out, &time, &est, &m)?;
        let contact = est
            .contact
            .iter()
            .map(|c| c.iter().filter(|b| **b).count())
            .sum::<usize>();
        println!(
            "{}: {frames} frames at 100 Hz, {:.1} % of labels in contact -> {}",
            input.display(),
            100.0 * contact as f64 / (4 * frames.max(1)) as f64,
            out.display()
        );
    }
    Ok(())
}
