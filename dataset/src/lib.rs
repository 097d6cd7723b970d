//! underfoot-dataset: per-cell vertical ground reaction forces (body-weight
//! fractions), heel/toe contact labels and centres of pressure from aligned takes,
//! written as Parquet with full metadata; subject-wise splits and exports.
//!
//! Not built yet: the crate exists so that the workspace has its final shape.
