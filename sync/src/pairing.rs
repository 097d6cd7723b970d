//! Jump pairing: the flights of the suit's centre of mass and of both insoles'
//! summed load, paired across the devices' unrelated clocks.

use crate::consensus::{self, Point, RejectedAnchor};
use crate::detect::{self, JumpEvent};
use crate::error::SyncError;
use crate::force::{self, SuitForce};
use crate::insole::Insole;
use crate::track::MotionTrack;

/// A jump seen by the suit and by the insoles, each on its own clock.
pub(crate) type JumpPair = (JumpEvent, JumpEvent);

/// How far a pair's flight centres may lie from the clock the other pairs
/// agree on, seconds: the flights' edges are found within a couple of 100 Hz
/// rows, and a neighbouring hop is 0.3 s away or more.
pub(crate) const PAIR_TOLERANCE_S: f64 = 0.03;

/// The jumps both devices saw, paired.
pub(crate) struct Paired {
    /// In time order, those that agree on one clock.
    pub(crate) matched: Vec<JumpPair>,
    /// Sync jumps each side found (suit, insoles).
    pub(crate) counts: [usize; 2],
    /// Pairs left out: off the clock the others agree on.
    pub(crate) rejected: Vec<RejectedAnchor>,
    /// The suit's own sync jumps (its first and last framed by quiet
    /// standing), which the activity lies between whichever pairs held.
    pub(crate) suit_sync: Vec<JumpEvent>,
}

/// The jumps both the suit and the insoles saw, paired across devices in time
/// order and kept where they agree on one clock, with the number of sync
/// jumps each side found; fills each insole's own flights.
pub(crate) fn paired_jumps(
    take: &str,
    motion: &MotionTrack,
    suit: &SuitForce,
    devices: &mut [Insole<'_>; 2],
) -> Result<Paired, SyncError> {
    let (suit_t, suit_s) = suit.series();
    let suit_all = detect::body_jumps(&suit_t, &suit_s);
    let describe_suit = || {
        detect::describe_body(
            &format!("centre-of-mass force (from {})", suit.source),
            &suit_t,
            &suit_s,
            &suit_all,
        )
    };
    if detect::sync_jumps(&suit_all).is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("suit ({})", motion.source),
            seen: describe_suit(),
        });
    }
    let (insole_s, level) = summed_load(take, devices)?;
    let insole_t = &devices[0].track.time_s;
    let insole_all = detect::body_jumps(insole_t, &insole_s);
    if detect::sync_jumps(&insole_all).is_empty() {
        return Err(SyncError::NoJump {
            take: take.to_string(),
            device: format!("insoles ({})", devices[0].track.source),
            seen: detect::describe_body("both insoles' load", insole_t, &insole_s, &insole_all),
        });
    }
    for d in devices.iter_mut() {
        let own: Vec<f32> = d.detect_force.iter().map(|f| f / (0.5 * level)).collect();
        d.flights = detect::flights(&d.track.time_s, &own);
    }
    // Hops and an activity's own jumps are flights too: the sync jumps are the
    // ones with quiet standing around them, and only where none of those pair
    // up are the others tried.
    let quiet = |all: &[JumpEvent]| -> Vec<JumpEvent> {
        all.iter().copied().filter(|j| j.quality > 0.2).collect()
    };
    let mut matched = match_jumps(&quiet(&suit_all), &quiet(&insole_all));
    if matched.is_empty() {
        matched = match_jumps(&suit_all, &insole_all);
    }
    if matched.is_empty() {
        return Err(SyncError::Disagree {
            take: take.to_string(),
            device: "insoles".into(),
            seen: format!(
                "no jump of the suit ({}) matches one of the insoles ({}) in flight time",
                describe_suit(),
                detect::describe_body("both insoles' load", insole_t, &insole_s, &insole_all)
            ),
        });
    }
    let counts = [
        detect::sync_jumps(&suit_all).len(),
        detect::sync_jumps(&insole_all).len(),
    ];
    let suit_sync = detect::sync_jumps(&suit_all);
    let (matched, rejected) = consistent_pairs(take, &matched, &suit_sync)?;
    Ok(Paired {
        matched,
        counts,
        rejected,
        suit_sync,
    })
}

/// The pairs that agree on one clock (flight centres within
/// [`PAIR_TOLERANCE_S`]), in time order, and those left out; a pair at one
/// of the suit's sync jumps outweighs all the others together.
pub(crate) fn consistent_pairs(
    take: &str,
    matched: &[JumpPair],
    suit_sync: &[JumpEvent],
) -> Result<(Vec<JumpPair>, Vec<RejectedAnchor>), SyncError> {
    let points: Vec<Point> = matched
        .iter()
        .map(|(s, i)| Point {
            device_s: i.centre_s(),
            suit_s: s.centre_s(),
            tolerance_s: PAIR_TOLERANCE_S,
            weight: if suit_sync.contains(s) {
                matched.len() as f64
            } else {
                1.0
            },
        })
        .collect();
    match consensus::consistent(take, "insoles", &points)? {
        Some(c) => Ok((
            c.inliers.iter().map(|&k| matched[k]).collect(),
            consensus::rejected("insoles", &points, &c),
        )),
        None => Ok((Vec::new(), Vec::new())),
    }
}

/// Both insoles' load per export row in multiples of its standing level, and
/// the level (N): a jump's flight is where both feet are unloaded at once.
pub(crate) fn summed_load(
    take: &str,
    devices: &[Insole<'_>; 2],
) -> Result<(Vec<f32>, f32), SyncError> {
    let total: Vec<f32> = devices[0]
        .detect_force
        .iter()
        .zip(&devices[1].detect_force)
        .map(|(a, b)| a + b)
        .collect();
    let level = force::load_level(&total).ok_or_else(|| SyncError::NoJump {
        take: take.to_string(),
        device: format!("insoles ({})", devices[0].track.source),
        seen: "the insoles never carry a load together".into(),
    })?;
    Ok((total.iter().map(|f| f / level).collect(), level))
}

/// Pairs the suit's jumps with the insoles': the clock offset under which the
/// most jumps coincide (centres within 0.1 s, flights within 60 ms) wins, so a
/// jump one device missed (a gap mid-flight, a late start) cannot shift the
/// pairing. Returns the matched pairs in time order.
pub(crate) fn match_jumps(suit: &[JumpEvent], insoles: &[JumpEvent]) -> Vec<JumpPair> {
    let mut best: Vec<JumpPair> = Vec::new();
    let mut best_score = f64::NEG_INFINITY;
    for s in suit {
        for i in insoles {
            let offset = s.centre_s() - i.centre_s();
            let mut pairs = Vec::new();
            for s2 in suit {
                let hit = insoles
                    .iter()
                    .filter(|i2| (s2.centre_s() - i2.centre_s() - offset).abs() < 0.1)
                    .filter(|i2| (s2.flight_s() - i2.flight_s()).abs() < 0.06)
                    .min_by(|a, b| {
                        let d = |x: &JumpEvent| (s2.centre_s() - x.centre_s() - offset).abs();
                        d(a).total_cmp(&d(b))
                    });
                if let Some(i2) = hit {
                    pairs.push((*s2, *i2));
                }
            }
            // More matches first; then better-scored ones; then the smaller offset.
            let quality: f64 = pairs.iter().map(|(a, b)| a.quality.min(b.quality)).sum();
            let score = pairs.len() as f64 * 10.0 + quality - offset.abs() * 1e-3;
            if score > best_score {
                best_score = score;
                best = pairs;
            }
        }
    }
    best.sort_by(|a, b| a.0.takeoff_s.total_cmp(&b.0.takeoff_s));
    best
}

#[cfg(test)]
mod tests {
    use underfoot_drivers::Side;
    use underfoot_sim::Activity;

    use super::*;
    use crate::simulated::{simulated, standing_suit, track};
    use crate::track::InsoleTrack;

    fn jump(takeoff_s: f64, flight_s: f64, quality: f64) -> JumpEvent {
        JumpEvent {
            takeoff_s,
            landing_s: takeoff_s + flight_s,
            quality,
        }
    }

    #[test]
    fn the_offset_that_pairs_most_jumps_wins_even_with_one_missed() {
        // The insoles' clock is 3.2 s behind; they missed the middle jump and
        // saw a short flight of their own.
        let suit = [
            jump(10.0, 0.35, 0.9),
            jump(40.0, 0.30, 0.8),
            jump(70.0, 0.33, 0.9),
        ];
        let insoles = [
            jump(6.802, 0.35, 0.9),
            jump(16.0, 0.1, 0.3),
            jump(66.8, 0.33, 0.9),
        ];
        let pairs = match_jumps(&suit, &insoles);
        assert_eq!(pairs, vec![(suit[0], insoles[0]), (suit[2], insoles[2])]);
        // In time order whatever the input order.
        let reversed = [suit[2], suit[1], suit[0]];
        assert_eq!(match_jumps(&reversed, &insoles), pairs);
    }

    #[test]
    fn flights_more_than_60_ms_apart_do_not_pair() {
        assert!(match_jumps(&[jump(10.0, 0.35, 0.9)], &[jump(6.8, 0.28, 0.9)]).is_empty());
        assert_eq!(
            match_jumps(&[jump(10.0, 0.35, 0.9)], &[jump(6.8, 0.30, 0.9)]).len(),
            1
        );
    }

    fn devices<'a>(tracks: &'a [InsoleTrack; 2], suit: &SuitForce) -> [Insole<'a>; 2] {
        [Insole::new(&tracks[0], suit), Insole::new(&tracks[1], suit)]
    }

    #[test]
    fn the_summed_load_is_in_standing_levels() {
        // 300 N and 400 N standing, both unloaded for 0.4 s.
        let mut left = vec![300.0f32; 500];
        let mut right = vec![400.0f32; 500];
        for i in 200..240 {
            left[i] = 0.0;
            right[i] = 0.0;
        }
        let tracks = [
            track(Side::Left, 0.0, &left),
            track(Side::Right, 0.0, &right),
        ];
        let suit = standing_suit();
        let (load, level) = summed_load("t", &devices(&tracks, &suit)).unwrap();
        assert!((level - 700.0).abs() < 0.01, "{level}");
        assert!((load[100] - 1.0).abs() < 1e-4 && load[220].abs() < 1e-4);
        let empty = [
            track(Side::Left, 0.0, &[0.0; 500]),
            track(Side::Right, 0.0, &[0.0; 500]),
        ];
        assert!(matches!(
            summed_load("t", &devices(&empty, &suit)),
            Err(SyncError::NoJump { .. })
        ));
    }

    #[test]
    fn a_simulated_take_pairs_its_two_sync_jumps() {
        let (take, motion, tracks) = simulated(Activity::Walk, 8.0, 11);
        let suit = SuitForce::new(&motion);
        let mut d = devices(&tracks, &suit);
        let paired = paired_jumps("walk", &motion, &suit, &mut d).unwrap();
        assert_eq!(paired.counts, [2, 2]);
        assert!(paired.rejected.is_empty());
        assert_eq!(paired.suit_sync, [paired.matched[0].0, paired.matched[1].0]);
        let pairs = paired.matched;
        assert_eq!(pairs.len(), 2);
        let clock = take.schedule.timing(Side::Left).clock;
        for ((s, i), truth) in pairs.iter().zip(&take.plan.jumps) {
            // Flight edges are found to within a couple of 100 Hz rows.
            assert!(
                (s.takeoff_s - truth.takeoff_s).abs() < 0.02,
                "{s:?} {truth:?}"
            );
            assert!(
                (s.landing_s - truth.landing_s).abs() < 0.02,
                "{s:?} {truth:?}"
            );
            let i_suit = clock.to_suit(i.centre_s());
            assert!((i_suit - 0.5 * (truth.takeoff_s + truth.landing_s)).abs() < 0.02);
        }
        assert!(
            d.iter().all(|x| x.flights.len() >= 2),
            "each foot's own flights"
        );
    }
}
