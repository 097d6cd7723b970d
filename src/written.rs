//! JSON values that keep each number as it was written
//! (`underfoot_models::written`, which the cleanup's provenance uses too).

pub use underfoot_models::written::json;
