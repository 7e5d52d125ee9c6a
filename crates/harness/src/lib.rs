//! What `isph-study`, `isph-bench` and `isph-tasks` share, written once:
//! case files (`case_file`: scenes, spacings, overrides, references of
//! study, bench and stress files), figures (`plots`), interpolation and the error measures of eq. 20-21
//! (`metrics`), reference CSV files with their units and windows
//! (`reference`), Markdown tables (`table`) and their numbers (`format`),
//! machine facts (`machine`), the FNV hash (`hash`) and UTC
//! dates (`date`). No polars: the bench builds without it.

pub mod case_file;
pub mod csv;
pub mod date;
pub mod error;
pub mod format;
pub mod hash;
pub mod machine;
pub mod metrics;
pub mod plots;
pub mod reference;
pub mod report_status;
pub mod table;
pub mod testing;
