//! The cleanup's files: a motion read from an MVNX file at any frame rate
//! (resampled to 100 Hz by `underfoot_sync::motion`: slerp, then forward
//! kinematics on the file's skeleton) or from a Parquet file with the
//! dataset's `position` and `orientation` columns (a dataset take, or a
//! cleanup's output); the cleaned motion written back as MVNX 4 (in the
//! input's layout, through `drivers::mvnx`) or as Parquet.

use std::path::Path;

use underfoot_drivers::mvnx::{
    BodyMotion, FrameType, MvnxHeader, body_motion_file, full_body_header, read_mvnx, write_mvnx,
};
use underfoot_sync::{MotionTrack, resample_motion};

use super::{Cleaned, Motion, RATE_HZ};
use crate::error::{ModelError, io_error};
use crate::footskate::FootHeights;
use crate::infer::{read_motion, write_motion_estimate};
use crate::model::Estimate;

/// A motion at 100 Hz with what came with it.
#[derive(Clone, Debug)]
pub struct MotionInput {
    pub motion: Motion,
    /// Segment positions as the file holds them (resampled), frames x 69,
    /// metres.
    pub positions_m: Vec<f32>,
    /// The contact points' heights: from the MVNX identity pose where it
    /// has one (unless regressed), else the published regression.
    pub heights: FootHeights,
    /// The four `contact_*` columns of a Parquet input that has them.
    pub labels: Option<Vec<[bool; 4]>>,
    /// An MVNX input's header: the cleaned file keeps its layout.
    pub mvnx: Option<MvnxHeader>,
}

fn extension(path: &Path) -> String {
    path.extension()
        .and_then(|e| e.to_str())
        .unwrap_or("")
        .to_ascii_lowercase()
}

fn file_error(path: &Path, what: impl ToString) -> ModelError {
    ModelError::File {
        path: path.display().to_string(),
        what: what.to_string(),
    }
}

impl MotionInput {
    /// Reads an `.mvnx` or `.parquet` file; `regress_foot_heights` takes
    /// the heights from the published regression even where the MVNX
    /// identity pose gives them.
    pub fn read(path: &Path, regress_foot_heights: bool) -> Result<MotionInput, ModelError> {
        match extension(path).as_str() {
            "mvnx" => read_mvnx_input(path, regress_foot_heights),
            "parquet" => {
                let c = read_motion(path)?;
                if c.frames == 0 {
                    return Err(file_error(path, "no frames"));
                }
                let motion = Motion::from_poses(&c.positions, &c.orientations, c.frames)
                    .map_err(|e| file_error(path, e))?;
                Ok(MotionInput {
                    heights: FootHeights::regressed_from_positions(&c.positions),
                    positions_m: c.positions,
                    motion,
                    labels: c.contacts,
                    mvnx: None,
                })
            }
            _ => Err(file_error(path, "expected an .mvnx or .parquet file")),
        }
    }
}

fn read_mvnx_input(path: &Path, regress: bool) -> Result<MotionInput, ModelError> {
    // The error names the file and the byte offset.
    let file = read_mvnx(path).map_err(|e| file_error(path, e))?;
    let name = path.display().to_string();
    let track = MotionTrack::from_mvnx(&name, &file.header, &file.calibration, &file.frames)
        .map_err(|e| file_error(path, e))?;
    let skeleton = match &track.skeleton {
        Some(s) => s.clone(),
        None => file
            .skeleton()
            .map_err(|e| file_error(path, format!("the skeleton: {e}")))?,
    };
    let resampled = resample_motion(&track).map_err(|e| file_error(path, e))?;
    let identity = file
        .calibration
        .iter()
        .any(|f| f.frame_type == FrameType::Identity);
    let heights = match (regress, identity) {
        (false, true) => FootHeights::from_rest_pose(&skeleton)
            .unwrap_or_else(|| FootHeights::regressed_from_skeleton(&skeleton)),
        _ => FootHeights::regressed_from_skeleton(&skeleton),
    };
    Ok(MotionInput {
        motion: Motion {
            frames: resampled.frames(),
            pelvis_m: resampled.pelvis_m(),
            orientations: resampled.orientations_wxyz,
            skeleton,
        },
        positions_m: resampled.positions_m,
        heights,
        labels: None,
        mvnx: Some(file.header),
    })
}

/// Writes the cleaned motion to `path`: `.mvnx` (MVNX 4 at 100 Hz, the
/// input's segments, its foot contacts, `provenance` in the comment) or
/// `.parquet` (the motion, Ψ's vGRFs and contacts, `provenance` as the
/// file's metadata).
pub fn write_cleaned(
    path: &Path,
    input: &MotionInput,
    cleaned: &Cleaned,
    provenance: &str,
) -> Result<(), ModelError> {
    let motion = &cleaned.motion;
    match extension(path).as_str() {
        "mvnx" => {
            let mut header = match &input.mvnx {
                Some(h) => h.clone(),
                None => full_body_header(&motion.skeleton, "cleaned", "", &[]),
            };
            header.comment = Some(format!("footskate cleanup by underfoot: {provenance}"));
            let positions = motion.positions();
            let body = BodyMotion {
                rate_hz: RATE_HZ,
                skeleton: &motion.skeleton,
                orientations_wxyz: &motion.orientations,
                positions_m: &positions,
                foot_contacts: Some(&cleaned.contacts),
            };
            let file = body_motion_file(header, &body).map_err(|e| file_error(path, e))?;
            write_mvnx(path, &file).map_err(io_error(path))
        }
        "parquet" => {
            let time: Vec<f64> = (0..motion.frames).map(|k| k as f64 / RATE_HZ).collect();
            let estimate = Estimate {
                vgrf: Some(cleaned.vgrf_after.clone()),
                contact: cleaned.contacts.clone(),
            };
            let poses = (motion.positions(), &motion.orientations);
            write_motion_estimate(
                path,
                &time,
                Some((&poses.0, poses.1)),
                &estimate,
                provenance.to_string(),
            )
        }
        _ => Err(file_error(path, "the output must end in .mvnx or .parquet")),
    }
}
