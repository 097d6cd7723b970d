//! underfoot-models: the UnderPressure vGRF network and its baselines (burn),
//! trained and evaluated on an underfoot dataset with the paper's metrics.
//!
//! Not built yet: the crate exists so that the workspace has its final shape.
