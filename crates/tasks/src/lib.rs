//! `isph-tasks`: the stress tests of the solver (`cargo xtask stress`):
//! still water, a CFL sweep, the energy budget, a long run, harder scenes and
//! PPE/free-surface sweeps, measured and written to `reports/stress/`; and
//! the stabilisation study (`cargo xtask stabilisation`): the paper scheme,
//! one option at a time and the stabilised preset, into
//! `reports/stabilisation/`.
//! The fault and bad-scene tests are `crates/cli/tests/`, the kill, claim and
//! bad-study tests `xtask/tests/`: each next to the binary it runs.

pub mod observe;
pub mod plots;
pub mod stabilisation;
pub mod stress;
