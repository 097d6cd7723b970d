//! underfoot-sync: finds the double-leg sync jumps in the insole IMUs and the mocap
//! foot accelerations, estimates each device's clock offset and drift, resamples
//! mocap from 240 Hz to the 100 Hz insole timeline (slerp for rotations) and trims
//! the sync jumps.
//!
//! Not built yet: the crate exists so that the workspace has its final shape.
