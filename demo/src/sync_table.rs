//! The report's table of every take's sync, against the simulator's truth
//! where the take has one.

use std::path::Path;

use underfoot_dataset::take_metadata::{self, StoredClock, StoredSync};
use underfoot_drivers::Side;
use underfoot_sim::SyncTruth;

use crate::DemoError;

/// A table of every take's sync: method, quality, clock models, and the clock
/// error at mid-take by the simulator's check ([`SyncTruth::clock_errors`]),
/// where the take has a truth (the live take has none).
pub fn sync_section(
    raw: &Path,
    dataset: &Path,
    reports: &[underfoot_dataset::build::TakeReport],
) -> Result<String, DemoError> {
    let mut md = String::from(
        "\n## Sync of every take\n\nThe error at mid-take is the estimated minus the true suit time midway between the first jump's landing and the last jump's takeoff.\n\n| subject | take | method | quality | left offset (s) | left drift (ppm) | right offset (s) | right drift (ppm) | left error mid-take (ms) | right error mid-take (ms) |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in reports {
        let path = dataset.join(&r.path);
        let sync = take_metadata::read(&path)
            .map_err(|source| DemoError::SyncMetadata {
                path,
                source: Box::new(source),
            })?
            .sync;
        let truth_path = raw.join(&r.subject).join(format!("truth/{}.json", r.take));
        let truth = if truth_path.exists() {
            Some(
                SyncTruth::read(&truth_path).map_err(|source| DemoError::SyncTruth {
                    path: truth_path,
                    source: Box::new(source),
                })?,
            )
        } else {
            None
        };
        md.push_str(&sync_row(&r.subject, &r.take, &sync, truth.as_ref()));
    }
    Ok(md)
}

/// One take's row of [`sync_section`].
fn sync_row(subject: &str, take: &str, sync: &StoredSync, truth: Option<&SyncTruth>) -> String {
    let error_ms = |side: Side, c: &StoredClock| match truth {
        Some(t) => format!(
            "{:+.3}",
            t.clock_errors(side, c.offset_s, c.drift_ppm).timing_ms[MID_TAKE]
        ),
        None => "–".into(),
    };
    let (l, r) = (&sync.left_insole, &sync.right_insole);
    format!(
        "| {subject} | {take} | {} | {:.2} | {:+.4} | {:+.1} | {:+.4} | {:+.1} | {} | {} |\n",
        sync.method,
        sync.quality,
        l.offset_s,
        l.drift_ppm,
        r.offset_s,
        r.drift_ppm,
        error_ms(Side::Left, l),
        error_ms(Side::Right, r),
    )
}

/// The index of mid-take in [`ClockErrors::timing_ms`](underfoot_sim::ClockErrors).
const MID_TAKE: usize = 2;

#[cfg(test)]
mod tests {
    use underfoot_dataset::build::{BuildOptions, build};
    use underfoot_sim::session::{session_subjects, take_names, take_seed};
    use underfoot_sim::{Activity, SessionConfig, Take, simulate_session};

    use super::*;

    /// The table's clocks are the take metadata's, and its errors are the
    /// simulator's check of the very takes that were simulated (rebuilt from
    /// their seeds, not read from the truth files); a take without a truth
    /// file shows none.
    #[test]
    fn the_sync_table_shows_the_typed_check_of_each_take() {
        let dir = tempfile::tempdir().unwrap();
        let (raw, dataset) = (dir.path().join("raw"), dir.path().join("dataset"));
        let session = SessionConfig::new(1, vec![Activity::Walk, Activity::Idle], 6.0, 11);
        simulate_session(&session, &raw, 1, &mut |_| {}).unwrap();
        let reports = build(&raw, &dataset, &BuildOptions::default(), &mut |_, _, _| {}).unwrap();
        assert_eq!(reports.len(), 2);
        // The idle take loses its truth, as the live take has none.
        std::fs::remove_file(raw.join("S1/truth/idle_1.json")).unwrap();
        let md = sync_section(&raw, &dataset, &reports).unwrap();
        let rows: Vec<Vec<&str>> = md
            .lines()
            .filter(|l| l.starts_with("| S1 "))
            .map(|l| l.split('|').map(str::trim).collect())
            .collect();
        assert_eq!(rows.len(), 2, "{md}");
        let subject = &session_subjects(1, 11)[0];
        for (ti, name) in take_names(&session.activities).iter().enumerate() {
            let activity = session.activities[ti];
            let take = Take::new(
                subject,
                name,
                &session.take_config(activity),
                take_seed(11, 0, ti),
            );
            let report = reports.iter().find(|r| &r.take == name).unwrap();
            let sync = take_metadata::read(&dataset.join(&report.path))
                .unwrap()
                .sync;
            let row = rows.iter().find(|r| r[2] == name).unwrap();
            assert_eq!(row[3], sync.method);
            assert_eq!(row[5], format!("{:+.4}", sync.left_insole.offset_s));
            assert_eq!(row[8], format!("{:+.1}", sync.right_insole.drift_ppm));
            for (side, clock, column) in [
                (Side::Left, sync.left_insole, 9),
                (Side::Right, sync.right_insole, 10),
            ] {
                let e = take.clock_errors(side, clock.offset_s, clock.drift_ppm);
                if activity == Activity::Idle {
                    assert_eq!(row[column], "–");
                } else {
                    assert_eq!(row[column], format!("{:+.3}", e.timing_ms[MID_TAKE]));
                }
                // A detected sync within the sync's bounds (a few ms).
                assert!(e.timing_ms[MID_TAKE].abs() < 5.0, "{name} {side:?}: {e:?}");
            }
        }
    }
}
