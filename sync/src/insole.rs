//! One insole as the sync sees it: its force low-passed as the suit's, and
//! its own flights, on its own clock.

use crate::detect;
use crate::force::{self, SuitForce};
use crate::track::InsoleTrack;

/// One insole's forces and events, on its own clock.
pub(crate) struct Insole<'a> {
    pub(crate) name: &'static str,
    pub(crate) track: &'a InsoleTrack,
    /// Total force per row, low-passed as the suit's (N, NaN where missing):
    /// for matching, only where the kernel had all its rows (a gap next to an
    /// edge would shift it); `detect_force` reads across short gaps.
    pub(crate) force: Vec<f32>,
    pub(crate) detect_force: Vec<f32>,
    /// Its own flights: its force below [`detect::FLIGHT_G`] of half the
    /// insoles' summed standing load.
    pub(crate) flights: Vec<detect::Flight>,
}

impl<'a> Insole<'a> {
    /// The insole's forces, low-passed with the suit's kernel width; its
    /// flights are found once the insoles' summed load level is known.
    pub(crate) fn new(track: &'a InsoleTrack, suit: &SuitForce) -> Insole<'a> {
        let raw = force::insole_force(track);
        let low = |coverage| force::lowpass_rows(&track.time_s, &raw, suit.sigma_s, coverage);
        Insole {
            name: if track.side == underfoot_drivers::Side::Left {
                "left insole"
            } else {
                "right insole"
            },
            track,
            force: low(0.98),
            detect_force: low(0.5),
            flights: Vec::new(),
        }
    }
}

#[cfg(test)]
mod tests {
    use underfoot_drivers::Side;

    use super::*;
    use crate::simulated::{standing_suit, track};

    #[test]
    fn an_insole_keeps_its_level_and_leaves_missing_rows_out_of_matching() {
        let mut force = vec![600.0f32; 300];
        let mut t = track(Side::Right, 2.0, &force);
        t.present[150] = false;
        force[150] = f32::NAN;
        let suit = standing_suit();
        let d = Insole::new(&t, &suit);
        assert_eq!(d.name, "right insole");
        assert_eq!((d.force.len(), d.detect_force.len()), (300, 300));
        // A constant force stays constant through the low-pass (f32 sums).
        assert!((d.force[100] - 600.0).abs() < 1e-3);
        // One missing row: detection reads across it, matching does not.
        assert!((d.detect_force[150] - 600.0).abs() < 1e-3);
        assert!(d.force[150].is_nan());
        assert!(d.flights.is_empty(), "flights come with the summed load");
    }
}
