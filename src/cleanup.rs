//! `underfoot cleanup` (footskate cleanup with Ψ in the loop) and
//! `underfoot footskate` (the footskate measure). Inputs are MVNX files at any
//! frame rate (resampled to 100 Hz: slerp, then forward kinematics on the
//! file's skeleton) or Parquet files with the dataset's `position` and
//! `orientation` columns (a dataset take, or a cleanup's output).

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use glam::Quat;
use underfoot_drivers::body::SEGMENT_COUNT;
use underfoot_drivers::mvnx::{
    Element, FrameType, MvnxFile, MvnxFrame, MvnxHeader, full_body_header, read_mvnx, write_mvnx,
};
use underfoot_models::Backend;
use underfoot_models::cleanup::{CleanupConfig, Motion, cleanup, psi_network};
use underfoot_models::footskate::{FootHeights, LOCATIONS, contact_points, footskate};
use underfoot_models::infer::{read_motion, write_motion_estimate};
use underfoot_models::model::{Estimate, load_checkpoint};
use underfoot_sync::MotionTrack;
use underfoot_sync::resample::motion_at;

/// Where the contacts come from.
#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum ContactsFrom {
    /// Γ of Ψ's vGRFs (the checkpoint's).
    Psi,
    /// The input's own `contact_*` labels (a dataset take).
    Dataset,
}

#[derive(Args)]
pub struct CleanupArgs {
    /// Ψ: a vgrf checkpoint (`NAME.json`/`NAME.bpk`) or its run folder.
    pub checkpoint: PathBuf,
    /// MVNX file (any rate) or take Parquet file.
    pub input: PathBuf,
    /// OUT.mvnx (MVNX 4, 100 Hz, the same segments) or OUT.parquet.
    #[arg(long)]
    pub out: PathBuf,
    /// Adam iterations N (published: 100).
    #[arg(long)]
    pub iterations: Option<usize>,
    /// Adam's learning rate (published: 1e-2).
    #[arg(long)]
    pub learning_rate: Option<f64>,
    /// ω_q, quaternion norms (published: 1e-3).
    #[arg(long)]
    pub quaternion_weight: Option<f64>,
    /// ω_t, pelvis velocity deviation (published: 1e2).
    #[arg(long)]
    pub trajectory_weight: Option<f64>,
    /// ω_c, contact points to their targets (published: 1e-5).
    #[arg(long)]
    pub contact_weight: Option<f64>,
    /// ω_v, MSLE of Ψ's vGRFs to the input's (published: 5e-5).
    #[arg(long)]
    pub vgrf_weight: Option<f64>,
    /// The IK-only variant: ω_v = 0.
    #[arg(long)]
    pub no_vgrf_loss: bool,
    /// Frames of each contact range's smoothed edges (published: 5).
    #[arg(long)]
    pub margin: Option<usize>,
    /// Skip the published final smoothing pass.
    #[arg(long)]
    pub no_smoothing: bool,
    #[arg(long, value_enum, default_value = "psi")]
    pub contacts_from: ContactsFrom,
    /// Contact-point heights from the published regression even where the
    /// MVNX identity pose gives them.
    #[arg(long)]
    pub regress_foot_heights: bool,
    /// Print the report as one JSON object.
    #[arg(long)]
    pub json: bool,
    /// Exit 0 even when the output has more footskate than the input (it is
    /// written either way; without this the command fails after writing it).
    #[arg(long)]
    pub allow_worse: bool,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

#[derive(Args)]
pub struct FootskateArgs {
    /// MVNX file (any rate) or Parquet file with `position` and `orientation`.
    pub input: PathBuf,
    /// Ψ for the contacts (Γ of its vGRFs).
    #[arg(long, conflicts_with = "contacts_from")]
    pub checkpoint: Option<PathBuf>,
    /// `dataset`: the input's own contact labels.
    #[arg(long, value_enum)]
    pub contacts_from: Option<ContactsFrom>,
    #[arg(long)]
    pub regress_foot_heights: bool,
    #[arg(long)]
    pub json: bool,
    #[arg(long, value_enum, default_value_t = Backend::Flex)]
    pub backend: Backend,
}

/// A motion at 100 Hz with what came with it.
struct Input {
    motion: Motion,
    /// Segment positions as the file holds them (resampled), frames x 69.
    positions: Vec<f32>,
    heights: FootHeights,
    labels: Option<Vec<[bool; 4]>>,
    mvnx: Option<MvnxHeader>,
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

fn read_input(path: &Path, regress: bool) -> Result<Input> {
    match extension(path).as_str() {
        "mvnx" => read_mvnx_input(path, regress),
        "parquet" => {
            let c = read_motion(path)?;
            if c.frames == 0 {
                bail!("{}: no frames", path.display());
            }
            let motion = Motion::from_poses(&c.positions, &c.orientations, c.frames)
                .with_context(|| path.display().to_string())?;
            Ok(Input {
                heights: FootHeights::regressed_from_positions(&c.positions),
                positions: c.positions,
                motion,
                labels: c.contacts,
                mvnx: None,
            })
        }
        _ => bail!("{}: expected an .mvnx or .parquet file", path.display()),
    }
}

fn read_mvnx_input(path: &Path, regress: bool) -> Result<Input> {
    let file = read_mvnx(path).with_context(|| format!("reading {}", path.display()))?;
    let name = path.display().to_string();
    let track = MotionTrack::from_mvnx(&name, &file.header, &file.calibration, &file.frames)?;
    if track.is_empty() {
        bail!("{name}: no frames");
    }
    let skeleton = match &track.skeleton {
        Some(s) => s.clone(),
        None => file
            .skeleton()
            .with_context(|| format!("{name}: the skeleton"))?,
    };
    let n = ((track.end_s() - track.time_s(0)) * 100.0).floor() as usize + 1;
    let (mut orientations, mut pelvis, mut positions) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..n {
        let (q, p, _, _) = motion_at(&track, k as f64 / 100.0 * track.rate_hz);
        orientations.extend(q.iter().flat_map(|q| [q.w, q.x, q.y, q.z]));
        pelvis.extend(p[0].to_array());
        positions.extend(p.iter().flat_map(|v| v.to_array()));
    }
    let identity = file
        .calibration
        .iter()
        .any(|f| f.frame_type == FrameType::Identity);
    let heights = match (regress, identity) {
        (false, true) => FootHeights::from_rest_pose(&skeleton)
            .unwrap_or_else(|| FootHeights::regressed_from_skeleton(&skeleton)),
        _ => FootHeights::regressed_from_skeleton(&skeleton),
    };
    Ok(Input {
        motion: Motion {
            frames: n,
            orientations,
            pelvis_m: pelvis,
            skeleton,
        },
        positions,
        heights,
        labels: None,
        mvnx: Some(file.header),
    })
}

fn config(args: &CleanupArgs) -> CleanupConfig {
    let d = CleanupConfig::default();
    CleanupConfig {
        iterations: args.iterations.unwrap_or(d.iterations),
        learning_rate: args.learning_rate.unwrap_or(d.learning_rate),
        quaternion_weight: args.quaternion_weight.unwrap_or(d.quaternion_weight),
        trajectory_weight: args.trajectory_weight.unwrap_or(d.trajectory_weight),
        contact_weight: args.contact_weight.unwrap_or(d.contact_weight),
        vgrf_weight: if args.no_vgrf_loss {
            0.0
        } else {
            args.vgrf_weight.unwrap_or(d.vgrf_weight)
        },
        margin: args.margin.unwrap_or(d.margin),
        smoothing: if args.no_smoothing { None } else { d.smoothing },
        contact: d.contact,
    }
}

pub fn run_cleanup(args: CleanupArgs) -> Result<()> {
    let backend = args.backend;
    let device = backend.device().autodiff();
    let (meta, trained) = load_checkpoint(&args.checkpoint, &device)
        .with_context(|| format!("loading {}", args.checkpoint.display()))?;
    let (net, convention) =
        psi_network(trained).with_context(|| args.checkpoint.display().to_string())?;
    let input = read_input(&args.input, args.regress_foot_heights)?;
    let given = match args.contacts_from {
        ContactsFrom::Psi => None,
        ContactsFrom::Dataset => Some(input.labels.as_deref().with_context(|| {
            format!(
                "{}: --contacts-from dataset needs the four contact_* columns",
                args.input.display()
            )
        })?),
    };
    let cfg = config(&args);
    let out = cleanup(
        &net,
        convention,
        &input.motion,
        input.heights,
        given,
        &cfg,
        &device,
    )?;
    let r = &out.report;
    let summary = serde_json::json!({
        "footskate_before_m_s": r.footskate_before_m_s,
        "footskate_after_m_s": r.footskate_after_m_s,
        "worse": r.worse,
        "vgrf_msle": r.vgrf_msle,
        "max_joint_displacement_m": r.max_joint_displacement_m,
        "contact_frames": r.contact_frames,
        "iterations": r.iterations,
        "seconds": r.seconds,
    });
    let provenance = serde_json::json!({
        "input": args.input.display().to_string(),
        "checkpoint": args.checkpoint.display().to_string(),
        "model": meta.kind.name(),
        "input_convention": convention.name(),
        "contacts_from": format!("{:?}", args.contacts_from).to_lowercase(),
        // f32 settings and heights as written, not widened (crate::written).
        "config": crate::written::json(&cfg),
        "report": crate::written::json(r),
        "frame_rate_hz": 100.0,
        "underfoot_version": env!("CARGO_PKG_VERSION"),
    });
    write_output(
        &args.out,
        &input,
        &out.motion,
        &out.contacts,
        &out.vgrf_after,
        &provenance,
    )?;
    let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
    if args.json {
        println!("{summary}");
    } else {
        println!(
            "{}: {} frames, {} in contact; footskate {} -> {} m/s{}; vGRF MSLE {:.2e}; largest joint displacement {:.1} mm; {} iterations in {:.1} s -> {}",
            args.input.display(),
            out.motion.frames,
            r.contact_frames,
            f(r.footskate_before_m_s),
            f(r.footskate_after_m_s),
            if r.worse {
                " (worse: more footskate than the input)"
            } else {
                ""
            },
            r.vgrf_msle,
            1000.0 * r.max_joint_displacement_m,
            r.iterations,
            r.seconds,
            args.out.display()
        );
    }
    // The output stays written (its metadata's report says `worse`) so that
    // it can be looked at; the exit status is what a script sees.
    if r.worse && !args.allow_worse {
        bail!(
            "the cleanup left {} with more footskate than it had ({} -> {} m/s); {} was written anyway; --allow-worse accepts it",
            args.input.display(),
            f(r.footskate_before_m_s),
            f(r.footskate_after_m_s),
            args.out.display()
        );
    }
    Ok(())
}

fn write_output(
    path: &Path,
    input: &Input,
    motion: &Motion,
    contacts: &[[bool; 4]],
    vgrf: &[f32],
    provenance: &serde_json::Value,
) -> Result<()> {
    match extension(path).as_str() {
        "mvnx" => write_mvnx_output(path, input, motion, contacts, provenance),
        "parquet" => {
            let time: Vec<f64> = (0..motion.frames).map(|k| k as f64 / 100.0).collect();
            let estimate = Estimate {
                vgrf: Some(vgrf.to_vec()),
                contact: contacts.to_vec(),
            };
            write_motion_estimate(
                path,
                &time,
                Some((&motion.positions(), &motion.orientations)),
                &estimate,
                provenance.to_string(),
            )?;
            Ok(())
        }
        _ => bail!(
            "{}: the output must end in .mvnx or .parquet",
            path.display()
        ),
    }
}

/// The identity calibration frame of a skeleton, in `columns` order.
fn identity_frame(motion: &Motion, columns: &[usize; SEGMENT_COUNT]) -> MvnxFrame {
    let sk = &motion.skeleton;
    let rest = sk.forward_kinematics(sk.offsets_m[0], &[Quat::IDENTITY; SEGMENT_COUNT]);
    let mut f = MvnxFrame::new(FrameType::Identity, 0.0, -1);
    f.set(
        Element::Orientation,
        placed(columns, |_| vec![1.0, 0.0, 0.0, 0.0]),
    );
    f.set(
        Element::Position,
        placed(columns, |s| rest[s].to_array().to_vec()),
    );
    f
}

/// Per-segment values (in `Segment::ALL` order) laid out in the file's columns.
fn placed(columns: &[usize; SEGMENT_COUNT], value: impl Fn(usize) -> Vec<f32>) -> Vec<f32> {
    let mut by_column: Vec<Vec<f32>> = vec![Vec::new(); SEGMENT_COUNT];
    for (s, &c) in columns.iter().enumerate() {
        by_column[c] = value(s);
    }
    by_column.concat()
}

fn write_mvnx_output(
    path: &Path,
    input: &Input,
    motion: &Motion,
    contacts: &[[bool; 4]],
    provenance: &serde_json::Value,
) -> Result<()> {
    let comment = format!("footskate cleanup by underfoot: {provenance}");
    let mut header = match &input.mvnx {
        Some(h) if h.segments.len() == SEGMENT_COUNT => h.clone(),
        Some(h) => bail!(
            "{}: the cleanup writes the 23-segment body; the input has {} segments",
            path.display(),
            h.segments.len()
        ),
        None => full_body_header(&motion.skeleton, "cleaned", "", &[]),
    };
    header.version = 4;
    header.frame_rate_hz = 100.0;
    header.comment = Some(comment);
    header.foot_contacts = [
        "LeftFoot_Heel",
        "LeftFoot_Toe",
        "RightFoot_Heel",
        "RightFoot_Toe",
    ]
    .map(String::from)
    .to_vec();
    let columns = header.body_columns()?;
    let positions = motion.positions();
    let frames = (0..motion.frames)
        .map(|k| {
            let mut f = MvnxFrame::new(FrameType::Normal, k as f64 * 10.0, k as i64);
            let q = &motion.orientations[k * SEGMENT_COUNT * 4..][..SEGMENT_COUNT * 4];
            let p = &positions[k * SEGMENT_COUNT * 3..][..SEGMENT_COUNT * 3];
            f.set(
                Element::Orientation,
                placed(&columns, |s| q[s * 4..s * 4 + 4].to_vec()),
            );
            f.set(
                Element::Position,
                placed(&columns, |s| p[s * 3..s * 3 + 3].to_vec()),
            );
            f.set(
                Element::FootContacts,
                contacts[k]
                    .iter()
                    .map(|&c| f32::from(u8::from(c)))
                    .collect(),
            );
            f
        })
        .collect();
    let file = MvnxFile {
        calibration: vec![identity_frame(motion, &columns)],
        header,
        frames,
    };
    write_mvnx(path, &file).with_context(|| format!("writing {}", path.display()))
}

pub fn run_footskate(args: FootskateArgs) -> Result<()> {
    let input = read_input(&args.input, args.regress_foot_heights)?;
    let frames = input.motion.frames;
    let contacts = match (&args.checkpoint, args.contacts_from) {
        (Some(ck), _) => {
            let device = args.backend.device();
            let (_, model) = load_checkpoint(ck, &device)
                .with_context(|| format!("loading {}", ck.display()))?;
            model
                .estimate(
                    &input.positions,
                    frames,
                    &underfoot_models::ContactParams::default(),
                    &device,
                )?
                .contact
        }
        (None, Some(ContactsFrom::Dataset)) => input.labels.clone().with_context(|| {
            format!(
                "{}: no contact_* columns to take the contacts from",
                args.input.display()
            )
        })?,
        _ => bail!("give --checkpoint C (contacts from Ψ) or --contacts-from dataset"),
    };
    let points = contact_points(
        &input.positions,
        &input.motion.orientations,
        frames,
        &input.heights,
    );
    let fs = footskate(&points, &contacts, 100.0);
    if args.json {
        let per: serde_json::Map<String, serde_json::Value> = LOCATIONS
            .iter()
            .enumerate()
            .map(|(l, n)| {
                (
                    format!("{n}_m_s"),
                    serde_json::json!(fs.per_location_m_s[l]),
                )
            })
            .collect();
        println!(
            "{}",
            serde_json::json!({
                "footskate_m_s": fs.overall_m_s,
                "per_location": per,
                "steps_in_contact": fs.steps,
                "frames": frames,
                "heights": crate::written::json(&input.heights),
            })
        );
    } else {
        let f = |v: Option<f64>| v.map_or("-".to_string(), |x| format!("{x:.4}"));
        println!(
            "{}: {frames} frames at 100 Hz; footskate {} m/s (mean horizontal speed of the contact points in contact)",
            args.input.display(),
            f(fs.overall_m_s)
        );
        for (l, n) in LOCATIONS.iter().enumerate() {
            println!(
                "  {n:<10} {} m/s over {} steps",
                f(fs.per_location_m_s[l]),
                fs.steps[l]
            );
        }
    }
    Ok(())
}
