//! The UnderPressure activity set and each activity's gait parameters.

use std::fmt;
use std::str::FromStr;

/// An activity of a take. Names are the command line's and the take files'.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Activity {
    WalkSlow,
    Walk,
    WalkFast,
    Run,
    WalkBackward,
    RunBackward,
    RunSideways,
    Hop,
    StairsUp,
    StairsDown,
    Obstacle,
    Idle,
    Sit,
    Crouch,
    /// The sync pattern: in-place double-leg jumps.
    Jump,
}

impl Activity {
    pub const ALL: [Activity; 15] = [
        Activity::WalkSlow,
        Activity::Walk,
        Activity::WalkFast,
        Activity::Run,
        Activity::WalkBackward,
        Activity::RunBackward,
        Activity::RunSideways,
        Activity::Hop,
        Activity::StairsUp,
        Activity::StairsDown,
        Activity::Obstacle,
        Activity::Idle,
        Activity::Sit,
        Activity::Crouch,
        Activity::Jump,
    ];

    pub fn name(self) -> &'static str {
        match self {
            Activity::WalkSlow => "walk-slow",
            Activity::Walk => "walk",
            Activity::WalkFast => "walk-fast",
            Activity::Run => "run",
            Activity::WalkBackward => "walk-backward",
            Activity::RunBackward => "run-backward",
            Activity::RunSideways => "run-sideways",
            Activity::Hop => "hop",
            Activity::StairsUp => "stairs-up",
            Activity::StairsDown => "stairs-down",
            Activity::Obstacle => "obstacle",
            Activity::Idle => "idle",
            Activity::Sit => "sit",
            Activity::Crouch => "crouch",
            Activity::Jump => "jump",
        }
    }

    /// The category of UnderPressure's table of results.
    pub fn category(self) -> &'static str {
        match self {
            Activity::WalkSlow | Activity::Walk | Activity::WalkFast | Activity::WalkBackward => {
                "walking"
            }
            Activity::Run | Activity::RunBackward | Activity::RunSideways => "running",
            Activity::Hop => "hopping",
            Activity::StairsUp | Activity::StairsDown => "stairs",
            Activity::Obstacle => "obstacles",
            Activity::Idle | Activity::Sit | Activity::Crouch => "idle",
            Activity::Jump => "jumping",
        }
    }

    /// Locomotion parameters, or `None` for the activities done on the spot.
    pub fn gait(self) -> Option<Gait> {
        use Direction::*;
        let walk = Gait {
            speed_mps: 1.3,
            cadence_hz: 1.8,
            duty: 0.62,
            direction: Forward,
            pitch_on_rad: 0.35,
            pitch_off_rad: -0.7,
            clearance_m: 0.06,
            sway_m: 0.025,
            bounce_m: 0.02,
            lean_rad: 0.05,
            arm_gain_rad_per_m: 0.9,
            elbow_rad: 0.3,
            terrain: TerrainKind::Flat,
            hop: false,
        };
        let run = Gait {
            speed_mps: 3.0,
            cadence_hz: 2.7,
            duty: 0.36,
            pitch_on_rad: 0.12,
            pitch_off_rad: -0.8,
            clearance_m: 0.12,
            sway_m: 0.01,
            bounce_m: 0.0,
            lean_rad: 0.15,
            arm_gain_rad_per_m: 1.1,
            elbow_rad: 1.5,
            ..walk
        };
        Some(match self {
            Activity::WalkSlow => Gait {
                speed_mps: 0.9,
                cadence_hz: 1.6,
                duty: 0.65,
                pitch_on_rad: 0.28,
                pitch_off_rad: -0.6,
                bounce_m: 0.014,
                ..walk
            },
            Activity::Walk => walk,
            Activity::WalkFast => Gait {
                speed_mps: 1.75,
                cadence_hz: 2.0,
                duty: 0.6,
                pitch_on_rad: 0.4,
                pitch_off_rad: -0.8,
                bounce_m: 0.026,
                lean_rad: 0.08,
                ..walk
            },
            Activity::Run => run,
            Activity::WalkBackward => Gait {
                speed_mps: 0.8,
                cadence_hz: 1.6,
                duty: 0.65,
                direction: Backward,
                pitch_on_rad: -0.3,
                pitch_off_rad: 0.15,
                lean_rad: -0.04,
                bounce_m: 0.015,
                ..walk
            },
            Activity::RunBackward => Gait {
                speed_mps: 1.8,
                cadence_hz: 2.6,
                duty: 0.42,
                direction: Backward,
                pitch_on_rad: -0.25,
                pitch_off_rad: 0.0,
                clearance_m: 0.1,
                lean_rad: -0.08,
                ..run
            },
            Activity::RunSideways => Gait {
                speed_mps: 1.8,
                cadence_hz: 2.6,
                duty: 0.42,
                direction: Left,
                pitch_on_rad: -0.1,
                pitch_off_rad: -0.4,
                clearance_m: 0.08,
                sway_m: 0.0,
                lean_rad: 0.05,
                arm_gain_rad_per_m: 0.3,
                elbow_rad: 0.8,
                ..run
            },
            Activity::Hop => Gait {
                speed_mps: 0.6,
                cadence_hz: 2.0,
                duty: 0.45,
                pitch_on_rad: -0.25,
                pitch_off_rad: -0.6,
                clearance_m: 0.08,
                sway_m: 0.0,
                lean_rad: 0.1,
                arm_gain_rad_per_m: 0.2,
                elbow_rad: 0.9,
                hop: true,
                ..run
            },
            Activity::StairsUp | Activity::StairsDown => Gait {
                speed_mps: 0.0, // set by the tread and the cadence
                cadence_hz: 1.5,
                duty: 0.64,
                pitch_on_rad: if self == Activity::StairsUp {
                    0.05
                } else {
                    -0.2
                },
                pitch_off_rad: -0.4,
                clearance_m: 0.1,
                sway_m: 0.02,
                bounce_m: 0.01,
                lean_rad: if self == Activity::StairsUp {
                    0.15
                } else {
                    0.0
                },
                terrain: TerrainKind::Stairs {
                    rise_m: 0.16,
                    up: self == Activity::StairsUp,
                },
                ..walk
            },
            Activity::Obstacle => Gait {
                speed_mps: 1.05,
                cadence_hz: 1.6,
                duty: 0.64,
                terrain: TerrainKind::Obstacles {
                    height_m: 0.2,
                    depth_m: 0.1,
                    every_steps: 6,
                },
                ..walk
            },
            Activity::Idle | Activity::Sit | Activity::Crouch | Activity::Jump => return None,
        })
    }
}

impl fmt::Display for Activity {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[derive(Debug, thiserror::Error, PartialEq)]
#[error("unknown activity {0:?}; known: {known}", known = Activity::ALL.map(Activity::name).join(", "))]
pub struct UnknownActivity(pub String);

/// Why a list of activities was refused.
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum ActivityListError {
    #[error(transparent)]
    Unknown(#[from] UnknownActivity),
    #[error("no activity given")]
    Empty,
}

impl Activity {
    /// The activities the sync's accuracy is measured over, in the order its
    /// runs take them (the tests over the first 6 or 7, `bench sync` over all 8).
    pub const SYNC_ROTATION: [Activity; 8] = [
        Activity::Walk,
        Activity::Run,
        Activity::Idle,
        Activity::Hop,
        Activity::StairsUp,
        Activity::Jump,
        Activity::Sit,
        Activity::RunSideways,
    ];

    /// The activity of take `i` of a run that turns over the first `n` of
    /// [`Activity::SYNC_ROTATION`] (`n` taken within 1..=8).
    pub fn sync_rotation(i: u64, n: usize) -> Activity {
        let n = n.clamp(1, Activity::SYNC_ROTATION.len());
        Activity::SYNC_ROTATION[(i % n as u64) as usize]
    }

    /// Activities by name, as `sim --activities` lists them: `all` stands for
    /// every activity of [`Activity::ALL`], in its order; names repeat as given.
    pub fn parse_list<S: AsRef<str>>(names: &[S]) -> Result<Vec<Activity>, ActivityListError> {
        let mut out = Vec::new();
        for n in names {
            if n.as_ref().trim() == "all" {
                out.extend(Activity::ALL);
            } else {
                out.push(n.as_ref().parse::<Activity>()?);
            }
        }
        if out.is_empty() {
            return Err(ActivityListError::Empty);
        }
        Ok(out)
    }
}

impl FromStr for Activity {
    type Err = UnknownActivity;
    fn from_str(s: &str) -> Result<Activity, UnknownActivity> {
        let s = s.trim();
        Activity::ALL
            .into_iter()
            .find(|a| a.name() == s)
            .or(match s {
                "walk-normal" => Some(Activity::Walk),
                "stairs" => Some(Activity::StairsUp),
                "sideways" => Some(Activity::RunSideways),
                _ => None,
            })
            .ok_or_else(|| UnknownActivity(s.to_string()))
    }
}

/// Direction of travel relative to where the body faces.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Direction {
    Forward,
    Backward,
    Left,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TerrainKind {
    Flat,
    /// One straight flight, one foot per stair; the tread fits the shoe.
    Stairs {
        rise_m: f32,
        up: bool,
    },
    /// Boxes to step over, one every `every_steps` steps.
    Obstacles {
        height_m: f32,
        depth_m: f32,
        every_steps: usize,
    },
}

/// Steady-state locomotion: everything the foot-placement planner needs.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gait {
    pub speed_mps: f64,
    /// Steps (foot contacts) per second.
    pub cadence_hz: f64,
    /// Fraction of a foot's stride spent on the ground (> 0.5 walks, < 0.5 has flight).
    pub duty: f64,
    pub direction: Direction,
    /// Foot pitch at initial contact, radians: > 0 heel strike (toes up, rolling on
    /// the heel), < 0 forefoot strike (heel up, rolling on the ball).
    pub pitch_on_rad: f32,
    /// Foot pitch at lift-off: < 0 toe-off about the ball, > 0 heel last.
    pub pitch_off_rad: f32,
    /// Sole clearance in mid-swing above the higher of the two footholds, metres.
    pub clearance_m: f32,
    /// Lateral sway of the pelvis toward the stance foot, metres.
    pub sway_m: f64,
    /// Vertical oscillation of the centre of mass in walking, metres (amplitude).
    pub bounce_m: f64,
    pub lean_rad: f64,
    /// Shoulder swing per metre of the same-side ankle ahead of the pelvis.
    pub arm_gain_rad_per_m: f64,
    pub elbow_rad: f64,
    pub terrain: TerrainKind,
    /// One leg only (the other carried), as in hopping.
    pub hop: bool,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip() {
        for a in Activity::ALL {
            assert_eq!(a.name().parse::<Activity>(), Ok(a));
        }
        let err = "moonwalk".parse::<Activity>().unwrap_err();
        assert!(err.to_string().contains("walk-slow"));
    }

    #[test]
    fn activity_lists_expand_all_and_refuse_unknown_or_empty() {
        assert_eq!(
            Activity::parse_list(&["walk", " run "]),
            Ok(vec![Activity::Walk, Activity::Run])
        );
        let all = Activity::parse_list(&["jump", "all"]).unwrap();
        assert_eq!(all.len(), 16);
        assert_eq!(all[0], Activity::Jump);
        assert_eq!(all[1..], Activity::ALL);
        assert_eq!(
            Activity::parse_list(&["walk", "moonwalk"]),
            Err(ActivityListError::Unknown(UnknownActivity(
                "moonwalk".into()
            )))
        );
        let none: [&str; 0] = [];
        assert_eq!(Activity::parse_list(&none), Err(ActivityListError::Empty));
        assert_eq!(ActivityListError::Empty.to_string(), "no activity given");
    }

    #[test]
    fn the_sync_rotation_turns_over_its_first_n() {
        let six: Vec<&str> = (0..8)
            .map(|i| Activity::sync_rotation(i, 6).name())
            .collect();
        assert_eq!(
            six,
            [
                "walk",
                "run",
                "idle",
                "hop",
                "stairs-up",
                "jump",
                "walk",
                "run"
            ]
        );
        assert_eq!(Activity::sync_rotation(7, 8), Activity::RunSideways);
        assert_eq!(Activity::sync_rotation(6, 7), Activity::Sit);
        assert_eq!(Activity::sync_rotation(13, 7), Activity::Sit);
        assert_eq!(Activity::sync_rotation(3, 0), Activity::Walk);
        assert_eq!(Activity::sync_rotation(9, 100), Activity::Run);
    }
}
