//! underfoot-sim: simulated subjects and takes written as the devices' own files,
//! with known ground truth, so that everything downstream is tested without
//! hardware.
//!
//! A take is planned as footholds and a centre-of-mass reference
//! ([`plan`]), the vertical force is integrated into the centre of mass's motion
//! ([`vertical`]), and any instant of the body ([`pose`]), of the ground reaction
//! forces ([`loads`]) and of the insoles' sensors ([`insole`]) is a pure function
//! of the plan and the time. The suit samples that body at 240 Hz (or 60) on its
//! clock; each insole samples it at its own jittered instants ([`clock`]); what
//! the sensors and the software make of it is the take's [`sensor`] model, fixed
//! or drawn per take. Everything is deterministic in the seed.
//!
//! Units: metres, seconds, newtons, N/cm², g, dps; Z up; quaternions w, x, y, z.

#![forbid(unsafe_code)]

pub mod activity;
pub mod anthropometry;
pub mod clock;
pub mod curve;
pub mod feet;
pub mod insole;
pub mod loads;
pub mod plan;
pub mod pose;
pub mod sensor;
pub mod session;
pub mod stream;
pub mod suit;
pub mod sync_check;
pub mod take;
pub mod truth;
pub mod vertical;

pub use activity::{Activity, ActivityListError};
pub use anthropometry::{SimSubject, random_subject};
pub use sensor::{SensorModel, SensorModels};
pub use session::{SessionConfig, simulate_session};
pub use sync_check::{ClockErrors, SyncTruth};
pub use take::{Take, TakeConfig, TakeError};
