//! underfoot-acquisition: the tokio recorder that runs a capture session from a
//! config, stores every device's raw samples with device and host timestamps,
//! crash-safely, shows live status and survives disconnects.
//!
//! Not built yet: the crate exists so that the workspace has its final shape.
