//! Numerical settings of a scene: the time-step rule, the PPE solve and
//! the scheme options, with their defaults and the presets' constants.

use serde::{Deserialize, Serialize};

use super::yes;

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
