//! Simulated takes through the real writers and back through the `drivers`
//! readers: what a pipeline reads is the truth, within the formats' quantisation.

use underfoot_drivers::mvnx::{FrameType, MvnxReader};
use underfoot_drivers::opengo::{
    Decimals, Quantity, ReadOptions, read_opengo_from, write_opengo_to,
};
use underfoot_drivers::{CELL_COUNT, Segment, Side};
use underfoot_sim::clock::ClockConfig;
use underfoot_sim::insole::{InsoleNoise, imu_truth};
use underfoot_sim::session::{SessionConfig, session_subjects, simulate_session};
use underfoot_sim::suit::SUIT_RATE_HZ;
use underfoot_sim::{Activity, Take, TakeConfig};

fn take_with(activity: Activity, seconds: f64, seed: u64, noise: InsoleNoise) -> Take {
    let subject = &session_subjects(2, 7)[1];
    let cfg = TakeConfig {
        noise,
        ..TakeConfig::new(activity, seconds)
    };
    Take::new(subject, "t", &cfg, seed)
}

const SILENT: InsoleNoise = InsoleNoise {
    pressure_std_n_cm2: 0.0,
    pressure_std_per_n_cm2: 0.0,
    acceleration_std_g: 0.0,
    angular_rate_std_dps: 0.0,
    acceleration_bias_std_g: 0.0,
    angular_rate_bias_std_dps: 0.0,
    impact_g: 0.0,
};

#[test]
fn mvnx_reads_back_as_the_simulated_body() {
    let take = take_with(Activity::Walk, 6.0, 11, InsoleNoise::default());
    let bytes = take.write_mvnx(Vec::new()).unwrap();
    let mut reader = MvnxReader::new(&bytes[..], "walk.mvnx").unwrap();
    let header = reader.header().clone();
    assert_eq!(header.version, 4);
    assert_eq!(header.frame_rate_hz, 240.0);
    let kinds: Vec<FrameType> = reader
        .calibration()
        .iter()
        .map(|f| f.frame_type.clone())
        .collect();
    assert_eq!(
        kinds,
        [FrameType::Identity, FrameType::TPose, FrameType::TPoseIsb]
    );
    let skeleton = header.skeleton(reader.calibration()).unwrap();
    for s in Segment::ALL {
        // Six decimals in the file.
        let d =
            (skeleton.offsets_m[s.index()] - take.subject.skeleton.offsets_m[s.index()]).length();
        assert!(d < 2e-6, "{s:?} offset differs by {d} m");
    }
    let mut n = 0;
    let mut worst_p = 0.0f32;
    let mut worst_q = 0.0f32;
    for frame in &mut reader {
        let frame = frame.unwrap();
        assert_eq!(frame.time_ms, (n as f64 * 1000.0 / 240.0).floor());
        let sample = header.motion_sample(&frame).unwrap();
        let truth = take.pose(n as f64 / SUIT_RATE_HZ);
        for s in 0..23 {
            worst_p = worst_p.max((sample.positions_m[s] - truth.positions_m[s]).length());
            // q and -q are the same rotation; MVN writes w >= 0.
            worst_q = worst_q.max(1.0 - sample.orientations[s].dot(truth.orientations[s]).abs());
        }
        n += 1;
    }
    assert_eq!(n, take.suit_frames);
    assert!(worst_p < 2e-6, "positions differ by {worst_p} m");
    assert!(
        worst_q < 1e-6,
        "orientations differ: 1 - |q.q'| = {worst_q}"
    );
}

#[test]
fn text_export_reads_back_as_the_truth_within_quantisation() {
    let take = take_with(Activity::Run, 8.0, 12, SILENT);
    let export = take.opengo();
    let mut text = Vec::new();
    write_opengo_to(&mut text, &export, Decimals::Moticon).unwrap();
    let back = read_opengo_from(&text[..], "run.txt", &ReadOptions::default()).unwrap();
    assert_eq!(back.rows(), take.schedule.time_s.len());
    assert_eq!(
        back.header.insole_size,
        Some(take.subject.subject.insole_size)
    );
    // The skipped timestamp is the one 20 ms step of the time column.
    let steps: Vec<f64> = back.time_s.windows(2).map(|w| w[1] - w[0]).collect();
    assert_eq!(
        steps.iter().filter(|d| **d > 0.015).count(),
        take.schedule.skipped_s.len()
    );
    let mut checked = 0;
    for (si, side) in Side::BOTH.into_iter().enumerate() {
        let timing = take.schedule.timing(side);
        assert_eq!(
            back.missing_rows(side),
            take.schedule.instants[si]
                .iter()
                .filter(|x| x.is_none())
                .count()
        );
        for row in 0..timing.first_row {
            assert!(
                back.sample(side, row).is_none(),
                "{side} row {row} before its start"
            );
        }
        for row in (timing.first_row..back.rows()).step_by(7) {
            let Some(t) = take.schedule.instants[si][row] else {
                assert!(back.sample(side, row).is_none());
                continue;
            };
            let s = back.sample(side, row).unwrap();
            let loads = take.loads(t);
            for c in 0..CELL_COUNT {
                let p = loads.cells_n[si][c] / take.patterns.areas_cm2[c];
                assert!(
                    (s.pressure_n_cm2[c] - p).abs() <= 0.125 + 1e-4,
                    "{side} row {row} cell {c}: {} vs {p}",
                    s.pressure_n_cm2[c]
                );
            }
            let (acc, gyro) = imu_truth(&take.plan, &take.subject, side, t);
            assert!(
                (s.acceleration_g - acc).abs().max_element() <= 0.5 / 2048.0 + 1e-5,
                "{:?} vs {acc:?}",
                s.acceleration_g
            );
            assert!(
                (s.angular_rate_dps - gyro).abs().max_element() <= 0.035 + 1e-4,
                "{:?} vs {gyro:?}",
                s.angular_rate_dps
            );
            checked += 1;
        }
    }
    assert!(checked > 200);
    let _ = Quantity::TotalForce;
}

#[test]
fn insole_reads_one_g_at_rest_and_samples_follow_the_clock_model() {
    let take = take_with(Activity::Idle, 6.0, 13, InsoleNoise::default());
    let export = take.opengo();
    let first_jump = take.plan.jumps[0].start_s;
    for (si, side) in Side::BOTH.into_iter().enumerate() {
        let clock = take.schedule.timing(side).clock;
        let mut sum = 0.0;
        let mut n = 0;
        for row in 0..export.rows() {
            let Some(t) = take.schedule.instants[si][row] else {
                continue;
            };
            // Each sample is taken at its row time through the insole's clock,
            // give or take the jitter (1.5 ms std; 6 std bound).
            assert!((t - clock.to_suit(export.time_s[row])).abs() < 0.009);
            if t < first_jump - 0.2 {
                sum += f64::from(export.sample(side, row).unwrap().acceleration_g.length());
                n += 1;
            }
        }
        assert!(n > 50, "{side}: only {n} quiet rows");
        let mean = sum / n as f64;
        // Biases of about 0.01 g per axis, noise averaged out.
        assert!((mean - 1.0).abs() < 0.04, "{side}: {mean} g at rest");
    }
}

#[test]
fn truth_records_jumps_and_flight() {
    let take = take_with(Activity::Walk, 10.0, 14, InsoleNoise::default());
    assert_eq!(take.plan.jumps.len(), 2);
    let (a0, a1) = take.plan.activity_s;
    let [j0, j1] = [&take.plan.jumps[0], &take.plan.jumps[1]];
    assert!(j0.landing_s < a0 && a1 < j1.start_s && j1.end_s < take.duration_s());
    let frames = take.truth_frames();
    for j in [j0, j1] {
        // In flight nothing touches the ground.
        for f in frames
            .iter()
            .filter(|f| f.time_s > j.takeoff_s + 0.01 && f.time_s < j.landing_s - 0.01)
        {
            assert_eq!(f.force_bw, [0.0, 0.0]);
            assert_eq!(f.contact, [[false; 2]; 2]);
        }
        let flight = j.landing_s - j.takeoff_s;
        assert!((0.25..0.45).contains(&flight), "{flight} s of flight");
    }
    // Walking: each foot in contact about 60 % of the time, single-foot peaks of
    // 1.0-1.5 body weights.
    let walking: Vec<_> = frames.iter().filter(|f| f.activity).collect();
    for side in 0..2 {
        let on = walking
            .iter()
            .filter(|f| f.contact[side][0] || f.contact[side][1])
            .count() as f64
            / walking.len() as f64;
        assert!((0.5..0.75).contains(&on), "contact ratio {on}");
        let peak = walking.iter().map(|f| f.force_bw[side]).fold(0.0, f32::max);
        assert!((1.0..1.5).contains(&peak), "walking peak {peak} BW");
    }
}

#[test]
fn centre_of_pressure_rolls_from_heel_to_toes() {
    let take = take_with(Activity::Walk, 10.0, 15, InsoleNoise::default());
    let (a0, a1) = take.plan.activity_s;
    let mut rolled = 0;
    for side in Side::BOTH {
        for st in take.plan.stances(side) {
            // Steady steps: heel strike and toe-off, well inside the activity.
            if st.t_on < a0 + 1.5 || st.t_off > a1 - 1.5 || st.pitch_on_rad <= 0.0 {
                continue;
            }
            let d = st.t_off - st.t_on;
            let si = if side == Side::Left { 0 } else { 1 };
            let cop = |f: f64| take.loads(st.t_on + f * d).cop(si).x;
            // Normalised insole frame: heel cells near -0.4, toes near +0.4.
            assert!(cop(0.05) < -0.3, "{side} early stance COP {}", cop(0.05));
            assert!(
                cop(0.5) > cop(0.05) && cop(0.95) > cop(0.5),
                "not rolling forward"
            );
            assert!(cop(0.95) > 0.2, "{side} late stance COP {}", cop(0.95));
            rolled += 1;
        }
    }
    assert!(rolled >= 6, "{rolled} steady steps");
}

#[test]
fn same_seed_same_bytes_other_seed_other_takes() {
    let write = |seed: u64, jobs: usize| {
        let dir = tempfile::tempdir().unwrap();
        let mut cfg = SessionConfig::new(1, vec![Activity::Walk, Activity::Hop], 6.0, seed);
        cfg.clock = ClockConfig::default();
        simulate_session(&cfg, dir.path(), jobs, &mut |_| {}).unwrap();
        let read = |p: &str| std::fs::read(dir.path().join(p)).unwrap();
        [
            read("subjects.csv"),
            read("S1/xsens.mvnx/walk_1.mvnx"),
            read("S1/moticon.txt/walk_1.txt"),
            read("S1/truth/walk_1.json"),
            read("S1/truth/walk_1.csv"),
            read("S1/xsens.mvnx/hop_1.mvnx"),
        ]
    };
    // One thread or two: the same bytes.
    let a = write(5, 1);
    let b = write(5, 2);
    let c = write(6, 2);
    for i in 0..a.len() {
        assert!(
            a[i] == b[i],
            "file {i} differs between two runs of one seed"
        );
        assert!(a[i] != c[i], "file {i} is the same for two seeds");
    }
}
