//! Bench analysis (placeholder).
