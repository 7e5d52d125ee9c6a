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
pub mod scaling;
pub mod stats;

pub use isph_solver::source::{source_hash_hex as built_solver_hash, source_hash_on_disk};

pub use bench::{bench_exit_code, fixed_cases, run_bench, BenchOptions, BenchReport, CaseRow};
pub use child::{child_main_from_args, CHILD_ARG};
pub use efficiency::efficiency_report;
