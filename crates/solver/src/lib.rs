//! `isph-solver`: a 2D projection Incompressible SPH solver of free-surface
//! flows in the manner of Shao & Lo (2003) and Shao (2010), as restated in
//! docs/method.md. Physics only: it reads no files and draws no
//! progress bars; callers watch a run through [`Observer`].

// Structure-of-arrays loops index several arrays by particle at once.
#![allow(clippy::needless_range_loop)]

pub mod amg;
pub mod geometry;
pub mod ilu;
pub mod kernel;
pub mod linear_solver;
pub mod neighbours;
pub mod output;
pub mod particles;
pub mod pressure_poisson;
pub mod probes;
pub mod scene;
pub mod scheme;
pub mod solver;
pub mod source;
pub mod team;
#[cfg(test)]
pub(crate) mod test_support;

pub use kernel::KernelKind;
pub use output::{
    DtBound, Observer, ParticleCounts, PhaseTimes, Quiet, RunFault, RunOutput, RunSettings, Sample,
    Snapshot, Stage, StageTimes, Stat, StepRecord, StepsByBound, Summary,
};
pub use particles::ParticleKind;
pub use scene::{FreeSurfacePressure, InitialVelocity, Scene, SceneError, SchemePreset, Surface};
pub use solver::run;

/// Solver version recorded in every summary and hashed into case ids.
pub const SOLVER_VERSION: &str = concat!("isph-solver ", env!("CARGO_PKG_VERSION"));
