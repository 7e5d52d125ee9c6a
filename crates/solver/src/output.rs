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

/// Probe values at one sample time, in the order of `Scene::probe_list` (their names: `Scene::probe_names`).
#[derive(Clone, Debug, PartialEq)]
pub struct Sample {
    /// Simulated time plus the scene's explicit `numerics.time_shift_s`.
    pub t_s: f64,
    pub values: Vec<f64>,
}

impl Sample {
    /// The sample a fraction `w` in [0, 1] of the way from `self` to
    /// `later`, linear in time and in every value.
    pub fn towards(&self, later: &Sample, w: f64) -> Sample {
        let lerp = |a: f64, b: f64| a + w * (b - a);
        Sample {
            t_s: lerp(self.t_s, later.t_s),
            values: self
                .values
                .iter()
                .zip(&later.values)
                .map(|(a, b)| lerp(*a, *b))
                .collect(),
        }
    }
}

/// Which bound of the time-step rule (docs/method.md, "Fluid and time step") set a step's dt.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum DtBound {
    /// `numerics.dt_max_s`.
    #[default]
    DtMax,
    /// cfl h / |u|max.
    Cfl,
    /// viscous_number h^2 / nu.
    Viscous,
    /// force_number sqrt(h / g).
    Force,
    /// gravity_wave_number dr / sqrt(g H).
    GravityWave,
    /// Shortened to land on a sample, snapshot or the end time.
    Landing,
}

impl DtBound {
    pub const ALL: [DtBound; 6] = [
        DtBound::DtMax,
        DtBound::Cfl,
        DtBound::Viscous,
        DtBound::Force,
        DtBound::GravityWave,
        DtBound::Landing,
    ];

    /// The name in `steps.csv` and `summary.json`.
    pub fn name(self) -> &'static str {
        match self {
            DtBound::DtMax => "dt_max",
            DtBound::Cfl => "cfl",
            DtBound::Viscous => "viscous",
            DtBound::Force => "force",
            DtBound::GravityWave => "gravity_wave",
            DtBound::Landing => "landing",
        }
    }

    pub fn parse(s: &str) -> Option<DtBound> {
        DtBound::ALL.into_iter().find(|b| b.name() == s)
    }
}

/// Steps counted by the bound that set their dt (`DtBound`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StepsByBound {
    pub dt_max: usize,
    pub cfl: usize,
    pub viscous: usize,
    pub force: usize,
    /// Absent from summaries written before the bound existed.
    #[serde(default)]
    pub gravity_wave: usize,
    pub landing: usize,
}

impl StepsByBound {
    pub fn of(steps: &[StepRecord]) -> StepsByBound {
        let mut n = StepsByBound::default();
        for s in steps {
            *n.get_mut(s.dt_bound) += 1;
        }
        n
    }

    pub fn get(&self, b: DtBound) -> usize {
        match b {
            DtBound::DtMax => self.dt_max,
            DtBound::Cfl => self.cfl,
            DtBound::Viscous => self.viscous,
            DtBound::Force => self.force,
            DtBound::GravityWave => self.gravity_wave,
            DtBound::Landing => self.landing,
        }
    }

    /// Steps of every bound.
    pub fn total(&self) -> usize {
        DtBound::ALL.iter().map(|&b| self.get(b)).sum()
    }

    fn get_mut(&mut self, b: DtBound) -> &mut usize {
        match b {
            DtBound::DtMax => &mut self.dt_max,
            DtBound::Cfl => &mut self.cfl,
            DtBound::Viscous => &mut self.viscous,
            DtBound::Force => &mut self.force,
            DtBound::GravityWave => &mut self.gravity_wave,
            DtBound::Landing => &mut self.landing,
        }
    }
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
    /// The bound of the time-step rule that set dt.
    #[serde(default)]
    pub dt_bound: DtBound,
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

/// The named stages of a step, in the order `Simulation::step` runs them
/// (a stage may run twice a step: neighbours and density, at r^n and r*).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    Neighbours,
    Density,
    Shifting,
    Predictor,
    FreeSurface,
    KernelCorrection,
    PpeSource,
    Assembly,
    Solve,
    Corrector,
    Checks,
}

/// Wall time of each stage of the step loop (s), named as the stages.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct StageTimes {
    /// Cell sort, permutation of the arrays and candidate search.
    pub neighbours_s: f64,
    /// Pair kernels (grad W, F_ij) with the summation density, r^n and r*.
    pub density_s: f64,
    /// Particle shifting (and its velocity correction).
    pub shifting_s: f64,
    /// Predictor: gravity and viscosity, r*.
    pub predictor_s: f64,
    pub free_surface_s: f64,
    /// Renormalisation matrices.
    pub kernel_correction_s: f64,
    pub ppe_source_s: f64,
    /// PPE matrix.
    pub assembly_s: f64,
    /// The PPE solve with its preconditioner's set-up, and the pressure
    /// scatter.
    pub solve_s: f64,
    /// Pressure gradient and position update.
    pub corrector_s: f64,
    /// Non-finite values, wall crossings, outflow and the gate.
    pub checks_s: f64,
}

/// Wall time spent in each phase of the step loop (s): five phases that
/// group the stages (the bench's shares), and every stage on its own.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct PhaseTimes {
    /// Stage `neighbours`.
    pub neighbours_s: f64,
    /// Stages `density` and `free_surface`.
    pub density_s: f64,
    /// Stages `kernel_correction`, `ppe_source` and `assembly`.
    pub assembly_s: f64,
    /// Stage `solve`.
    pub solve_s: f64,
    /// Stages `shifting`, `predictor`, `corrector` and `checks`.
    pub rest_s: f64,
    pub total_s: f64,
    #[serde(default)]
    pub stages: StageTimes,
}

impl PhaseTimes {
    pub fn add(&mut self, stage: Stage, seconds: f64) {
        let s = &mut self.stages;
        let (phase, own) = match stage {
            Stage::Neighbours => (&mut self.neighbours_s, &mut s.neighbours_s),
            Stage::Density => (&mut self.density_s, &mut s.density_s),
            Stage::FreeSurface => (&mut self.density_s, &mut s.free_surface_s),
            Stage::KernelCorrection => (&mut self.assembly_s, &mut s.kernel_correction_s),
            Stage::PpeSource => (&mut self.assembly_s, &mut s.ppe_source_s),
            Stage::Assembly => (&mut self.assembly_s, &mut s.assembly_s),
            Stage::Solve => (&mut self.solve_s, &mut s.solve_s),
            Stage::Shifting => (&mut self.rest_s, &mut s.shifting_s),
            Stage::Predictor => (&mut self.rest_s, &mut s.predictor_s),
            Stage::Corrector => (&mut self.rest_s, &mut s.corrector_s),
            Stage::Checks => (&mut self.rest_s, &mut s.checks_s),
        };
        *phase += seconds;
        *own += seconds;
    }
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
    /// Steps by the bound that set their dt (absent in runs before it was
    /// counted: zeros).
    #[serde(default)]
    pub steps_by_dt_bound: StepsByBound,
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
    /// The scheme's ingredients as run (preset and options).
    #[serde(default)]
    pub scheme: crate::scheme::Scheme,
    /// Fluid particle-steps whose renormalisation matrix was near-singular
    /// and fell back to the uncorrected gradient.
    #[serde(default)]
    pub kernel_correction_fallbacks: usize,
    /// Largest single shift of a particle (m), and particle-steps whose shift
    /// hit the cap.
    #[serde(default)]
    pub shift_largest_m: f64,
    #[serde(default)]
    pub shift_capped: usize,
    /// Steps that built a new AMG hierarchy, and steps that reused one
    /// (`numerics.ppe_amg_reuse`).
    #[serde(default)]
    pub ppe_amg_setups: usize,
    #[serde(default)]
    pub ppe_amg_reuses: usize,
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
