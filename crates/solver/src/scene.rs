//! A scene: tank, water column, gate, obstacles, probes, fluid constants and
//! numerical settings, as plain data. Scene files (TOML) are read by the
//! `isph-io` crate; the solver only sees this struct.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short identifier used in reports and file names.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Physical end time of a run (s).
    pub end_time_s: f64,
    pub tank: Tank,
    pub column: Column,
    #[serde(default)]
    pub gate: Gate,
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub fluid: Fluid,
    #[serde(default)]
    pub probes: Probes,
    #[serde(default)]
    pub snapshots: Snapshots,
    #[serde(default)]
    pub numerics: Numerics,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Inner length (m): the left wall face at x = 0, the right at x = length.
    pub length_m: f64,
    /// Wall height (m), measured from the bottom face y = 0.
    pub height_m: f64,
    /// What happens to water that leaves the tank over its walls.
    #[serde(default)]
    pub outflow: Outflow,
    /// Periodic in x and y: no walls, the box `length_m` x `height_m` is
    /// one period each way (neighbours across the seams; no free surface;
    /// the pressure level is fixed by a zero mean). The column must fill
    /// the box, and the box must hold a whole number of spacings each way.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub periodic: bool,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Outflow {
    /// Remove the particle and count it (and its mass) in the summary.
    #[default]
    Remove,
    /// Stop the run with an error naming the particle.
    Error,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Column {
    pub width_m: f64,
    pub height_m: f64,
    /// Left edge of the column (m); 0 puts it against the left wall.
    #[serde(default)]
    pub x0_m: f64,
    /// Shape of the column's top (default flat at `height_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<Surface>,
    /// Initial velocity (and pressure) field (default: at rest, p = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<InitialVelocity>,
}

/// The top of the water column: flat at `height_m`, or
/// y = height_m + amplitude_m cos(2 pi (x - x0_m) / wavelength_m). A
/// lattice column holds the sites whose centre is below the profile, so
/// its top is the profile to within half a spacing.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Surface {
    Flat,
    Cosine { amplitude_m: f64, wavelength_m: f64 },
}

impl Surface {
    /// Height of the top at x (m), for a column of mean height `height`
    /// whose left edge is `x0`.
    pub fn top(&self, height: f64, x0: f64, x: f64) -> f64 {
        match self {
            Surface::Flat => height,
            Surface::Cosine {
                amplitude_m,
                wavelength_m,
            } => {
                height + amplitude_m * (2.0 * std::f64::consts::PI * (x - x0) / wavelength_m).cos()
            }
        }
    }
}

/// Initial velocity field of the fluid.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialVelocity {
    /// At rest.
    Rest,
    /// The Taylor-Green vortex at t = 0, k = 2 pi / wavelength_m:
    /// u = -U cos(k x) sin(k y), v = U sin(k x) cos(k y),
    /// p = -rho U^2 / 4 (cos(2 k x) + cos(2 k y)).
    TaylorGreen { speed_m_s: f64, wavelength_m: f64 },
}

impl InitialVelocity {
    /// (u, v, p) at (x, y) and time t of the exact solution (decaying with
    /// the kinematic viscosity nu; at rest: zeros).
    pub fn exact(&self, x: f64, y: f64, t: f64, nu: f64, rho: f64) -> (f64, f64, f64) {
        match self {
            InitialVelocity::Rest => (0.0, 0.0, 0.0),
            InitialVelocity::TaylorGreen {
                speed_m_s,
                wavelength_m,
            } => {
                let k = 2.0 * std::f64::consts::PI / wavelength_m;
                let f = (-2.0 * nu * k * k * t).exp();
                let u = -speed_m_s * (k * x).cos() * (k * y).sin() * f;
                let v = speed_m_s * (k * x).sin() * (k * y).cos() * f;
                let p = -rho * speed_m_s * speed_m_s / 4.0
                    * ((2.0 * k * x).cos() + (2.0 * k * y).cos())
                    * f
                    * f;
                (u, v, p)
            }
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    pub kind: GateKind,
    /// Lift speed (m/s), for `kind = "lifted"`.
    #[serde(default)]
    pub speed_m_s: Option<f64>,
    /// Height of the gate plate (m); default: the column height plus 4 spacings.
    #[serde(default)]
    pub height_m: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum GateKind {
    /// No gate at all.
    #[default]
    None,
    /// The gate vanishes at t = 0 (experiment 1).
    Instant,
    /// A plate of gate particles at the column's right face lifted at a
    /// constant speed (experiment 2).
    Lifted,
}

/// A solid rectangle of wall particles standing on the bottom or anywhere in
/// the tank.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub x0_m: f64,
    pub y0_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    #[serde(default = "default_rho0")]
    pub density_kg_m3: f64,
    #[serde(default = "default_nu")]
    pub kinematic_viscosity_m2_s: f64,
    #[serde(default = "default_g")]
    pub gravity_m_s2: f64,
}

fn default_rho0() -> f64 {
    1000.0
}
fn default_nu() -> f64 {
    1e-6
}
fn default_g() -> f64 {
    9.81
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid {
            density_kg_m3: default_rho0(),
            kinematic_viscosity_m2_s: default_nu(),
            gravity_m_s2: default_g(),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Probes {
    /// Interval between samples of every probe (s).
    #[serde(default = "default_sample_interval")]
    pub sample_interval_s: f64,
    /// Surge front: leading edge of the connected water body (`front_x_m`).
    #[serde(default = "yes")]
    pub front: bool,
    /// Residual water height at the left wall (`left_wall_height_m`).
    #[serde(default = "yes")]
    pub left_wall_height: bool,
    /// Mechanical energy of the fluid per metre of span (J/m):
    /// `kinetic_energy_j_per_m`, `potential_energy_j_per_m` (above y = 0).
    #[serde(default)]
    pub energy: bool,
    /// Water height at these x positions (`gauge_x0.300_height_m`).
    #[serde(default)]
    pub gauges_x_m: Vec<f64>,
    /// Pressure sensors (`pressure_<name>_pa`).
    #[serde(default)]
    pub pressure: Vec<PressureSensor>,
}

fn default_sample_interval() -> f64 {
    0.005
}
fn yes() -> bool {
    true
}

impl Default for Probes {
    fn default() -> Self {
        Probes {
            sample_interval_s: default_sample_interval(),
            front: true,
            left_wall_height: true,
            energy: false,
            gauges_x_m: Vec::new(),
            pressure: Vec::new(),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureSensor {
    pub name: String,
    pub x_m: f64,
    pub y_m: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Snapshots {
    /// Physical times at which the particle state is written (s).
    #[serde(default)]
    pub times_s: Vec<f64>,
}

/// Numerical settings; every constant of the time-step rule and the PPE.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Numerics {
    /// Smoothing length over particle spacing.
    #[serde(default = "d_h_over_dr")]
    pub h_over_dr: f64,
    /// Free-surface threshold beta of eq. 17 (rho* < beta rho0 gives p = 0).
    #[serde(default = "d_beta")]
    pub free_surface_beta: f64,
    /// dt <= cfl h / |u|max; unset: the preset's (`Numerics::cfl_number`).
    #[serde(default)]
    pub cfl: Option<f64>,
    /// dt <= viscous_number h^2 / nu.
    #[serde(default = "d_visc")]
    pub viscous_number: f64,
    /// dt <= force_number sqrt(h / g) (the body force: the bound does not
    /// see the pressure or viscous accelerations).
    #[serde(default = "d_force")]
    pub force_number: f64,
    /// dt <= gravity_wave_number dr / sqrt(g H), H the column's height: a
    /// CFL condition on the long-wave speed, which |u|max does not see; 0
    /// turns it off; unset: the preset's (`Numerics::gravity_wave_bound`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub gravity_wave_number: Option<f64>,
    /// Upper bound on dt (s).
    #[serde(default = "d_dt_max")]
    pub dt_max_s: f64,
    /// A time step below this floor is a fault (s).
    #[serde(default = "d_dt_min")]
    pub dt_min_s: f64,
    /// Relative residual tolerance of the PPE solve, ||b - A p|| / ||b||.
    #[serde(default = "d_tol")]
    pub ppe_tolerance: f64,
    #[serde(default = "d_maxit")]
    pub ppe_max_iterations: usize,
    /// Preconditioner of the PPE's BiCGSTAB: "ssor" (Eisenstat's SSOR),
    /// "jacobi", "ilu0" (block ILU(0)), "amg" (aggregation multigrid) or
    /// "auto" (SSOR on small systems, AMG on large ones); unset: the
    /// preset's ("ssor" for the paper preset, "auto" for the stabilised
    /// one).
    #[serde(default)]
    pub ppe_preconditioner: Option<PpePreconditioner>,
    /// SSOR relaxation factor, 0 < omega < 2.
    #[serde(default = "d_omega")]
    pub ppe_ssor_omega: f64,
    /// What a step takes over of an earlier step's AMG hierarchy (rows
    /// matched by particle id, while at most 1/16 of them are new): "none"
    /// (rebuilt every step), "aggregates" (the coarse matrices recomputed
    /// from the kept aggregates) or "hierarchy" (the coarse levels kept,
    /// only the fine matrix replaced); see `amg::AmgBiCgStab::reuse`;
    /// unset: the preset's ("none" for the paper preset, "hierarchy" for
    /// the stabilised one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppe_amg_reuse: Option<AmgReuse>,
    /// Steps one full AMG set-up serves at most under `ppe_amg_reuse`.
    #[serde(
        default = "d_amg_reuse_steps",
        skip_serializing_if = "is_default_amg_reuse_steps"
    )]
    pub ppe_amg_reuse_steps: usize,
    /// Time shift added to the simulated time when probes are written (s):
    /// an explicit, reported gate-release delay; 0 by default.
    #[serde(default)]
    pub time_shift_s: f64,
    /// Mirror fluid particles that crossed a tank wall face back into the
    /// tank (beyond the paper; counted in the summary).
    #[serde(default = "yes")]
    pub wall_reflection: bool,
    /// Remove the gate plate and its dummies once no fluid particle is
    /// within the kernel support of it (a skip; `cargo xtask bench` measures
    /// what it changes).
    #[serde(default = "yes")]
    pub drop_clear_gate: bool,
    /// The scheme preset: "paper" (the paper's method, the default) or
    /// "stabilised"; each option below, when given, replaces the preset's
    /// choice (see `scheme::Scheme::of` and docs/stabilisation.md).
    #[serde(default)]
    pub scheme: SchemePreset,
    /// Free-surface detection: "density" (eq. 17) or "divergence" (Lee et
    /// al. 2008: div r below `free_surface_divergence`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_surface: Option<FreeSurfaceKind>,
    /// Threshold of the divergence test (2 inside a full 2D support).
    #[serde(default = "d_div_r")]
    pub free_surface_divergence: f64,
    /// PPE source: "density_invariant" (eq. 14), "divergence_free" (div u*
    /// / dt), "mixed" (div u* / dt plus `ppe_relaxation` times eq. 14's) or
    /// "split" (the mixed source's two terms solved apart: the density
    /// term's pressure moves the particles and leaves their velocity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppe_source: Option<PpeSourceKind>,
    /// Weight of the density-invariant term of the mixed and split sources.
    #[serde(default = "d_relax")]
    pub ppe_relaxation: f64,
    /// Pressure gradient of the corrector: "symmetric" (eq. 15) or
    /// "difference" (sum V_j (p_j - p_i) grad W).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_gradient: Option<PressureGradientKind>,
    /// Renormalised kernel gradients (Bonet & Lok 1999) in the pressure
    /// gradient, the velocity divergence and the shift's Taylor correction.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kernel_correction: Option<bool>,
    /// Particle shifting: "none", "fickian" (Lind et al. 2012: D = A h^2)
    /// or "fickian_velocity" (Skillen et al. 2013: D = A h |u_i| dt).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shifting: Option<ShiftingKind>,
    /// A of the Fickian diffusion coefficient (0.01 for "fickian", 2 for
    /// "fickian_velocity" when not given).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shifting_coefficient: Option<f64>,
    /// In the surface layer (a free-surface particle or a fluid neighbour
    /// of one) the velocity-scaled shift takes D = A_s h^2 with this A_s
    /// instead (a shift that follows the speed stirs a p = 0 top row, whose
    /// particles do not repel each other); unset: the interior's rule.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shifting_surface_coefficient: Option<f64>,
    /// Largest shift of one step, in particle spacings; unset: 0.05 for
    /// "fickian", 0.5 for "fickian_velocity".
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shifting_max_dr: Option<f64>,
    /// Taylor correction of the velocity at the shifted position.
    #[serde(default = "yes")]
    pub shifting_velocity_correction: bool,
    /// Negative pressures of the solve set to zero before the pressure
    /// gradient (a free-surface flow cannot hold tension; negative SPH
    /// pressure pulls particles into clumps: the tensile instability).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub clamp_negative_pressure: Option<bool>,
    /// Sign rule of the wall and gate rows' source: "compression_only"
    /// (the whole source clamped at zero), "density_clamped" (only its
    /// density term) or "unclamped"; unset: the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub wall_source: Option<WallSourceKind>,
    /// Pressure of the free-surface particles: "zero" (eq. 17: p = 0 on
    /// every marked particle) or "air_ghost" (marked fluid particles are
    /// unknowns of the PPE; the empty part of their support is air at p =
    /// 0); unset: the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_surface_pressure: Option<FreeSurfacePressure>,
    /// The free-surface particles' pressure gradient: "as_interior" (the
    /// `pressure_gradient` form) or "lift_scaled" (its normal part over
    /// `geometry::flat_surface_lift`: eq. 15 lifts a flat p = 0 top row by
    /// only half of g); unset: the preset's.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub free_surface_gradient: Option<FreeSurfaceGradient>,
    /// The PPE's Laplacian: "shao_lo" (paper eq. 7), "corrected_surface"
    /// (its first-order error removed in the surface layer's rows) or
    /// "corrected" (in every fluid row); unset: the preset's
    /// (`scheme::ppe_laplacian`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ppe_laplacian: Option<crate::scheme::ppe_laplacian::PpeLaplacian>,
    /// Skin of the neighbour lists, in h: a search finds every pair within
    /// the support plus the skin, and its lists serve while no particle has
    /// moved half the skin (checked before each use, so any skin gives the
    /// same pairs; only the cost and the sums' order change). Unset: the
    /// preset's, max(2.2 cfl, 0.5) for the paper preset (its results were
    /// made with it) and 0.2 for the stabilised one (the predictor moves the
    /// fastest particle 0.4 h a step, so a search is needed at every r*
    /// whatever the skin, and a wide one only lengthens every pair pass:
    /// 2.07 candidates per pair at 0.88 h, 1.21 at 0.2 h).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub neighbour_skin_h: Option<f64>,
    /// How the probes reach their sample times: "land" (a step is cut
    /// short to end on each sample and snapshot time) or "interpolate" (a
    /// sample is linear in time between the probes of the two steps around
    /// it; a snapshot is written at the first step at or past its time);
    /// unset: the preset's ("land" for the paper preset, "interpolate" for
    /// the stabilised one). Only the end time is landed on either way.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub sampling: Option<Sampling>,
    /// Periodic box only: the mean pressure (Pa), the free level of its
    /// pure-Neumann PPE. 0 by default; a positive level is a background
    /// pressure (the symmetric gradient then pushes clumping pairs apart).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub periodic_pressure_level_pa: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

fn d_div_r() -> f64 {
    1.5
}
fn d_relax() -> f64 {
    0.05
}

/// A named set of scheme options.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum SchemePreset {
    /// The paper's method (Shao & Lo 2003 as restated in docs/method.md).
    #[default]
    Paper,
    /// The stabilised scheme (docs/stabilisation.md).
    Stabilised,
}

/// The pressure gradient of the free-surface particles.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FreeSurfaceGradient {
    /// The interior's form (`pressure_gradient`).
    #[default]
    AsInterior,
    /// The interior's form with its normal part (n from sum_j V_j grad
    /// W_ij) divided by the lift it gives a flat p = 0 top row
    /// (`geometry::flat_surface_lift`, 0.498 for the cubic spline): a flat
    /// surface is held at g, and a particle that leaves the surface still
    /// loses lift (its support empties), which the renormalised form
    /// does not (neutral: the surface rises and stirs).
    LiftScaled,
}

/// How the probes reach their sample times (`Numerics::sampling`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum Sampling {
    /// Steps are cut short to end on every sample and snapshot time.
    #[default]
    Land,
    /// Samples interpolated linearly between the two steps around them
    /// (no step is shortened but the last).
    Interpolate,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FreeSurfaceKind {
    Density,
    Divergence,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PpeSourceKind {
    DensityInvariant,
    DivergenceFree,
    Mixed,
    /// The divergence-free source for the velocity and the density term's
    /// pressure for the positions only (Hu & Adams 2007).
    Split,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PressureGradientKind {
    Symmetric,
    Difference,
    /// The difference form where the support is full, the symmetric one
    /// in the surface layer (a free-surface particle or a fluid neighbour
    /// of one): blind to the pressure level inside, the missing support's
    /// p = 0 at the surface.
    Hybrid,
    /// Sun et al. (2017, delta+-SPH) tensile-instability control: the
    /// symmetric form where p_i >= 0 or in the surface layer, the
    /// difference form where p_i < 0 (negative pressure then cannot pull
    /// particles into pairs).
    TensileSwitch,
    /// The symmetric form of the pressure above the lowest pressure of the
    /// particle's support (itself included), p_ref,i: sum_j m_j ((p_i -
    /// p_ref,i) / rho_i^2 + (p_j - p_ref,i) / rho_j^2) grad W_ij. The
    /// difference form plus 2 (p_i - p_ref,i) sum_j V_j grad W_ij: a
    /// repulsion that keeps the particles apart (never tensile) whose
    /// strength is the local pressure range, O(h), not the pressure level;
    /// at a surface (p_ref = 0) the paper's form.
    LocalReference,
}

/// What a wall or gate particle's PPE source keeps of its sign.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum WallSourceKind {
    /// The whole source clamped at zero: a wall pushes, never pulls.
    #[default]
    CompressionOnly,
    /// Only the density-invariant term clamped (a partly wetted wall's
    /// density deficit is missing fluid); the velocity divergence keeps
    /// both signs, so a wall the flow leaves can pull.
    DensityClamped,
    /// No clamp: the wall row is a fluid row.
    Unclamped,
}

/// The pressure condition at the free surface.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum FreeSurfacePressure {
    /// p = 0 on every marked particle (paper eq. 17): the surface sits on
    /// the particles, half a spacing inside the water.
    #[default]
    Zero,
    /// A marked fluid particle is an unknown; the part of its support that
    /// no particle fills is air at p = 0 (its share of the full lattice's
    /// Laplacian diagonal stays on the row), so p = 0 lies beyond the
    /// particles, where the water ends (docs/stabilisation.md).
    AirGhost,
}

#[derive(Clone, Copy, Debug, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum ShiftingKind {
    None,
    Fickian,
    FickianVelocity,
}

fn d_h_over_dr() -> f64 {
    1.2
}
fn d_beta() -> f64 {
    0.98
}
/// The paper preset's CFL number (docs/method.md, "Fluid and time step").
pub const PAPER_CFL: f64 = 0.2;
/// The stabilised preset's: twice the paper's. The surge fronts of both
/// experiments stay within their noise up to CFL 0.8
/// (reports/cfl_stabilised), and, with the gravity-wave bound below, so
/// does the right-wall pressure noise of experiment 1 at dr 0.003 m: 0.301
/// / 0.354 / 0.360 rho0 g H at CFL 0.4 against 0.304 / 0.347 / 0.394 at
/// 0.2, over relaxations 0.045 / 0.05 / 0.055 (docs/stabilisation.md).
/// The standing wave's failure at CFL 0.3-0.4 was a gravity-wave limit,
/// bounded by `STABILISED_GRAVITY_WAVE`, not a CFL one.
pub const STABILISED_CFL: f64 = 0.4;
/// The stabilised preset's gravity-wave number. The standing wave (d = 0.1
/// m) fails above a step of 0.62-0.75 dr / sqrt(g d) at d/dr = 30 to 60,
/// whatever the CFL number; 0.5 holds it at CFL 0.4 (docs/stabilisation.md).
/// The paper preset has none: its runs stay as they were.
pub const STABILISED_GRAVITY_WAVE: f64 = 0.5;

impl Numerics {
    /// The gravity-wave number in force, if any.
    pub fn gravity_wave_bound(&self) -> Option<f64> {
        match (self.gravity_wave_number, self.scheme) {
            (Some(c), _) => (c > 0.0).then_some(c),
            (None, SchemePreset::Paper) => None,
            (None, SchemePreset::Stabilised) => Some(STABILISED_GRAVITY_WAVE),
        }
    }

    /// The neighbour lists' skin in h: the scene's, else the preset's.
    pub fn neighbour_skin(&self) -> f64 {
        self.neighbour_skin_h.unwrap_or(match self.scheme {
            SchemePreset::Paper => (2.2 * self.cfl_number()).max(0.5),
            SchemePreset::Stabilised => 0.2,
        })
    }

    /// The CFL number of the time-step rule: the scene's, else the preset's.
    pub fn cfl_number(&self) -> f64 {
        self.cfl.unwrap_or(match self.scheme {
            SchemePreset::Paper => PAPER_CFL,
            SchemePreset::Stabilised => STABILISED_CFL,
        })
    }
}
fn d_visc() -> f64 {
    0.125
}
fn d_force() -> f64 {
    0.25
}
fn d_dt_max() -> f64 {
    1e-3
}
fn d_dt_min() -> f64 {
    1e-8
}
fn d_tol() -> f64 {
    1e-6
}
fn d_maxit() -> usize {
    2000
}
fn d_omega() -> f64 {
    1.4
}

fn d_amg_reuse_steps() -> usize {
    10
}
// Defaults are left out of a scene's serialised form, so that the case
// hashes of scenes that do not set them stay what they were.
fn is_default_amg_reuse_steps(v: &usize) -> bool {
    *v == d_amg_reuse_steps()
}

/// What a step reuses of the AMG hierarchy built at an earlier step.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum AmgReuse {
    /// A new hierarchy every step.
    #[default]
    None,
    /// The aggregates kept, the coarse matrices recomputed.
    Aggregates,
    /// The coarse levels kept, only the fine matrix replaced.
    Hierarchy,
}

/// Preconditioner of the PPE solve (see `linear_solver`).
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum PpePreconditioner {
    #[default]
    Ssor,
    Jacobi,
    /// Aggregation AMG, W-cycle with one Gauss-Seidel sweep each way
    /// (`amg`): iterations nearly independent of dr.
    Amg,
    /// Block ILU(0) (`ilu`): the incomplete LU with no fill of each SSOR
    /// block.
    Ilu0,
    /// SSOR below `amg::AUTO_AMG_UNKNOWNS` unknowns, AMG from there (a
    /// function of the system's size only).
    Auto,
}

impl Default for Numerics {
    fn default() -> Self {
        Numerics {
            h_over_dr: d_h_over_dr(),
            free_surface_beta: d_beta(),
            cfl: None,
            viscous_number: d_visc(),
            force_number: d_force(),
            gravity_wave_number: None,
            dt_max_s: d_dt_max(),
            dt_min_s: d_dt_min(),
            ppe_tolerance: d_tol(),
            ppe_max_iterations: d_maxit(),
            ppe_preconditioner: None,
            ppe_ssor_omega: d_omega(),
            ppe_amg_reuse: None,
            ppe_amg_reuse_steps: d_amg_reuse_steps(),
            time_shift_s: 0.0,
            wall_reflection: true,
            drop_clear_gate: true,
            scheme: SchemePreset::Paper,
            free_surface: None,
            free_surface_divergence: d_div_r(),
            ppe_source: None,
            ppe_relaxation: d_relax(),
            pressure_gradient: None,
            kernel_correction: None,
            shifting: None,
            shifting_coefficient: None,
            shifting_surface_coefficient: None,
            shifting_max_dr: None,
            shifting_velocity_correction: true,
            clamp_negative_pressure: None,
            wall_source: None,
            free_surface_pressure: None,
            free_surface_gradient: None,
            ppe_laplacian: None,
            neighbour_skin_h: None,
            sampling: None,
            periodic_pressure_level_pa: 0.0,
        }
    }
}

/// One problem in a scene: the dotted path of the field and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

impl Scene {
    /// Every probe column of the time series, in order: the one list that
    /// names the columns and computes the values.
    pub fn probe_list(&self) -> Vec<crate::probes::Probe> {
        use crate::probes::Probe;
        let p = &self.probes;
        let mut v = Vec::new();
        if p.front {
            v.push(Probe::Front);
        }
        v.extend(p.gauges_x_m.iter().map(|&x_m| Probe::Gauge { x_m }));
        if p.left_wall_height {
            v.push(Probe::LeftWallHeight);
        }
        v.extend(p.pressure.iter().map(|s| Probe::Pressure {
            name: s.name.clone(),
            x_m: s.x_m,
            y_m: s.y_m,
        }));
        if p.energy {
            v.push(Probe::KineticEnergy);
            v.push(Probe::PotentialEnergy);
        }
        v
    }

    /// Name of every probe column in the time series, in order.
    pub fn probe_names(&self) -> Vec<String> {
        self.probe_list().iter().map(|p| p.name()).collect()
    }

    /// Physical checks of the scene itself (no spacing needed).
    pub fn validate(&self) -> Result<(), Vec<SceneError>> {
        let mut errs = Vec::new();
        let mut need = |ok: bool, field: &str, msg: String| {
            if !ok {
                errs.push(SceneError {
                    field: field.to_string(),
                    message: msg,
                });
            }
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        need(
            !self.name.trim().is_empty(),
            "name",
            "must be a non-empty string".into(),
        );
        need(
            pos(self.end_time_s) && self.end_time_s <= 100.0,
            "end_time_s",
            format!("is {}; allowed: 0 < end_time_s <= 100", self.end_time_s),
        );
        let t = &self.tank;
        need(
            pos(t.length_m) && t.length_m <= 100.0,
            "tank.length_m",
            format!("is {}; allowed: 0 < length_m <= 100", t.length_m),
        );
        need(
            pos(t.height_m) && t.height_m <= 100.0,
            "tank.height_m",
            format!("is {}; allowed: 0 < height_m <= 100", t.height_m),
        );
        let c = &self.column;
        need(
            pos(c.width_m),
            "column.width_m",
            format!("is {}; allowed: > 0", c.width_m),
        );
        need(
            pos(c.height_m),
            "column.height_m",
            format!("is {}; allowed: > 0", c.height_m),
        );
        need(
            c.x0_m.is_finite() && c.x0_m >= 0.0 && c.x0_m + c.width_m <= t.length_m + 1e-12,
            "column.x0_m",
            format!(
                "column spans x = {} .. {} m; allowed: inside the tank, 0 .. {} m",
                c.x0_m,
                c.x0_m + c.width_m,
                t.length_m
            ),
        );
        need(
            c.height_m <= t.height_m + 1e-12,
            "column.height_m",
            format!(
                "is {} m; allowed: at most the tank height {} m",
                c.height_m, t.height_m
            ),
        );
        if let Some(Surface::Cosine {
            amplitude_m,
            wavelength_m,
        }) = &c.surface
        {
            need(
                amplitude_m.is_finite() && *amplitude_m >= 0.0 && *amplitude_m < c.height_m,
                "column.surface.amplitude_m",
                format!(
                    "is {amplitude_m}; allowed: 0 <= amplitude_m < column.height_m = {}",
                    c.height_m
                ),
            );
            need(
                pos(*wavelength_m),
                "column.surface.wavelength_m",
                format!("is {wavelength_m}; allowed: > 0"),
            );
            need(
                c.height_m + amplitude_m <= t.height_m + 1e-12,
                "column.surface.amplitude_m",
                format!(
                    "the crest, {} m, is above the tank height {} m",
                    c.height_m + amplitude_m,
                    t.height_m
                ),
            );
        }
        if let Some(InitialVelocity::TaylorGreen {
            speed_m_s,
            wavelength_m,
        }) = &c.velocity
        {
            need(
                speed_m_s.is_finite() && speed_m_s.abs() <= 100.0,
                "column.velocity.speed_m_s",
                format!("is {speed_m_s}; allowed: |speed_m_s| <= 100"),
            );
            need(
                pos(*wavelength_m),
                "column.velocity.wavelength_m",
                format!("is {wavelength_m}; allowed: > 0"),
            );
        }
        if t.periodic {
            let fills = c.x0_m == 0.0
                && (c.width_m - t.length_m).abs() < 1e-12
                && (c.height_m - t.height_m).abs() < 1e-12
                && matches!(c.surface, None | Some(Surface::Flat));
            need(
                fills,
                "tank.periodic",
                "a periodic box must be filled by a flat column: column.x0_m = 0, \
                 column.width_m = tank.length_m, column.height_m = tank.height_m"
                    .into(),
            );
            need(
                self.gate.kind == GateKind::None && self.obstacles.is_empty(),
                "tank.periodic",
                "a periodic box has no gate and no obstacles".into(),
            );
        }
        match self.gate.kind {
            GateKind::Lifted => {
                let s = self.gate.speed_m_s.unwrap_or(f64::NAN);
                need(
                    pos(s) && s <= 100.0,
                    "gate.speed_m_s",
                    format!(
                        "is {:?}; a lifted gate needs 0 < speed_m_s <= 100",
                        self.gate.speed_m_s
                    ),
                );
                need(
                    c.x0_m + c.width_m < t.length_m,
                    "gate.kind",
                    "a lifted gate stands at the column's right face, which must be inside the tank"
                        .into(),
                );
            }
            GateKind::None | GateKind::Instant => need(
                self.gate.speed_m_s.is_none(),
                "gate.speed_m_s",
                "only a gate of kind \"lifted\" has a speed".into(),
            ),
        }
        if let Some(hg) = self.gate.height_m {
            need(pos(hg), "gate.height_m", format!("is {hg}; allowed: > 0"));
        }
        for (k, o) in self.obstacles.iter().enumerate() {
            let f = |n: &str| format!("obstacles[{k}].{n}");
            need(
                pos(o.width_m),
                &f("width_m"),
                format!("is {}; allowed: > 0", o.width_m),
            );
            need(
                pos(o.height_m),
                &f("height_m"),
                format!("is {}; allowed: > 0", o.height_m),
            );
            need(
                o.x0_m >= 0.0 && o.x0_m + o.width_m <= t.length_m && o.y0_m >= 0.0,
                &f("x0_m"),
                format!(
                    "obstacle spans x = {} .. {} m, y from {} m; allowed: inside the tank",
                    o.x0_m,
                    o.x0_m + o.width_m,
                    o.y0_m
                ),
            );
            let overlap = o.x0_m < c.x0_m + c.width_m
                && o.x0_m + o.width_m > c.x0_m
                && o.y0_m < c.height_m
                && o.y0_m + o.height_m > 0.0;
            need(
                !overlap,
                &f("x0_m"),
                "obstacle overlaps the water column; allowed: disjoint bodies".into(),
            );
        }
        let f = &self.fluid;
        need(
            pos(f.density_kg_m3),
            "fluid.density_kg_m3",
            format!("is {}; allowed: > 0", f.density_kg_m3),
        );
        need(
            f.kinematic_viscosity_m2_s.is_finite() && f.kinematic_viscosity_m2_s >= 0.0,
            "fluid.kinematic_viscosity_m2_s",
            format!("is {}; allowed: >= 0", f.kinematic_viscosity_m2_s),
        );
        need(
            f.gravity_m_s2.is_finite() && f.gravity_m_s2 >= 0.0,
            "fluid.gravity_m_s2",
            format!("is {}; allowed: >= 0 (pointing down)", f.gravity_m_s2),
        );
        let p = &self.probes;
        need(
            pos(p.sample_interval_s) && p.sample_interval_s <= self.end_time_s.max(0.0),
            "probes.sample_interval_s",
            format!(
                "is {}; allowed: 0 < sample_interval_s <= end_time_s",
                p.sample_interval_s
            ),
        );
        for (k, x) in p.gauges_x_m.iter().enumerate() {
            need(
                x.is_finite() && *x >= 0.0 && *x <= t.length_m,
                &format!("probes.gauges_x_m[{k}]"),
                format!("is {x} m; allowed: inside the tank, 0 .. {} m", t.length_m),
            );
        }
        let mut seen = std::collections::HashSet::new();
        for (k, s) in p.pressure.iter().enumerate() {
            need(
                s.x_m >= 0.0 && s.x_m <= t.length_m && s.y_m >= 0.0 && s.y_m <= t.height_m,
                &format!("probes.pressure[{k}]"),
                format!(
                    "sensor at ({}, {}) m; allowed: inside the tank, 0 .. {} by 0 .. {} m",
                    s.x_m, s.y_m, t.length_m, t.height_m
                ),
            );
            need(
                !s.name.is_empty()
                    && s.name
                        .chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '.'),
                &format!("probes.pressure[{k}].name"),
                format!("is '{}'; allowed: letters, digits, '_' and '.'", s.name),
            );
            need(
                seen.insert(s.name.clone()),
                &format!("probes.pressure[{k}].name"),
                format!("'{}' is used twice; names must be unique", s.name),
            );
        }
        for (k, ts) in self.snapshots.times_s.iter().enumerate() {
            need(
                ts.is_finite() && *ts >= 0.0 && *ts <= self.end_time_s,
                &format!("snapshots.times_s[{k}]"),
                format!("is {ts}; allowed: 0 .. end_time_s = {}", self.end_time_s),
            );
        }
        let n = &self.numerics;
        need(
            n.h_over_dr.is_finite() && n.h_over_dr >= 0.8 && n.h_over_dr <= 2.5,
            "numerics.h_over_dr",
            format!("is {}; allowed: 0.8 ..= 2.5", n.h_over_dr),
        );
        need(
            n.free_surface_beta > 0.5 && n.free_surface_beta < 1.0,
            "numerics.free_surface_beta",
            format!("is {}; allowed: 0.5 < beta < 1", n.free_surface_beta),
        );
        need(
            n.cfl_number() > 0.0 && n.cfl_number() <= 1.0,
            "numerics.cfl",
            format!("is {}; allowed: 0 < cfl <= 1", n.cfl_number()),
        );
        need(
            n.neighbour_skin().is_finite() && n.neighbour_skin() > 0.0 && n.neighbour_skin() <= 5.0,
            "numerics.neighbour_skin_h",
            format!("is {}; allowed: 0 < skin <= 5 (in h)", n.neighbour_skin()),
        );
        need(
            n.viscous_number > 0.0 && n.viscous_number <= 1.0,
            "numerics.viscous_number",
            format!("is {}; allowed: 0 < viscous_number <= 1", n.viscous_number),
        );
        need(
            n.force_number > 0.0 && n.force_number <= 1.0,
            "numerics.force_number",
            format!("is {}; allowed: 0 < force_number <= 1", n.force_number),
        );
        if let Some(c) = n.gravity_wave_number {
            need(
                (0.0..=1.0).contains(&c),
                "numerics.gravity_wave_number",
                format!("is {c}; allowed: 0 <= gravity_wave_number <= 1 (0: no such bound)"),
            );
        }
        need(
            pos(n.dt_max_s) && pos(n.dt_min_s) && n.dt_min_s < n.dt_max_s,
            "numerics.dt_min_s",
            format!(
                "dt_min_s = {}, dt_max_s = {}; allowed: 0 < dt_min_s < dt_max_s",
                n.dt_min_s, n.dt_max_s
            ),
        );
        need(
            n.ppe_tolerance > 0.0 && n.ppe_tolerance < 1.0,
            "numerics.ppe_tolerance",
            format!("is {}; allowed: 0 < ppe_tolerance < 1", n.ppe_tolerance),
        );
        need(
            n.ppe_max_iterations >= 1,
            "numerics.ppe_max_iterations",
            "allowed: >= 1".into(),
        );
        need(
            n.ppe_amg_reuse_steps >= 1,
            "numerics.ppe_amg_reuse_steps",
            "allowed: >= 1 (1: a new AMG hierarchy every step)".into(),
        );
        need(
            n.ppe_ssor_omega > 0.0 && n.ppe_ssor_omega < 2.0,
            "numerics.ppe_ssor_omega",
            format!("is {}; allowed: 0 < ppe_ssor_omega < 2", n.ppe_ssor_omega),
        );
        need(
            n.time_shift_s.is_finite() && n.time_shift_s.abs() < self.end_time_s.max(0.0) + 1.0,
            "numerics.time_shift_s",
            format!(
                "is {}; allowed: |shift| below end_time_s + 1 s",
                n.time_shift_s
            ),
        );
        need(
            n.free_surface_divergence > 0.5 && n.free_surface_divergence < 2.0,
            "numerics.free_surface_divergence",
            format!(
                "is {}; allowed: 0.5 < threshold < 2 (2 inside a full support)",
                n.free_surface_divergence
            ),
        );
        need(
            n.ppe_relaxation >= 0.0 && n.ppe_relaxation <= 1.0,
            "numerics.ppe_relaxation",
            format!("is {}; allowed: 0 ..= 1", n.ppe_relaxation),
        );
        if let Some(a) = n.shifting_coefficient {
            need(
                (0.0..=10.0).contains(&a),
                "numerics.shifting_coefficient",
                format!("is {a}; allowed: 0 ..= 10"),
            );
        }
        if let Some(a) = n.shifting_surface_coefficient {
            need(
                (0.0..=1.0).contains(&a),
                "numerics.shifting_surface_coefficient",
                format!("is {a}; allowed: 0 ..= 1"),
            );
        }
        if let Some(cap) = n.shifting_max_dr {
            need(
                cap > 0.0 && cap <= 0.5,
                "numerics.shifting_max_dr",
                format!("is {cap}; allowed: 0 < cap <= 0.5 spacings"),
            );
        }
        need(
            n.periodic_pressure_level_pa.is_finite()
                && (n.periodic_pressure_level_pa == 0.0 || self.tank.periodic),
            "numerics.periodic_pressure_level_pa",
            format!(
                "is {}; allowed: a finite pressure, and only with tank.periodic = true",
                n.periodic_pressure_level_pa
            ),
        );
        if errs.is_empty() {
            Ok(())
        } else {
            Err(errs)
        }
    }

    /// Checks that need the particle spacing.
    pub fn validate_spacing(&self, spacing_m: f64) -> Result<(), SceneError> {
        let bad = |message: String| SceneError {
            field: "spacing".into(),
            message,
        };
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(bad(format!(
                "is {spacing_m}; allowed: a positive length in m"
            )));
        }
        let c = &self.column;
        let min_side = c.width_m.min(c.height_m);
        if spacing_m > min_side / 4.0 {
            return Err(bad(format!(
                "{spacing_m} m is too coarse for a {} x {} m column; allowed: at most {:.6} m \
                 (4 particles across its smaller side)",
                c.width_m,
                c.height_m,
                min_side / 4.0
            )));
        }
        if self.tank.periodic {
            for (what, side) in [
                ("length_m", self.tank.length_m),
                ("height_m", self.tank.height_m),
            ] {
                let n = side / spacing_m;
                if (n - n.round()).abs() > 1e-6 * n.max(1.0) || n.round() < 8.0 {
                    return Err(bad(format!(
                        "{spacing_m} m does not divide the periodic box's {what} = {side} m into a \
                         whole number (at least 8) of spacings"
                    )));
                }
            }
        }
        let cells = (self.tank.length_m / spacing_m) * (self.tank.height_m / spacing_m);
        if cells > 2.0e7 {
            return Err(bad(format!(
                "{spacing_m} m gives {cells:.3e} lattice sites in the tank; allowed: at most 2e7 \
                 (choose a spacing of at least {:.2e} m)",
                (self.tank.length_m * self.tank.height_m / 2.0e7).sqrt()
            )));
        }
        Ok(())
    }
}

/// Column name of a gauge probe.
pub fn gauge_name(x_m: f64) -> String {
    format!("gauge_x{x_m:.3}_height_m")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn base() -> Scene {
        toml::from_str(
            r#"
            name = "t"
            end_time_s = 1.0
            [tank]
            length_m = 0.584
            height_m = 0.3
            [column]
            width_m = 0.146
            height_m = 0.292
            [probes]
            gauges_x_m = [0.3]
            "#,
        )
        .unwrap()
    }

    #[test]
    fn defaults_are_the_papers() {
        let s = base();
        assert_eq!(s.fluid.density_kg_m3, 1000.0);
        assert_eq!(s.fluid.kinematic_viscosity_m2_s, 1e-6);
        assert_eq!(s.numerics.h_over_dr, 1.2);
        assert_eq!(s.numerics.free_surface_beta, 0.98);
        assert!(s.validate().is_ok());
        assert_eq!(
            s.probe_names(),
            ["front_x_m", "gauge_x0.300_height_m", "left_wall_height_m"]
        );
    }

    #[test]
    fn bad_values_name_their_field() {
        let mut s = base();
        s.end_time_s = -1.0;
        s.numerics.cfl = Some(1.5);
        s.probes.gauges_x_m = vec![0.9];
        s.numerics.ppe_amg_reuse_steps = 0;
        let errs = s.validate().unwrap_err();
        let fields: Vec<_> = errs.iter().map(|e| e.field.as_str()).collect();
        assert!(fields.contains(&"end_time_s"));
        assert!(fields.contains(&"numerics.cfl"));
        assert!(fields.contains(&"numerics.ppe_amg_reuse_steps"));
        assert!(fields.contains(&"probes.gauges_x_m[0]"));
    }

    #[test]
    fn spacing_checks() {
        let s = base();
        assert!(s.validate_spacing(0.003).is_ok());
        assert!(s.validate_spacing(0.0).is_err());
        assert!(s.validate_spacing(-0.01).is_err());
        assert!(s
            .validate_spacing(0.05)
            .unwrap_err()
            .message
            .contains("too coarse"));
        assert!(s
            .validate_spacing(1e-6)
            .unwrap_err()
            .message
            .contains("lattice sites"));
    }
}
