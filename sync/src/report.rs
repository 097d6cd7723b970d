//! The alignment report's text form, as `underfoot sync` prints it: the
//! method and quality, each insole's clock model and what it rests on, the
//! suit's jumps, the activity kept, the insoles' missing spans and the notes.

use std::fmt;

use crate::SyncReport;

impl fmt::Display for SyncReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(
            f,
            "take {} aligned by {} (quality {:.2}, {}{})",
            self.take,
            self.method,
            self.quality,
            if self.good { "good" } else { "check it" },
            self.suit_acceleration
                .map(|s| format!("; suit force from {s}"))
                .unwrap_or_default()
        )?;
        for (name, fit) in [
            ("left insole", &self.left_insole),
            ("right insole", &self.right_insole),
        ] {
            writeln!(
                f,
                "  {name:12}  t_suit = t_insole * (1 {:+.2e}) {:+.4} s   ({:+.1} ppm; from {}: {} jumps, {} windows{}{})",
                fit.model.drift_ppm * 1e-6,
                fit.model.offset_s,
                fit.model.drift_ppm,
                fit.source,
                fit.jumps_used,
                fit.windows_used,
                fit.expected_error_ms
                    .map(|e| format!(
                        "; expected error {e:.2} ms, residual {:.2} ms",
                        fit.residual_ms
                    ))
                    .unwrap_or_default(),
                fit.imu_lag_ms
                    .map(|l| format!("; IMU {l:+.1} ms behind the pressures"))
                    .unwrap_or_default()
            )?;
        }
        for j in &self.jumps.suit {
            writeln!(
                f,
                "  jump (suit)   takeoff {:.3} s, landing {:.3} s, quality {:.2}",
                j.takeoff_s, j.landing_s, j.quality
            )?;
        }
        writeln!(
            f,
            "  activity      {:.2}-{:.2} s on the suit clock: {} frames at 100 Hz",
            self.activity.start_s, self.activity.stop_s, self.frames
        )?;
        for m in &self.missing {
            writeln!(
                f,
                "  missing       {} insole {:.2}-{:.2} s ({} frames)",
                m.side, m.start_s, m.stop_s, m.frames
            )?;
        }
        if !self.rejected.is_empty() {
            let which: Vec<String> = self
                .rejected
                .iter()
                .map(|r| {
                    format!(
                        "{} {:.3} s (suit {:.3} s, {:+.1} ms)",
                        r.device, r.device_s, r.suit_s, r.miss_ms
                    )
                })
                .collect();
            writeln!(
                f,
                "  rejected      {} jump anchor(s) off the clock the others agree on: {}",
                self.rejected.len(),
                which.join(", ")
            )?;
        }
        for n in &self.notes {
            writeln!(f, "  note          {n}")?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use underfoot_sim::Activity;

    use crate::clock::ClockSource;
    use crate::force::AccelerationSource;
    use crate::simulated::simulated;
    use crate::{
        ClockModel, JumpEvent, MissingSpan, RejectedAnchor, SyncOptions, TimeSpan, sync_take,
    };

    #[test]
    fn a_detected_alignment_reads_as_underfoot_sync_prints_it() {
        let (_, motion, insoles) = simulated(Activity::Walk, 20.0, 3);
        let mut r = sync_take(
            "walk",
            &motion,
            [&insoles[0], &insoles[1]],
            &SyncOptions::default(),
        )
        .expect("the simulated take aligns")
        .report;
        assert_eq!(r.method, "detected");
        // Known values in every printed field, so that the whole text is fixed.
        r.quality = 0.87;
        r.good = true;
        r.suit_acceleration = Some(AccelerationSource::CentreOfMass);
        for (fit, offset_s) in [(&mut r.left_insole, 1.25), (&mut r.right_insole, -0.5)] {
            fit.model = ClockModel {
                offset_s,
                drift_ppm: 12.5,
            };
            fit.source = ClockSource::Jumps;
            fit.jumps_used = 2;
            fit.windows_used = 0;
            fit.expected_error_ms = Some(0.5);
            fit.residual_ms = 0.25;
            fit.imu_lag_ms = None;
        }
        r.right_insole.source = ClockSource::WholeTake;
        r.right_insole.windows_used = 7;
        r.right_insole.expected_error_ms = None;
        r.right_insole.imu_lag_ms = Some(-3.3);
        r.jumps.suit = vec![JumpEvent {
            takeoff_s: 1.5,
            landing_s: 1.875,
            quality: 0.5,
        }];
        r.activity = TimeSpan {
            start_s: 2.5,
            stop_s: 20.25,
        };
        r.frames = 1776;
        r.missing = vec![MissingSpan {
            side: "left".into(),
            start_s: 4.0,
            stop_s: 4.25,
            frames: 25,
        }];
        r.rejected = vec![RejectedAnchor {
            device: "insoles".into(),
            device_s: 29.15,
            suit_s: 28.658,
            miss_ms: 70.24,
        }];
        r.notes = vec!["one note".into()];
        assert_eq!(
            r.to_string(),
            "take walk aligned by detected (quality 0.87, good; suit force from centre-of-mass)\n\
             \x20 left insole   t_suit = t_insole * (1 +1.25e-5) +1.2500 s   (+12.5 ppm; from jumps: 2 jumps, 0 windows; expected error 0.50 ms, residual 0.25 ms)\n\
             \x20 right insole  t_suit = t_insole * (1 +1.25e-5) -0.5000 s   (+12.5 ppm; from whole-take: 2 jumps, 7 windows; IMU -3.3 ms behind the pressures)\n\
             \x20 jump (suit)   takeoff 1.500 s, landing 1.875 s, quality 0.50\n\
             \x20 activity      2.50-20.25 s on the suit clock: 1776 frames at 100 Hz\n\
             \x20 missing       left insole 4.00-4.25 s (25 frames)\n\
             \x20 rejected      1 jump anchor(s) off the clock the others agree on: insoles 29.150 s (suit 28.658 s, +70.2 ms)\n\
             \x20 note          one note\n"
        );
        r.good = false;
        r.suit_acceleration = None;
        assert!(
            r.to_string()
                .starts_with("take walk aligned by detected (quality 0.87, check it)\n")
        );
    }
}
