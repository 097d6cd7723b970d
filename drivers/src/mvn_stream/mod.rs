//! The MVN network stream (placeholder).
