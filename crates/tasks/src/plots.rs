//! Figures: `isph_harness::plots`, shared with the study and the bench.

pub use isph_harness::plots::*;
