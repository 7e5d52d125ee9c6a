//! Figures: `isph_harness::plots`, shared with the bench and the stress task.

pub use isph_harness::plots::*;
