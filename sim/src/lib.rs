//! underfoot-sim: simulated subjects and takes written as the devices' own files
//! and streams, with known ground truth, so that everything downstream is tested
//! without hardware.
//!
//! Not built yet: the crate exists so that the workspace has its final shape.
