//! The take planner: footholds and stance timing of each foot, the pelvis path,
//! the centre-of-mass height reference and the posture keyframes, for a sequence
//! of phases (quiet standing, sync jumps, locomotion, sitting, crouching).
//!
//! Everything downstream is a pure function of a [`Plan`] and the time, so any
//! instant can be evaluated: the suit's 240 Hz frames and each insole's own,
//! jittered sample instants see the same body.
//!
//! `types` holds what a plan is made of, `oscillation` the analytic vertical
//! motions of the centre of mass, `builder` the phase-by-phase construction,
//! with `postures` (standing, idling, sitting, crouching), `jump` (the sync
//! jumps) and `gait` (walking, running, stairs, obstacles, hopping), and
//! `reach` the limits the legs' length puts on the pelvis height.

mod builder;
mod gait;
mod jump;
mod oscillation;
mod postures;
mod reach;
mod types;

pub use builder::PlanBuilder;
pub use oscillation::Oscillation;
pub use types::{JumpTiming, Plan, Stance, Swing, Terrain, side_index, stance_at, swing_bump};

/// Standard gravity used throughout, m/s² (UnderPressure normalises by 9.81).
pub const G: f64 = 9.81;

/// Far past and far future: standing stances extend to them.
pub const FOREVER_S: f64 = 1e9;
