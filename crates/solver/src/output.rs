//! What a run hands back: samples of the probes, a record of every step, the
//! summary and particle snapshots. Plain data; writing it to files is the
//! `isph-io` crate's job.

use crate::kernel::KernelKind;
use serde::{Deserialize, Serialize};

/// What a caller asks of one run, on top of the scene.
#[derive(Clone, Debug)]
pub struct RunSettings {
    pub spacing_m: f64,
    pub kernel: KernelKind,
    /// Overrides the scene's end time.
    pub end_time_s: Option<f64>,
}

/// Probe values at one sample time, in the order of `Scene::probe_names`.
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time plus the scene's explicit `numerics.time_shift_s`.
    pub t_s: f64,
    pub values: Vec<f64>,
}

/// One time step, as recorded for the step log.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct StepRecord {
    pub step: usize,
    /// Time at the end of the step.
    pub t_s: f64,
    pub dt_s: f64,
    pub ppe_iterations: usize,
    /// Final relative residual ||b - A p|| / ||b|| of the PPE solve.
    pub ppe_residual: f64,
    pub ppe_converged: bool,
    pub ppe_unknowns: usize,
    pub free_surface_particles: usize,
}

/// Particle state at one time, every kind.
#[derive(Clone, Debug, Default)]
pub struct Snapshot {
    pub t_s: f64,
    pub id: Vec<u32>,
    pub kind: Vec<crate::particles::ParticleKind>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub pressure: Vec<f64>,
    pub density: Vec<f64>,
    pub free_surface: Vec<bool>,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ParticleCounts {
    pub fluid: usize,
    pub wall: usize,
    pub dummy: usize,
    pub gate: usize,
    pub total: usize,
}

/// Wall time spent in each phase of the step loop (s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Cell sort, permutation of the arrays and candidate search.
    pub neighbours_s: f64,
    /// Pair kernels (grad W, F_ij) with the summation density, at r^n and
    /// at r*, and the free-surface marks.
    pub density_s: f64,
    /// PPE matrix and source.
    pub assembly_s: f64,
    /// The PPE solve, with its preconditioner's set-up.
    pub solve_s: f64,
    /// Predictor, corrector, pressure scatter, checks and the gate.
    pub rest_s: f64,
    pub total_s: f64,
}

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct Stat {
    pub min: f64,
    pub mean: f64,
    pub max: f64,
}

impl Stat {
    pub fn of(values: impl Iterator<Item = f64>) -> Stat {
        let (mut min, mut max, mut sum, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0.0, 0usize);
        for v in values {
            min = min.min(v);
            max = max.max(v);
            sum += v;
            n += 1;
        }
        if n == 0 {
            return Stat::default();
        }
        Stat {
            min,
            mean: sum / n as f64,
            max,
        }
    }
}

/// Everything a report needs to know of one run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scene: String,
    pub kernel: KernelKind,
    pub spacing_m: f64,
    pub h_m: f64,
    pub end_time_s: f64,
    /// Simulated time reached (equals end_time_s unless the run failed).
    pub t_reached_s: f64,
    pub particles: ParticleCounts,
    pub steps: usize,
    pub dt_s: Stat,
    pub ppe_iterations: Stat,
    pub ppe_worst_residual: f64,
    /// Steps whose PPE solve hit the iteration limit before the tolerance.
    pub ppe_unconverged_steps: usize,
    pub particles_left_tank: usize,
    pub mass_left_tank_kg_per_m: f64,
    /// Gate particles removed once the gate cleared the water (time, s).
    pub gate_dropped_at_s: Option<f64>,
    /// Fluid particles mirrored back through a wall face (numerics.wall_reflection).
    #[serde(default)]
    pub wall_reflections: usize,
    /// Deepest a fluid particle got behind a wall face before reflection (m).
    #[serde(default)]
    pub max_wall_penetration_m: f64,
    pub wall_time: PhaseTimes,
    pub threads: usize,
    pub solver_version: String,
}

/// A fault that ended the run, with where and when it happened.
#[derive(Clone, Debug, PartialEq)]
pub struct RunFault {
    pub step: usize,
    pub t_s: f64,
    /// Original particle id, where one particle is to blame.
    pub particle: Option<u32>,
    pub cause: String,
}

impl std::fmt::Display for RunFault {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "step {} (t = {:.6} s)", self.step, self.t_s)?;
        if let Some(p) = self.particle {
            write!(f, ", particle {p}")?;
        }
        write!(f, ": {}", self.cause)
    }
}

/// Result of a run: everything recorded, and the fault if one ended it early.
#[derive(Clone, Debug)]
pub struct RunOutput {
    pub probe_names: Vec<String>,
    pub samples: Vec<Sample>,
    pub steps: Vec<StepRecord>,
    pub summary: Summary,
    pub fault: Option<RunFault>,
}

/// Hooks through which a caller watches a run (progress bars, streaming
/// writers). Every method has an empty default.
pub trait Observer {
    fn on_step(&mut self, _record: &StepRecord, _end_time_s: f64) {}
    fn on_sample(&mut self, _sample: &Sample) {}
    fn on_snapshot(&mut self, _snapshot: &Snapshot) {}
}

/// An observer that does nothing.
pub struct Quiet;
impl Observer for Quiet {}
