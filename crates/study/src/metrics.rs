//! Error measures of docs/method.md eq. 20-21: `isph_harness::metrics`.

pub use isph_harness::metrics::*;
