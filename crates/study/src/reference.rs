//! Reference CSVs: `isph_harness::reference`, shared with the bench.

pub use isph_harness::reference::*;
