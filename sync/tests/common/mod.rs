//! Simulated takes read back through the real files, for the sync's tests.

use underfoot_drivers::opengo::{Decimals, ReadOptions, read_opengo_from, write_opengo_to};
use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{InsoleTrack, MotionTrack};

/// Simulates a take and reads it back from its files' bytes.
#[allow(dead_code)]
pub fn simulated(
    activity: Activity,
    seconds: f64,
    seed: u64,
) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    simulated_with(TakeConfig::new(activity, seconds), seed)
}

#[allow(dead_code)]
pub fn simulated_with(cfg: TakeConfig, seed: u64) -> (Take, MotionTrack, [InsoleTrack; 2]) {
    let activity = cfg.activity;
    let subject = &session_subjects(4, seed / 7)[(seed % 4) as usize];
    let take = Take::new(subject, activity.name(), &cfg, seed);
    let bytes = take.write_mvnx(Vec::new()).unwrap();
    let motion = MotionTrack::read(&bytes[..], "take.mvnx").unwrap();
    let mut text = Vec::new();
    write_opengo_to(&mut text, &take.opengo(), Decimals::Moticon).unwrap();
    let export = read_opengo_from(&text[..], "take.txt", &ReadOptions::default()).unwrap();
    let insoles = InsoleTrack::pair("take.txt", &export).unwrap();
    (take, motion, insoles)
}
