//! The inputs of a sync, as plain arrays: the suit's motion and one insole's
//! samples, each on its own clock.

use glam::{Quat, Vec3};
use underfoot_drivers::mvnx::{Element, MvnxFrame, MvnxHeader, MvnxReader};
use underfoot_drivers::opengo::{OpenGoExport, Quantity, ReadOptions, read_opengo_from};
use underfoot_drivers::skeleton::Skeleton;
use underfoot_drivers::{CELL_COUNT, SEGMENT_COUNT, Side};

use crate::error::SyncError;

/// The suit's take: 23-segment poses at a fixed rate.
#[derive(Clone, Debug)]
pub struct MotionTrack {
    /// Name of the source, for messages.
    pub source: String,
    pub rate_hz: f64,
    /// Suit time of frame 0, seconds (its MVNX `time`). Frame `i` is at
    /// `t0_s + i / rate_hz`: MVN writes `time` in whole milliseconds, rounded down.
    pub t0_s: f64,
    pub orientations: Vec<[Quat; SEGMENT_COUNT]>,
    pub positions_m: Vec<[Vec3; SEGMENT_COUNT]>,
    /// MVN's `velocity` and `acceleration` elements where the file has them.
    pub velocities: Option<Vec<[Vec3; SEGMENT_COUNT]>>,
    pub accelerations: Option<Vec<[Vec3; SEGMENT_COUNT]>>,
    /// MVN's `centerOfMass` element where the file has all of it: position (m),
    /// velocity (m/s) and acceleration (m/s²).
    pub centre_of_mass: Option<Vec<[Vec3; 3]>>,
    /// Frames the file did not hold (a gap in its `index` attribute), filled by
    /// interpolation between their neighbours (slerp for orientations).
    pub filled: Vec<bool>,
    /// Rest offsets from the MVNX calibration (the `identity` frame in MVNX 4):
    /// resampled positions are forward kinematics of the resampled orientations
    /// on it, as the published preprocessing computes them. `None` where the
    /// file has no usable pose; positions are then interpolated.
    pub skeleton: Option<Skeleton>,
}

impl MotionTrack {
    /// From MVNX frames (normal frames, in order) of a 23-segment body.
    pub fn from_mvnx(
        source: &str,
        header: &MvnxHeader,
        calibration: &[MvnxFrame],
        frames: &[MvnxFrame],
    ) -> Result<MotionTrack, SyncError> {
        let body_err = |e: underfoot_drivers::mvnx::BodyError| SyncError::Input {
            file: source.to_string(),
            what: e.to_string(),
        };
        if frames.len() < 2 {
            return Err(SyncError::Input {
                file: source.to_string(),
                what: format!("{} frames; a sync needs a take", frames.len()),
            });
        }
        if !(header.frame_rate_hz.is_finite() && header.frame_rate_hz > 0.0) {
            return Err(SyncError::Input {
                file: source.to_string(),
                what: format!("frame rate {} Hz", header.frame_rate_hz),
            });
        }
        let columns = header.body_columns().map_err(body_err)?;
        let has = |e: Element| frames.iter().all(|f| f.get(e).is_some());
        let (with_v, with_a) = (has(Element::Velocity), has(Element::Acceleration));
        let with_com = frames
            .iter()
            .all(|f| f.get(Element::CenterOfMass).is_some_and(|v| v.len() == 9));
        // Frame k of the track is MVNX index first + k: a dropped frame leaves a
        // gap in the indices, which is filled so that time stays index / rate.
        let first = frames[0].index;
        let mut last = first;
        for (k, f) in frames.iter().enumerate() {
            if f.index <= last && k > 0 {
                return Err(SyncError::Input {
                    file: source.to_string(),
                    what: format!(
                        "frame index {} follows {last}: MVNX frames must increase",
                        f.index
                    ),
                });
            }
            last = f.index;
        }
        let n = (last - first + 1) as usize;
        if n > 2 * frames.len() + 1000 {
            return Err(SyncError::Input {
                file: source.to_string(),
                what: format!(
                    "frame indices {first}..={last} for {} frames: more than half the take is missing",
                    frames.len()
                ),
            });
        }
        let mut held: Vec<Option<usize>> = vec![None; n];
        for (k, f) in frames.iter().enumerate() {
            held[(f.index - first) as usize] = Some(k);
        }
        let mut orientations = Vec::with_capacity(n);
        let mut positions_m = Vec::with_capacity(n);
        let mut velocities = with_v.then(|| Vec::with_capacity(n));
        let mut accelerations = with_a.then(|| Vec::with_capacity(n));
        let mut centre_of_mass = with_com.then(|| Vec::with_capacity(n));
        for f in frames {
            let m = header.motion_sample(f).map_err(body_err)?;
            orientations.push(m.orientations);
            positions_m.push(m.positions_m);
            let pick = |e: Element| -> [Vec3; SEGMENT_COUNT] {
                let v = f.get(e).unwrap_or(&[]);
                std::array::from_fn(|s| {
                    let c = columns[s];
                    Vec3::new(v[3 * c], v[3 * c + 1], v[3 * c + 2])
                })
            };
            if let Some(v) = velocities.as_mut() {
                v.push(pick(Element::Velocity));
            }
            if let Some(a) = accelerations.as_mut() {
                a.push(pick(Element::Acceleration));
            }
            if let Some(c) = centre_of_mass.as_mut() {
                let v = f.get(Element::CenterOfMass).unwrap_or(&[0.0; 9]);
                c.push(std::array::from_fn(|k| {
                    Vec3::new(v[3 * k], v[3 * k + 1], v[3 * k + 2])
                }));
            }
        }
        let filled: Vec<bool> = held.iter().map(Option::is_none).collect();
        if filled.iter().any(|f| *f) {
            let fill = Fill { held: &held };
            orientations = fill.apply(&orientations, |a, b, t| {
                std::array::from_fn(|s| {
                    let (p, mut q) = (a[s], b[s]);
                    if p.dot(q) < 0.0 {
                        q = -q;
                    }
                    p.slerp(q, t)
                })
            });
            let lerp = |a: &[Vec3; SEGMENT_COUNT], b: &[Vec3; SEGMENT_COUNT], t: f32| {
                std::array::from_fn(|s| a[s].lerp(b[s], t))
            };
            positions_m = fill.apply(&positions_m, lerp);
            velocities = velocities.map(|v| fill.apply(&v, lerp));
            accelerations = accelerations.map(|v| fill.apply(&v, lerp));
            centre_of_mass = centre_of_mass.map(|v| {
                fill.apply(&v, |a: &[Vec3; 3], b: &[Vec3; 3], t| {
                    std::array::from_fn(|k| a[k].lerp(b[k], t))
                })
            });
        }
        let skeleton = header.skeleton(calibration).ok();
        Ok(MotionTrack {
            source: source.to_string(),
            rate_hz: header.frame_rate_hz,
            t0_s: frames[0].time_ms / 1000.0,
            orientations,
            positions_m,
            velocities,
            accelerations,
            centre_of_mass,
            filled,
            skeleton,
        })
    }

    /// Reads an MVNX file's frames from any buffered source.
    pub fn read(source: impl std::io::BufRead, name: &str) -> Result<MotionTrack, SyncError> {
        let mut reader = MvnxReader::new(source, name)?;
        let frames: Vec<MvnxFrame> = (&mut reader).collect::<Result<_, _>>()?;
        let (header, calibration) = reader.into_parts();
        MotionTrack::from_mvnx(name, &header, &calibration, &frames)
    }

    pub fn len(&self) -> usize {
        self.positions_m.len()
    }

    pub fn is_empty(&self) -> bool {
        self.positions_m.is_empty()
    }

    pub fn time_s(&self, i: usize) -> f64 {
        self.t0_s + i as f64 / self.rate_hz
    }

    pub fn end_s(&self) -> f64 {
        self.time_s(self.len().saturating_sub(1))
    }
}

/// Where the held frames of a track with dropped frames sit, and the filling of
/// the others by interpolation between the nearest held neighbours.
struct Fill<'a> {
    /// Per track frame, the held frame's position in the file, if any.
    held: &'a [Option<usize>],
}

impl Fill<'_> {
    fn apply<T: Clone>(&self, values: &[T], interp: impl Fn(&T, &T, f32) -> T) -> Vec<T> {
        let n = self.held.len();
        let mut out = Vec::with_capacity(n);
        let mut prev = 0;
        for k in 0..n {
            if let Some(i) = self.held[k] {
                out.push(values[i].clone());
                prev = k;
                continue;
            }
            // The first frame is held by construction (it defines the start).
            let next = (k..n).find(|j| self.held[*j].is_some()).unwrap_or(prev);
            let (a, b) = (
                &values[self.held[prev].unwrap_or(0)],
                &values[self.held[next].unwrap_or(0)],
            );
            let t = (k - prev) as f32 / (next - prev).max(1) as f32;
            out.push(interp(a, b, t));
        }
        out
    }
}

/// One insole's samples on the export's time axis (the app's clock).
#[derive(Clone, Debug)]
pub struct InsoleTrack {
    pub source: String,
    pub side: Side,
    /// The export's `time` column, seconds.
    pub time_s: Vec<f64>,
    /// Whether the row holds this side's sample.
    pub present: Vec<bool>,
    /// Whether the row's values were interpolated before resampling
    /// (`resample::filled_by_row`); all false as read.
    pub filled: Vec<bool>,
    pub pressure_n_cm2: Vec<[f32; CELL_COUNT]>,
    pub acceleration_g: Vec<Vec3>,
    pub angular_rate_dps: Vec<Vec3>,
    pub total_force_n: Vec<f32>,
    pub cop: Vec<[f32; 2]>,
}

impl InsoleTrack {
    pub fn from_export(
        source: &str,
        export: &OpenGoExport,
        side: Side,
    ) -> Result<InsoleTrack, SyncError> {
        let rows = export.rows();
        let channel = |q: Quantity| {
            export.channel(side, q).ok_or_else(|| SyncError::Input {
                file: source.to_string(),
                what: format!("no {side} column {}", q.column_name()),
            })
        };
        let acc = [
            channel(Quantity::Acceleration(0))?,
            channel(Quantity::Acceleration(1))?,
            channel(Quantity::Acceleration(2))?,
        ];
        // Some exports leave the angular rate out or empty: the sync does
        // not need it, so it is NaN there.
        let gyro = [0, 1, 2].map(|a| export.channel(side, Quantity::AngularRate(a)));
        let mut cells = Vec::with_capacity(CELL_COUNT);
        for c in 1..=CELL_COUNT as u8 {
            cells.push(channel(Quantity::Pressure(c))?);
        }
        let force = channel(Quantity::TotalForce).ok();
        let cop = [
            channel(Quantity::Cop(0)).ok(),
            channel(Quantity::Cop(1)).ok(),
        ];
        // A row is this side's sample when its accelerometer and pressures are
        // all there.
        let present: Vec<bool> = (0..rows)
            .map(|i| acc.iter().chain(&cells).all(|c| c.present[i]))
            .collect();
        let v3 = |ch: &[&underfoot_drivers::opengo::Channel; 3], i: usize| {
            Vec3::new(ch[0].values[i], ch[1].values[i], ch[2].values[i])
        };
        Ok(InsoleTrack {
            source: source.to_string(),
            side,
            time_s: export.time_s.clone(),
            pressure_n_cm2: (0..rows)
                .map(|i| std::array::from_fn(|c| cells[c].values[i]))
                .collect(),
            acceleration_g: (0..rows).map(|i| v3(&acc, i)).collect(),
            angular_rate_dps: (0..rows)
                .map(|i| {
                    Vec3::from(
                        gyro.map(|c| c.filter(|c| c.present[i]).map_or(f32::NAN, |c| c.values[i])),
                    )
                })
                .collect(),
            total_force_n: (0..rows)
                .map(|i| force.map_or(f32::NAN, |c| c.values[i]))
                .collect(),
            cop: (0..rows)
                .map(|i| [0, 1].map(|a| cop[a].map_or(f32::NAN, |c| c.values[i])))
                .collect(),
            filled: vec![false; rows],
            present,
        })
    }

    /// Both insoles of an export, left then right.
    pub fn pair(source: &str, export: &OpenGoExport) -> Result<[InsoleTrack; 2], SyncError> {
        Ok([
            InsoleTrack::from_export(source, export, Side::Left)?,
            InsoleTrack::from_export(source, export, Side::Right)?,
        ])
    }

    pub fn rows(&self) -> usize {
        self.time_s.len()
    }
}

/// A take's suit and insoles from the bytes of its MVNX file and its OpenGo text
/// export; the names are for messages.
pub fn read_take(
    mvnx: impl std::io::BufRead,
    mvnx_name: &str,
    text: impl std::io::BufRead,
    text_name: &str,
) -> Result<(MotionTrack, [InsoleTrack; 2]), SyncError> {
    let motion = MotionTrack::read(mvnx, mvnx_name)?;
    let export = read_opengo_from(text, text_name, &ReadOptions::default())?;
    Ok((motion, InsoleTrack::pair(text_name, &export)?))
}

/// A file opened for reading, an error naming it if it cannot be.
fn open(p: &std::path::Path) -> Result<std::io::BufReader<std::fs::File>, SyncError> {
    std::fs::File::open(p)
        .map(|f| std::io::BufReader::with_capacity(1 << 16, f))
        .map_err(|e| SyncError::Input {
            file: p.display().to_string(),
            what: e.to_string(),
        })
}

impl MotionTrack {
    /// A suit's motion from its MVNX file.
    pub fn open(mvnx: &std::path::Path) -> Result<MotionTrack, SyncError> {
        MotionTrack::read(open(mvnx)?, &mvnx.display().to_string())
    }
}

/// A take's suit and insoles from its two files.
pub fn open_take(
    mvnx: &std::path::Path,
    text: &std::path::Path,
) -> Result<(MotionTrack, [InsoleTrack; 2]), SyncError> {
    read_take(
        open(mvnx)?,
        &mvnx.display().to_string(),
        open(text)?,
        &text.display().to_string(),
    )
}

#[cfg(test)]
mod tests {
    use underfoot_sim::Activity;

    use super::MotionTrack;
    use crate::simulated::simulated;

    #[test]
    fn a_motion_opens_from_its_file_and_a_missing_file_is_named() {
        let (take, motion, _) = simulated(Activity::Walk, 5.0, 1);
        let (mvnx, _) = take.file_bytes().expect("the take renders");
        let path =
            std::env::temp_dir().join(format!("underfoot-sync-open-{}.mvnx", std::process::id()));
        std::fs::write(&path, &mvnx).expect("a temporary file");
        let opened = MotionTrack::open(&path);
        std::fs::remove_file(&path).expect("removed");
        let opened = opened.expect("the file reads");
        assert!(opened.len() > 100);
        assert_eq!(opened.len(), motion.len());
        assert_eq!(opened.positions_m, motion.positions_m);
        let e = MotionTrack::open(&path).expect_err("the file is gone");
        assert!(
            e.to_string().starts_with(&format!("{}: ", path.display())),
            "{e}"
        );
    }
}
