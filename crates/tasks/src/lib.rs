//! `isph-tasks`: the stress tests of the solver (`cargo xtask stress`):
//! still water, a CFL sweep, the energy budget, a long run, harder scenes and
//! PPE/free-surface sweeps, measured and written to `reports/stress/`.
//! Its integration tests (`tests/`) hold the fault, kill and bad-input tests.

pub mod observe;
pub mod plots;
pub mod stress;
