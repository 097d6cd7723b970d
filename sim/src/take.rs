//! One take: plan the activity between two sync jumps, integrate the body's
//! vertical motion, draw the clocks, and render the suit's MVNX, the insoles'
//! OpenGo export and the truth.

use std::io::{self, Write};

use chrono::{NaiveDate, NaiveDateTime, TimeDelta};
use glam::Vec2;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use underfoot_drivers::mvnx::MvnxWriter;
use underfoot_drivers::opengo::{Channel, OpenGoExport, OpenGoFormat, OpenGoHeader, Quantity};
use underfoot_drivers::underpressure::{Span, SyncSpans};
use underfoot_drivers::{CELL_COUNT, InsoleSample, Side};

use crate::activity::Activity;
use crate::anthropometry::SimSubject;
use crate::clock::{ClockConfig, ClockModel, InsoleSchedule};
use crate::insole::{InsoleNoise, InsoleSensor};
use crate::loads::{CellPatterns, Loads, loads};
use crate::plan::{G, Plan, PlanBuilder};
use crate::pose::{Pose, pose, reach_violations, standing_com_above_pelvis};
use crate::suit::{CALIBRATION, SUIT_RATE_HZ, calibration_frame, mvnx_header, normal_frame};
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
    /// Write MVN's velocity and acceleration elements (some exports leave them out).
    pub derivatives: bool,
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
    /// Number of 240 Hz suit frames.
    pub suit_frames: usize,
    pub start: NaiveDateTime,
    serials: [String; 2],
}

impl Take {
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
            suit_frames: (suit_end * SUIT_RATE_HZ).floor() as usize,
            start,
            serials,
        }
    }

    pub fn duration_s(&self) -> f64 {
        self.suit_frames as f64 / SUIT_RATE_HZ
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
        let mut header = mvnx_header(&self.subject.skeleton, &self.subject.subject.id, &comment);
        let epoch_ms = self.start.and_utc().timestamp_millis() as f64;
        header.rec_date = Some(self.start.format("%a %b %e %H:%M:%S.%3f %Y").to_string());
        header.rec_date_ms = Some(epoch_ms as i64);
        header.original_filename = Some(format!("{}.mvn", self.name));
        let mut w = MvnxWriter::new(out, &header)?;
        for t in CALIBRATION {
            w.write_frame(&calibration_frame(&self.subject.skeleton, t))?;
        }
        let at = |i: isize| self.pose(i as f64 / SUIT_RATE_HZ);
        let mut window: [Pose; 5] = std::array::from_fn(|k| at(k as isize - 2));
        for i in 0..self.suit_frames {
            w.write_frame(&normal_frame(&window, i, epoch_ms, self.config.derivatives))?;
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
        let sensors = [
            InsoleSensor::new(Side::Left, &self.config.noise, &mut rng),
            InsoleSensor::new(Side::Right, &self.config.noise, &mut rng),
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
        let mut channels = Vec::new();
        for (s, side) in Side::BOTH.into_iter().enumerate() {
            for quantity in Quantity::all() {
                let present: Vec<bool> = samples[s].iter().map(Option::is_some).collect();
                let values = samples[s]
                    .iter()
                    .map(|x| x.as_ref().map_or(f32::NAN, |x| sample_value(x, quantity)))
                    .collect();
                channels.push(Channel {
                    side,
                    quantity,
                    values,
                    present,
                });
            }
        }
        OpenGoExport {
            header,
            time_s: self.schedule.time_s.clone(),
            channels,
            extras: Vec::new(),
        }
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
        let frame = |t: f64| (t * SUIT_RATE_HZ).round().max(0.0) as usize;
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
            version: 1,
            take: self.name.clone(),
            subject: self.subject.subject.id.clone(),
            activity: self.config.activity.name().to_string(),
            category: self.config.activity.category().to_string(),
            seed: self.seed,
            mass_kg: self.subject.mass_kg(),
            insole_size: self.subject.subject.insole_size,
            suit: SuitTruth {
                clock: ClockModel::IDENTITY,
                rate_hz: SUIT_RATE_HZ,
                frames: self.suit_frames,
                time_convention: "frame i is at i / 240 s; MVNX time = floor(1000 i / 240) ms",
            },
            app: s.app,
            left_insole: insole(Side::Left),
            right_insole: insole(Side::Right),
            skipped_timestamps_s: s.skipped_s.clone(),
            jumps,
            activity_span: SpanTruth {
                start_s: a0,
                stop_s: a1,
                mocap_frames: [
                    (a0 * SUIT_RATE_HZ).ceil() as usize,
                    (a1 * SUIT_RATE_HZ).ceil() as usize,
                ],
                truth_frames: [
                    (a0 * TRUTH_RATE_HZ).ceil() as usize,
                    (a1 * TRUTH_RATE_HZ).ceil() as usize,
                ],
            },
            files,
            clock_config: self.config.clock.clone(),
            insole_noise: self.config.noise.clone(),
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
        let mocap = Span {
            start: (a0 * SUIT_RATE_HZ).ceil() as i64,
            stop: ((a1 * SUIT_RATE_HZ).floor() as i64).min(self.suit_frames as i64 - 1),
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

fn sample_value(s: &InsoleSample, q: Quantity) -> f32 {
    match q {
        Quantity::Pressure(c) => s.pressure_n_cm2[usize::from(c) - 1],
        Quantity::Acceleration(a) => s.acceleration_g[usize::from(a)],
        Quantity::AngularRate(a) => s.angular_rate_dps[usize::from(a)],
        Quantity::TotalForce => s.total_force_n,
        Quantity::Cop(a) => s.cop[usize::from(a)],
    }
}

const _: () = assert!(CELL_COUNT == 16);
