//! `isph-bench`: the fixed speed benchmark of the solver ([`run_bench`],
//! `cargo xtask bench`) and the efficiency report of run time against error
//! over the efficiency studies ([`efficiency_report`]).
//!
//! Any binary that calls [`run_bench`] must call
//! [`child_main_from_args`] first thing in `main`: each bench case runs in
//! a child process, the same binary re-executed with a hidden argument, so
//! that its peak memory is its own.

pub mod bench;
pub mod child;
pub mod efficiency;
pub mod profile;
pub mod reference;
pub mod stats;

/// Hash of the solver source the binary was built from.
pub const BUILT_SOLVER_HASH: &str = env!("ISPH_BENCH_SOLVER_HASH");

mod source_hash {
    include!("../../solver/source_hash.rs");
}
pub use source_hash::solver_source_hash;

pub use bench::{bench_exit_code, fixed_cases, run_bench, BenchOptions, BenchReport, CaseRow};
pub use child::{child_main_from_args, CHILD_ARG};
pub use efficiency::efficiency_report;
