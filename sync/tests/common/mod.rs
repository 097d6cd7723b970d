//! Simulated takes read back through the real files, for the sync's tests.

use underfoot_sim::session::session_subjects;
use underfoot_sim::{Activity, Take, TakeConfig};
use underfoot_sync::{InsoleTrack, MotionTrack, read_take};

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
    let (mvnx, text) = take.file_bytes().unwrap();
    let (motion, insoles) = read_take(&mvnx[..], "take.mvnx", &text[..], "take.txt").unwrap();
    (take, motion, insoles)
}
