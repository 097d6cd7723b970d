//! The stages' lines, as `underfoot demo` prints them when each completes:
//! the simulated cohort, the take recorded live, the dataset built and the
//! cleaned take.

use std::fmt;

use crate::stages::{Built, Cleaned, Recorded, Simulated};

/// Subjects, activities, minutes recorded and the wall-clock seconds.
impl fmt::Display for Simulated {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "  simulated {} subjects x {} activities: {:.1} min recorded in {:.1} s",
            self.subjects,
            self.activities,
            self.recorded_s / 60.0,
            self.seconds
        )
    }
}

/// The live take: its bytes, what was lost (and how much of it the
/// simulated app never sent), the jumps confirmed, the seconds.
impl fmt::Display for Recorded {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let live = &self.take;
        let lost: u64 = live.entry.devices.iter().map(|d| d.lost).sum();
        write!(
            f,
            "  recorded  {} of {} live on loopback (MVN + OpenGo UDP): {} bytes of MCAP, {lost} lost ({} time stamps the simulated app skipped), {} sync jumps confirmed, exported in {:.1} s",
            live.entry.name,
            live.export.subject,
            live.bytes,
            live.skipped_by_app,
            live.jumps_confirmed,
            self.seconds
        )
    }
}

/// The dataset's folder, takes and minutes at 100 Hz, and the seconds.
impl fmt::Display for Built {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "  dataset   {}: {} takes, {:.1} min at 100 Hz, built in {:.1} s",
            self.dataset.display(),
            self.reports.len(),
            self.frames as f64 / 6000.0,
            self.seconds
        )
    }
}

/// The take's footskate before and after, wobbled and as recorded (m/s;
/// NaN where nothing was in contact).
impl fmt::Display for Cleaned {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let d = &self.cleanup;
        write!(
            f,
            "  cleanup   {}/{}: footskate {:.3} -> {:.3} m/s (wobbled), {:.3} -> {:.3} m/s (as recorded), in {:.1} s",
            d.subject,
            d.take,
            d.wobbled.footskate_before_m_s.unwrap_or(f64::NAN),
            d.wobbled.footskate_after_m_s.unwrap_or(f64::NAN),
            d.as_recorded.footskate_before_m_s.unwrap_or(f64::NAN),
            d.as_recorded.footskate_after_m_s.unwrap_or(f64::NAN),
            self.seconds
        )
    }
}

#[cfg(test)]
mod tests {
    use underfoot_dataset::build::{Outcome, TakeReport};
    use underfoot_models::cleanup::CleanupReport;
    use underfoot_models::footskate::FootHeights;
    use underfoot_sim::session::SessionSummary;

    use super::*;
    use crate::cleanup::DemoCleanup;
    use crate::live::LiveTake;

    #[test]
    fn the_simulation_and_the_build_say_their_size_and_time() {
        let s = Simulated {
            raw: "demo-out/raw".into(),
            subjects: 4,
            activities: 7,
            summary: SessionSummary::default(),
            recorded_s: 1530.0,
            seconds: 12.34,
        };
        assert_eq!(
            s.to_string(),
            "  simulated 4 subjects x 7 activities: 25.5 min recorded in 12.3 s"
        );
        let take = |t: &str| TakeReport {
            subject: "S1".into(),
            take: t.into(),
            path: String::new(),
            outcome: Outcome::Built { frames: 6000 },
            warnings: Vec::new(),
        };
        let b = Built {
            dataset: "demo-out/dataset".into(),
            reports: vec![take("walk"), take("run")],
            frames: 12_600,
            seconds: 3.04,
        };
        assert_eq!(
            b.to_string(),
            "  dataset   demo-out/dataset: 2 takes, 2.1 min at 100 Hz, built in 3.0 s"
        );
    }

    fn report(before: Option<f64>, after: Option<f64>) -> CleanupReport {
        CleanupReport {
            footskate_before_m_s: before,
            footskate_after_m_s: after,
            ..CleanupReport::nothing_done(FootHeights::regressed(0.2))
        }
    }

    #[test]
    fn the_cleanup_says_both_motions_before_and_after() {
        let c = Cleaned {
            cleanup: DemoCleanup {
                subject: "S3".into(),
                take: "walk_1".into(),
                frames: 500,
                as_recorded: report(Some(0.0123), None),
                wobbled: report(Some(0.2), Some(0.05)),
                wobbled_ik_only: report(None, None),
            },
            seconds: 9.87,
        };
        assert_eq!(
            c.to_string(),
            "  cleanup   S3/walk_1: footskate 0.200 -> 0.050 m/s (wobbled), 0.012 -> NaN m/s (as recorded), in 9.9 s"
        );
    }

    #[test]
    fn the_live_take_sums_what_its_devices_lost() {
        use underfoot_acquisition::export::ExportSummary;
        use underfoot_acquisition::manifest::{DeviceEntry, TakeEntry, TakeStatus};
        let mut suit = DeviceEntry::new("suit", "mvn");
        suit.lost = 2;
        let mut insoles = DeviceEntry::new("insoles", "opengo");
        insoles.lost = 5;
        let r = Recorded {
            take: LiveTake {
                entry: TakeEntry {
                    name: "walk_1".into(),
                    file: "walk_1.mcap".into(),
                    start_utc: String::new(),
                    stop_utc: None,
                    status: TakeStatus::Complete,
                    subject: None,
                    devices: vec![suit, insoles],
                    jumps: Vec::new(),
                    notes: Vec::new(),
                },
                export: ExportSummary {
                    take: "walk_1".into(),
                    subject: "S2".into(),
                    mvnx: "a.mvnx".into(),
                    opengo: "a.txt".into(),
                    subjects_csv: "subjects.csv".into(),
                    suit_device: "suit".into(),
                    suit_frames: 0,
                    suit_frames_missing: 0,
                    suit_rate_hz: 240.0,
                    suit_malformed: 0,
                    suit_duplicates: 0,
                    suit_calibrated: true,
                    insole_devices: Vec::new(),
                    insole_rows: 0,
                    insole_rows_per_side: [0, 0],
                    insole_rows_missing: [0, 0],
                    insole_malformed: 0,
                    insole_duplicates: 0,
                    notes: Vec::new(),
                },
                session: "live".into(),
                bytes: 4096,
                latency_p99_ms: None,
                jumps_confirmed: 2,
                skipped_by_app: 4,
            },
            seconds: 6.02,
        };
        assert_eq!(
            r.to_string(),
            "  recorded  walk_1 of S2 live on loopback (MVN + OpenGo UDP): 4096 bytes of MCAP, 7 lost (4 time stamps the simulated app skipped), 2 sync jumps confirmed, exported in 6.0 s"
        );
    }
}
