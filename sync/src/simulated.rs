//! Inputs for the unit tests: simulated takes read back through their files'
//! bytes, and small synthetic insole tracks.

use glam::Vec3;
use underfoot_drivers::{CELL_COUNT, Side};
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};

use crate::force::{AccelerationSource, SuitForce};
use crate::track::{InsoleTrack, MotionTrack, read_take};

/// A simulated take of `seconds` of `activity` between its sync jumps.
pub(crate) fn simulated(
    activity: Activity,
    seconds: f64,
    seed: u64,
) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    let subject = &session_subjects(1, seed)[0];
    let take = Take::new(
        subject,
        activity.name(),
        &TakeConfig::new(activity, seconds),
        seed,
    );
    let (mvnx, text) = take.file_bytes().expect("the take renders");
    let (motion, insoles) =
        read_take(&mvnx[..], "take.mvnx", &text[..], "take.txt").expect("its files read back");
    (take, motion, insoles)
}

/// An insole track at 100 Hz from `t0_s` with the given total force per row
/// (N), every row present, no angular rate.
pub(crate) fn track(side: Side, t0_s: f64, force_n: &[f32]) -> InsoleTrack {
    let n = force_n.len();
    InsoleTrack {
        source: "test.txt".into(),
        side,
        time_s: (0..n).map(|i| t0_s + i as f64 * 0.01).collect(),
        present: vec![true; n],
        filled: vec![false; n],
        pressure_n_cm2: vec![[0.0; CELL_COUNT]; n],
        acceleration_g: vec![Vec3::new(0.0, 0.0, 1.0); n],
        angular_rate_dps: vec![Vec3::ZERO; n],
        total_force_n: force_n.to_vec(),
        cop: vec![[0.0, 0.0]; n],
    }
}

/// A suit force of one body weight over ten frames at 240 Hz from 0 s, for
/// tests whose insoles are all that matters.
pub(crate) fn standing_suit() -> SuitForce {
    SuitForce {
        t0_s: 0.0,
        rate_hz: 240.0,
        values: vec![1.0; 10],
        valid: vec![true; 10],
        source: AccelerationSource::CentreOfMass,
        sigma_s: 0.015,
    }
}
