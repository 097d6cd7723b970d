//! The inputs of a sync, as plain arrays: the suit's motion and one insole's
//! samples, each on its own clock.

use glam::{Quat, Vec3};
use underfoot_drivers::mvnx::{Element, MvnxFrame, MvnxHeader, MvnxReader};
use underfoot_drivers::opengo::{OpenGoExport, Quantity, ReadOptions, read_opengo_from};
use underfoot_drivers::skeleton::Skeleton;
use underfoot_drivers::{CELL_COUNT, SEGMENT_COUNT, Segment, Side};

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
    /// Where the insole's IMU sits in each foot segment's frame (left, right),
    /// metres: under the midfoot, halfway from the ankle to the ball, at sole
    /// height, from the skeleton's toe offsets.
    pub imu_in_foot_m: [Vec3; 2],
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
        let mut orientations = Vec::with_capacity(frames.len());
        let mut positions_m = Vec::with_capacity(frames.len());
        let has = |e: Element| frames.iter().all(|f| f.get(e).is_some());
        let (with_v, with_a) = (has(Element::Velocity), has(Element::Acceleration));
        let mut velocities = with_v.then(|| Vec::with_capacity(frames.len()));
        let mut accelerations = with_a.then(|| Vec::with_capacity(frames.len()));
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
        }
        let skeleton = header.skeleton(calibration).ok();
        let imu_in_foot_m = match &skeleton {
            Some(sk) => [Segment::LeftToe, Segment::RightToe].map(|toe| {
                let o = sk.offsets_m[toe.index()];
                Vec3::new(0.5 * o.x, 0.5 * o.y, o.z)
            }),
            None => [Vec3::ZERO; 2],
        };
        Ok(MotionTrack {
            source: source.to_string(),
            rate_hz: header.frame_rate_hz,
            t0_s: frames[0].time_ms / 1000.0,
            orientations,
            positions_m,
            velocities,
            accelerations,
            imu_in_foot_m,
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
        let gyro = [
            channel(Quantity::AngularRate(0))?,
            channel(Quantity::AngularRate(1))?,
            channel(Quantity::AngularRate(2))?,
        ];
        let mut cells = Vec::with_capacity(CELL_COUNT);
        for c in 1..=CELL_COUNT as u8 {
            cells.push(channel(Quantity::Pressure(c))?);
        }
        let force = channel(Quantity::TotalForce).ok();
        let cop = [
            channel(Quantity::Cop(0)).ok(),
            channel(Quantity::Cop(1)).ok(),
        ];
        // A row is this side's sample when its IMU and pressures are all there.
        let present: Vec<bool> = (0..rows)
            .map(|i| acc.iter().chain(&gyro).chain(&cells).all(|c| c.present[i]))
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
            angular_rate_dps: (0..rows).map(|i| v3(&gyro, i)).collect(),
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

/// A take's suit and insoles from its two files.
pub fn open_take(
    mvnx: &std::path::Path,
    text: &std::path::Path,
) -> Result<(MotionTrack, [InsoleTrack; 2]), SyncError> {
    let open = |p: &std::path::Path| {
        std::fs::File::open(p)
            .map(|f| std::io::BufReader::with_capacity(1 << 16, f))
            .map_err(|e| SyncError::Input {
                file: p.display().to_string(),
                what: e.to_string(),
            })
    };
    read_take(
        open(mvnx)?,
        &mvnx.display().to_string(),
        open(text)?,
        &text.display().to_string(),
    )
}
