//! One take: plan the activity between two sync jumps, integrate the body's
//! vertical motion, draw the clocks, and render the suit's MVNX, the insoles'
//! OpenGo export and the truth.

use std::io::{self, Write};

use chrono::{NaiveDate, NaiveDateTime, TimeDelta};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use underfoot_drivers::mvnx::MvnxWriter;
use underfoot_drivers::opengo::{OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity};
use underfoot_drivers::underpressure::{Span, SyncSpans};
use underfoot_drivers::{CELL_COUNT, InsoleSample, Side};

use crate::activity::Activity;
use crate::anthropometry::SimSubject;
use crate::clock::{ClockConfig, ClockModel, InsoleSchedule};
use crate::insole::{InsoleNoise, InsoleSensor};
use crate::loads::{CellPatterns, Loads, loads};
use crate::plan::{G, Plan, PlanBuilder};
use crate::pose::{Pose, pose, reach_violations, standing_com_above_pelvis};
use crate::sensor::{Gyro, SensorModel, SensorModels};
use crate::suit::{CALIBRATION, calibration_frame, mvnx_header, normal_frame};
use crate::truth::{
    FilesTruth, InsoleTruth, JumpTruth, SpanTruth, SuitTruth, TRUTH_RATE_HZ, TakeTruth, TruthFrame,
};
use crate::vertical::Vertical;

/// What to simulate in a take; every artefact has a realistic default.
#[derive(Clone, Debug, PartialEq)]
pub struct TakeConfig {
    pub activity: Activity,
    /// Duration of the activity proper, seconds (the sync jumps and quiet standing
    /// around them come on top).
    pub seconds: f64,
    pub clock: ClockConfig,
    pub noise: InsoleNoise,
    /// Write MVN's velocity and acceleration elements (some exports leave them out)
    /// under the fixed sensor model; a random model draws this itself.
    pub derivatives: bool,
    /// The fixed sensor model, or one drawn per take from its seed.
    pub sensors: SensorModels,
    /// A model given outright, in place of `sensors` (tests of one variant).
    pub sensor_model: Option<SensorModel>,
    /// Range of the sync jumps' centre-of-mass rise, metres.
    pub jump_height_m: (f64, f64),
    /// Range of the quiet standing between the jumps and the activity, seconds.
    pub quiet_s: (f64, f64),
}

impl TakeConfig {
    pub fn new(activity: Activity, seconds: f64) -> TakeConfig {
        TakeConfig {
            activity,
            seconds,
            clock: ClockConfig::default(),
            noise: InsoleNoise::default(),
            derivatives: true,
            sensors: SensorModels::Fixed,
            sensor_model: None,
            jump_height_m: (0.12, 0.2),
            quiet_s: (1.0, 2.0),
        }
    }
}

/// A simulated take, ready to be rendered.
pub struct Take {
    pub name: String,
    pub subject: SimSubject,
    pub config: TakeConfig,
    pub seed: u64,
    pub plan: Plan,
    pub vertical: Vertical,
    pub com_above_pelvis_m: f64,
    pub patterns: CellPatterns,
    pub schedule: InsoleSchedule,
    pub sensor: SensorModel,
    /// Number of suit frames at `sensor.suit.rate_hz`, dropped ones included.
    pub suit_frames: usize,
    /// Suit frames left out of the MVNX file, in order.
    pub dropped_frames: Vec<usize>,
    pub start: NaiveDateTime,
    serials: [String; 2],
}

/// Why a take was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum TakeError {
    /// Its activity seconds are zero, negative or not finite (the option the
    /// streams read them from is named).
    #[error("--seconds must be positive")]
    Seconds(f64),
}

impl Take {
    /// The take `sim stream` plays: `seconds` of `activity` by the first
    /// subject that `seed` draws (the S1 of `sim --seed`), its clocks and
    /// sensors drawn from `seed` too, under the reference sensor model.
    pub fn of_seed(
        name: &str,
        activity: Activity,
        seconds: f64,
        seed: u64,
    ) -> Result<Take, TakeError> {
        if !(seconds.is_finite() && seconds > 0.0) {
            return Err(TakeError::Seconds(seconds));
        }
        let subject = crate::session::session_subjects(1, seed).remove(0);
        Ok(Take::new(
            &subject,
            name,
            &TakeConfig::new(activity, seconds),
            seed,
        ))
    }

    /// Plans and integrates a take. The same subject, configuration and seed
    /// give the same take.
    pub fn new(subject: &SimSubject, name: &str, config: &TakeConfig, seed: u64) -> Take {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        let c = &config.clock;
        let app = ClockModel {
            offset_s: rng.random_range(-c.app_offset_max_s..=c.app_offset_max_s),
            drift_ppm: rng.random_range(-c.app_drift_max_ppm..=c.app_drift_max_ppm),
        };
        let origin = Vec2::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
        let facing = rng.random_range(-std::f32::consts::PI..std::f32::consts::PI);
        let mut b = PlanBuilder::new(subject, 0.0, origin, facing, 0.0);
        // Both insoles must be recording before the first jump starts.
        let lead = 1.0 + app.offset_s.max(0.0) + c.late_start_max_s + rng.random_range(0.0..0.5);
        b.stand(lead, &mut rng);
        let (h0, h1) = config.jump_height_m;
        let (q0, q1) = config.quiet_s;
        b.jump(rng.random_range(h0..=h1), &mut rng);
        b.stand(rng.random_range(q0..=q1), &mut rng);
        let a0 = b.time();
        match config.activity {
            Activity::Idle => b.idle(config.seconds, &mut rng),
            Activity::Sit => b.sit(config.seconds, &mut rng),
            Activity::Crouch => b.crouch(config.seconds, &mut rng),
            Activity::Jump => {
                while b.time() < a0 + config.seconds - 1.0 {
                    b.jump(rng.random_range(h0..=h1), &mut rng);
                    b.stand(rng.random_range(0.6..1.2), &mut rng);
                }
            }
            other => {
                let gait = other.gait().expect("locomotion activities have a gait");
                let mut gait = gait;
                gait.speed_mps *= rng.random_range(0.92..1.08);
                gait.cadence_hz *= rng.random_range(0.95..1.05);
                b.locomotion(&gait, config.seconds, &mut rng);
            }
        }
        let a1 = b.time();
        b.mark_activity(a0, a1);
        b.stand(rng.random_range(q0..=q1), &mut rng);
        b.jump(rng.random_range(h0..=h1), &mut rng);
        b.stand(1.0 + rng.random_range(0.0..0.5), &mut rng);
        let suit_end = b.time();
        let mut plan = b.finish();
        // The activity's own jumps are not sync jumps.
        if plan.jumps.len() > 2 {
            let last = plan.jumps.pop().expect("len > 2");
            plan.jumps.truncate(1);
            plan.jumps.push(last);
        }
        let insole_end = suit_end + rng.random_range(0.2..1.0);
        let schedule = InsoleSchedule::draw(c, app, insole_end, &mut rng);
        let com_above_pelvis_m = standing_com_above_pelvis(&plan, subject);
        let t0 = app.offset_s.min(0.0) - 1.0;
        let t1 = insole_end.max(suit_end) + 1.0;
        let mass = f64::from(subject.mass_kg());
        let mut vertical = Vertical::integrate(&plan, mass, com_above_pelvis_m, t0, t1);
        // Where the body would overstretch a supporting leg, lower the plan and
        // integrate again, so that the feet never slide to follow the hips.
        for _ in 0..3 {
            let fixes = reach_violations(
                &plan,
                subject,
                &vertical,
                com_above_pelvis_m,
                (t0, t1),
                0.02,
            );
            if fixes.is_empty() {
                break;
            }
            plan.lower_pelvis(&fixes);
            vertical = Vertical::integrate(&plan, mass, com_above_pelvis_m, t0, t1);
        }
        let start = NaiveDate::from_ymd_opt(2026, 6, 1)
            .and_then(|d| d.and_hms_opt(9, 0, 0))
            .expect("valid date")
            + TimeDelta::seconds(rng.random_range(0..86_400 * 30));
        let serials = [
            format!("SN{:04}", rng.random_range(1000..10000)),
            format!("SN{:04}", rng.random_range(1000..10000)),
        ];
        let sensor = config
            .sensor_model
            .clone()
            .unwrap_or_else(|| SensorModel::draw(config.sensors, config.derivatives, seed));
        let suit_frames = (suit_end * sensor.suit.rate_hz).floor() as usize;
        let dropped_frames = dropped_frames(&sensor, suit_frames, seed);
        Take {
            name: name.to_string(),
            subject: subject.clone(),
            config: config.clone(),
            seed,
            plan,
            vertical,
            com_above_pelvis_m,
            patterns: CellPatterns::for_size(subject.subject.insole_size),
            schedule,
            sensor,
            suit_frames,
            dropped_frames,
            start,
            serials,
        }
    }

    pub fn suit_rate_hz(&self) -> f64 {
        self.sensor.suit.rate_hz
    }

    pub fn duration_s(&self) -> f64 {
        self.suit_frames as f64 / self.suit_rate_hz()
    }

    pub fn pose(&self, t: f64) -> Pose {
        pose(
            &self.plan,
            &self.subject,
            &self.vertical,
            self.com_above_pelvis_m,
            t,
        )
    }

    /// The true loads at suit time `t`.
    pub fn loads(&self, t: f64) -> Loads {
        let feet = [
            self.plan.foot(&self.subject, Side::Left, t),
            self.plan.foot(&self.subject, Side::Right, t),
        ];
        loads(
            &self.plan,
            &self.patterns,
            self.vertical.force_n(t),
            &feet,
            t,
        )
    }

    /// Writes the suit's MVNX 4 file, frame by frame; returns the sink.
    pub fn write_mvnx<W: Write>(&self, out: W) -> io::Result<W> {
        let comment = format!(
            "underfoot-sim take {} ({}), seed {}",
            self.name, self.config.activity, self.seed
        );
        let rate = self.suit_rate_hz();
        let mut header = mvnx_header(&self.subject.skeleton, &self.subject.subject.id, &comment);
        header.frame_rate_hz = rate;
        let epoch_ms = self.start.and_utc().timestamp_millis() as f64;
        header.rec_date = Some(self.start.format("%a %b %e %H:%M:%S.%3f %Y").to_string());
        header.rec_date_ms = Some(epoch_ms as i64);
        header.original_filename = Some(format!("{}.mvn", self.name));
        let mut w = MvnxWriter::new(out, &header)?;
        for t in CALIBRATION {
            w.write_frame(&calibration_frame(&self.subject.skeleton, t))?;
        }
        let at = |i: isize| self.pose(i as f64 / rate);
        let mut window: [Pose; 5] = std::array::from_fn(|k| at(k as isize - 2));
        let suit = &self.sensor.suit;
        let mut noise = SuitNoise::new(suit, self.seed);
        let mut dropped = self.dropped_frames.iter().peekable();
        for i in 0..self.suit_frames {
            if dropped.next_if_eq(&&i).is_none() {
                let mut frame = normal_frame(
                    &window,
                    i,
                    epoch_ms,
                    suit.derivatives,
                    rate,
                    suit.centre_of_mass,
                );
                noise.apply(&mut frame);
                w.write_frame(&frame)?;
            }
            window.rotate_left(1);
            window[4] = at(i as isize + 3);
        }
        w.finish()
    }

    /// The take's two device files as bytes: the MVNX and the text export (with
    /// Moticon's decimals), as `write_take` writes them.
    pub fn file_bytes(&self) -> io::Result<(Vec<u8>, Vec<u8>)> {
        let mvnx = self.write_mvnx(Vec::new())?;
        let mut text = Vec::new();
        underfoot_drivers::opengo::write_opengo_to(
            &mut text,
            &self.opengo(),
            underfoot_drivers::opengo::Decimals::Moticon,
        )?;
        Ok((mvnx, text))
    }

    /// The insoles' text export: both sides on the app's time axis, with the late
    /// start, gaps and skipped timestamp of the schedule.
    pub fn opengo(&self) -> OpenGoExport {
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed ^ 0x0105_0a1e);
        let models = &self.sensor.insoles;
        let sensors = [
            InsoleSensor::new(Side::Left, &models[0], &self.config.noise, &mut rng),
            InsoleSensor::new(Side::Right, &models[1], &self.config.noise, &mut rng),
        ];
        let rows = self.schedule.time_s.len();
        let mut samples: [Vec<Option<InsoleSample>>; 2] =
            [Vec::with_capacity(rows), Vec::with_capacity(rows)];
        for j in 0..rows {
            for (s, sensor) in sensors.iter().enumerate() {
                let sample = self.schedule.instants[s][j].map(|t| {
                    let l = self.loads(t);
                    sensor.measure(
                        &mut rng,
                        &self.plan,
                        &self.subject,
                        &self.patterns,
                        &l.cells_n[s],
                        t,
                        self.schedule.time_s[j],
                    )
                });
                samples[s].push(sample);
            }
        }
        let mut header = OpenGoHeader::new(OpenGoFormat::Current);
        let app_start = self.start
            + TimeDelta::milliseconds((self.schedule.app.offset_s * 1000.0).round() as i64);
        header.start_time = Some(app_start);
        header.duration_s = self.schedule.time_s.last().copied();
        header.left_serial = Some(self.serials[0].clone());
        header.right_serial = Some(self.serials[1].clone());
        header.insole_size = Some(self.subject.subject.insole_size);
        header.recording_type = Some("normal".into());
        header.name = Some(self.name.clone());
        header.notes = Some(format!("underfoot-sim {}", self.config.activity));
        header.tag = Some(String::new());
        OpenGoExport::from_samples(
            header,
            self.schedule.time_s.clone(),
            [&samples[0], &samples[1]],
            |s, x, quantity| {
                let absent =
                    models[s].gyro == Gyro::Absent && matches!(quantity, Quantity::AngularRate(_));
                (!absent).then(|| x.value(quantity))
            },
        )
    }

    /// Per-frame truth at 100 Hz on the suit's clock, over the suit's recording.
    pub fn truth_frames(&self) -> Vec<TruthFrame> {
        let n = (self.duration_s() * TRUTH_RATE_HZ).floor() as usize;
        let mass = f64::from(self.subject.mass_kg());
        let bw = (G * mass) as f32;
        let (a0, a1) = self.plan.activity_s;
        let f = &self.subject.foot;
        (0..n)
            .map(|k| {
                let t = k as f64 / TRUTH_RATE_HZ;
                let l = self.loads(t);
                let cop = [l.cop(0), l.cop(1)];
                let contacts = [l.contacts(0, mass), l.contacts(1, mass)];
                TruthFrame {
                    frame: k,
                    time_s: t,
                    vgrf: [l.vgrf(0, mass), l.vgrf(1, mass)],
                    force_bw: [l.foot_n[0] / bw, l.foot_n[1] / bw],
                    chair_bw: l.chair_n / bw,
                    cop: cop.map(|c| c.to_array()),
                    cop_mm: cop.map(|c| {
                        [
                            c.x * f.insole_length_m * 1000.0,
                            c.y * f.insole_width_m * 1000.0,
                        ]
                    }),
                    contact: contacts.map(|(h, t)| [h, t]),
                    com_z_m: self.vertical.com_z(t) as f32,
                    activity: t >= a0 && t < a1,
                }
            })
            .collect()
    }

    /// The take's truth record; `files` are the paths written, relative to the
    /// session folder.
    pub fn truth(&self, files: FilesTruth) -> TakeTruth {
        let s = &self.schedule;
        let insole = |side: Side| {
            let t = s.timing(side);
            InsoleTruth {
                clock: t.clock,
                residual: t.residual,
                jitter_std_s: self.config.clock.jitter_std_s,
                first_row: t.first_row,
                gaps: t.gaps.clone(),
            }
        };
        let rate = self.suit_rate_hz();
        let frame = |t: f64| (t * rate).round().max(0.0) as usize;
        let jumps = self
            .plan
            .jumps
            .iter()
            .map(|j| JumpTruth {
                start_s: j.start_s,
                takeoff_s: j.takeoff_s,
                landing_s: j.landing_s,
                end_s: j.end_s,
                mocap_frames: [
                    frame(j.start_s),
                    frame(j.takeoff_s),
                    frame(j.landing_s),
                    frame(j.end_s),
                ],
                left_insole_s: [
                    s.left.clock.from_suit(j.takeoff_s),
                    s.left.clock.from_suit(j.landing_s),
                ],
                right_insole_s: [
                    s.right.clock.from_suit(j.takeoff_s),
                    s.right.clock.from_suit(j.landing_s),
                ],
            })
            .collect();
        let (a0, a1) = self.plan.activity_s;
        TakeTruth {
            format: "underfoot-sim-truth",
            version: 2,
            take: self.name.clone(),
            subject: self.subject.subject.id.clone(),
            activity: self.config.activity.name().to_string(),
            category: self.config.activity.category().to_string(),
            seed: self.seed,
            mass_kg: self.subject.mass_kg(),
            insole_size: self.subject.subject.insole_size,
            suit: SuitTruth {
                clock: ClockModel::IDENTITY,
                rate_hz: rate,
                frames: self.suit_frames,
                time_convention: "frame i is at i / rate_hz s; MVNX time = floor(1000 i / rate_hz) ms",
                dropped_frames: self.dropped_frames.clone(),
            },
            app: s.app,
            left_insole: insole(Side::Left),
            right_insole: insole(Side::Right),
            skipped_timestamps_s: s.skipped_s.clone(),
            jumps,
            activity_span: SpanTruth {
                start_s: a0,
                stop_s: a1,
                mocap_frames: [(a0 * rate).ceil() as usize, (a1 * rate).ceil() as usize],
                truth_frames: [
                    (a0 * TRUTH_RATE_HZ).ceil() as usize,
                    (a1 * TRUTH_RATE_HZ).ceil() as usize,
                ],
            },
            files,
            clock_config: self.config.clock.clone(),
            insole_noise: self.config.noise.clone(),
            sensor_model: self.sensor.clone(),
        }
    }
}

impl Take {
    /// The activity span as UnderPressure's `sync.csv` states it: first and last
    /// frame of each device inside the span. Insole rows count the rows of the
    /// file, so after a skipped timestamp the published linear index mapping is
    /// one row (10 ms) off; that is the format's limit, not the truth's.
    pub fn true_sync_spans(&self) -> SyncSpans {
        let (a0, a1) = self.plan.activity_s;
        let rate = self.suit_rate_hz();
        let mocap = Span {
            start: (a0 * rate).ceil() as i64,
            stop: ((a1 * rate).floor() as i64).min(self.suit_frames as i64 - 1),
        };
        let insole = |side: Side| {
            let clock = self.schedule.timing(side).clock;
            let times = &self.schedule.time_s;
            let start = times
                .iter()
                .position(|&t| clock.to_suit(t) >= a0)
                .unwrap_or(0);
            let stop = times
                .iter()
                .rposition(|&t| clock.to_suit(t) <= a1)
                .unwrap_or(times.len().saturating_sub(1));
            Span {
                start: start as i64,
                stop: stop as i64,
            }
        };
        SyncSpans {
            mocap,
            left_insole: insole(Side::Left),
            right_insole: insole(Side::Right),
        }
    }
}

const _: () = assert!(CELL_COUNT == 16);

/// The suit frames a take's file leaves out: runs of 1 to 3 frames at the model's
/// rate per minute, never the first or last second (the file's span stays the
/// recording's).
fn dropped_frames(sensor: &SensorModel, frames: usize, seed: u64) -> Vec<usize> {
    let suit = &sensor.suit;
    if suit.dropped_runs_per_minute <= 0.0 {
        return Vec::new();
    }
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0xd20f_f3d0_0000_0002);
    let rate = suit.rate_hz;
    let minutes = frames as f64 / rate / 60.0;
    let runs = (suit.dropped_runs_per_minute * minutes).round() as usize;
    let margin = rate as usize;
    if frames <= 2 * margin + 3 {
        return Vec::new();
    }
    let mut out: Vec<usize> = Vec::new();
    for _ in 0..runs {
        let first = rng.random_range(margin..frames - margin - 3);
        let len = rng.random_range(1..=3);
        out.extend(first..first + len);
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// White noise on the positions and orientations the suit writes, from a
/// stream of its own so that noise-free models write the same bytes.
struct SuitNoise {
    rng: ChaCha8Rng,
    position_m: f32,
    orientation_rad: f32,
    normal: rand_distr::Normal<f32>,
}

impl SuitNoise {
    fn new(suit: &crate::sensor::SuitSensorModel, seed: u64) -> SuitNoise {
        SuitNoise {
            rng: ChaCha8Rng::seed_from_u64(seed ^ 0x5017_0e15_e000_0003),
            position_m: suit.position_noise_m,
            orientation_rad: suit.orientation_noise_rad,
            normal: rand_distr::Normal::new(0.0, 1.0).expect("unit normal"),
        }
    }

    fn apply(&mut self, frame: &mut underfoot_drivers::mvnx::MvnxFrame) {
        use rand_distr::Distribution;
        use underfoot_drivers::mvnx::Element;
        let six = crate::suit::six;
        if self.position_m > 0.0 {
            for element in [Element::Position, Element::CenterOfMass] {
                let Some(v) = frame.get(element).map(<[f32]>::to_vec) else {
                    continue;
                };
                // The centre of mass's position is its first three values.
                let count = if element == Element::Position {
                    v.len()
                } else {
                    3
                };
                let mut v = v;
                for x in v.iter_mut().take(count) {
                    *x = six(*x + self.position_m * self.normal.sample(&mut self.rng));
                }
                frame.set(element, v);
            }
        }
        if self.orientation_rad > 0.0
            && let Some(v) = frame.get(Element::Orientation).map(<[f32]>::to_vec)
        {
            let mut v = v;
            for q in v.chunks_exact_mut(4) {
                let axis = glam::Vec3::new(
                    self.normal.sample(&mut self.rng),
                    self.normal.sample(&mut self.rng),
                    self.normal.sample(&mut self.rng),
                );
                // A rotation vector with this standard deviation per axis.
                let noise = glam::Quat::from_scaled_axis(axis * self.orientation_rad);
                let r = noise * glam::Quat::from_xyzw(q[1], q[2], q[3], q[0]);
                let r = if r.w < 0.0 { -r } else { r };
                q.copy_from_slice(&[r.w, r.x, r.y, r.z].map(six));
            }
            frame.set(Element::Orientation, v);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::session_subjects;

    #[test]
    fn a_take_of_a_seed_is_its_first_subjects_and_refuses_no_seconds() {
        let take = Take::of_seed("ble", Activity::Walk, 3.0, 7).unwrap();
        let subject = &session_subjects(1, 7)[0];
        let same = Take::new(subject, "ble", &TakeConfig::new(Activity::Walk, 3.0), 7);
        assert_eq!(take.name, "ble");
        assert_eq!(take.subject.subject.id, "S1");
        assert_eq!(take.subject.subject.height_cm, subject.subject.height_cm);
        assert_eq!(take.duration_s(), same.duration_s());
        assert_eq!(take.suit_frames, same.suit_frames);
        assert_eq!(take.file_bytes().unwrap(), same.file_bytes().unwrap());
        for bad in [0.0, -1.0, f64::NAN, f64::INFINITY] {
            let Err(err) = Take::of_seed("x", Activity::Run, bad, 1) else {
                panic!("{bad} seconds were taken");
            };
            assert!(matches!(err, TakeError::Seconds(s) if s.to_bits() == bad.to_bits()));
            assert_eq!(err.to_string(), "--seconds must be positive");
        }
    }
}
