//! `isph-tasks`: the stress tests of the solver (`cargo xtask stress`):
//! still water, a CFL sweep, the energy budget, a long run, harder scenes and
//! PPE/free-surface sweeps, measured and written to `reports/stress/`; and
//! the stabilisation study (`cargo xtask stabilisation`): the paper scheme,
//! one option at a time and the stabilised preset, into
//! `reports/stabilisation/`.
//! Its integration tests (`tests/`) hold the fault, kill and bad-input tests.

pub mod observe;
pub mod plots;
pub mod stabilisation;
pub mod stress;
