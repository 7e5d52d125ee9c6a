//! The physical ingredients of a step, one module each, and the choice of
//! them for a run (`Scheme::of` the scene's `[numerics]`): a preset
//! ("paper" or "stabilised") with any option replaced one by one.
//!
//! Every stage is a plain function that reads the step's constants
//! (`Constants`), the pairs and the particle arrays it names, and writes its
//! own outputs; `solver/mod.rs` lists the stages of a step in order. The
//! formulas, constants and sources are in docs/stabilisation.md.

pub mod boundary;
pub mod density;
pub mod free_surface;
pub mod kernel_correction;
pub mod ppe_laplacian;
pub mod ppe_source;
pub mod pressure_gradient;
pub mod shifting;
pub mod viscosity;

use crate::scene::{
    AmgReuse, FreeSurfaceGradient, FreeSurfaceKind, FreeSurfacePressure, Numerics,
    PpePreconditioner, PpeSourceKind, PressureGradientKind, Sampling, SchemePreset, ShiftingKind,
    WallSourceKind,
};
use ppe_laplacian::PpeLaplacian;
use serde::{Deserialize, Serialize};

/// The step's physical constants, read by every stage.
#[derive(Clone, Copy, Debug)]
pub struct Constants {
    pub dr: f64,
    pub h: f64,
    pub rho0: f64,
    pub nu: f64,
    pub g: f64,
    /// (0.1 h)^2, the Laplacian's regulariser (eq. 7).
    pub eta2: f64,
    /// Inner tank length and wall height (m); the box of a periodic scene.
    pub tank_length: f64,
    pub wall_height: f64,
    /// Periodic box (`tank.periodic`): separations to the nearest image,
    /// no walls.
    pub period: Option<crate::neighbours::Period>,
}

/// Free-surface detection (p = 0 on the particles it marks).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum FreeSurface {
    /// rho* < beta rho0 (paper eq. 17).
    Density { beta: f64 },
    /// div r < threshold (Lee et al. 2008; 2 inside a full 2D support).
    Divergence { threshold: f64 },
}

/// The source of the pressure Poisson equation.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum PpeSource {
    /// (rho0 - rho*) / (rho0 dt^2) (paper eq. 14).
    DensityInvariant,
    /// div u* / dt (Cummins & Rudman 1999; Lind et al. 2012).
    DivergenceFree,
    /// div u* / dt + relaxation (rho0 - rho*) / (rho0 dt^2) (Asai et al. 2012).
    Mixed { relaxation: f64 },
    /// Velocity: div u* / dt; positions: r -= dt^2 grad p_rho / rho with
    /// lap p_rho = relaxation (rho0 - rho*) / (rho0 dt^2), a second solve
    /// of the same matrix (Hu & Adams 2007, their density correction): the
    /// density error is corrected by moving particles, not by a velocity
    /// that the next projection would have to take out again.
    Split { relaxation: f64 },
}

/// Particle shifting after the corrector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shifting {
    None,
    /// delta r = -D grad C (Lind et al. 2012), D = A h^2, or with
    /// `velocity_scaled` D = A h |u_i| dt (Skillen et al. 2013, eq. 13);
    /// capped at `max_dr` dr; with `surface_coefficient` the velocity-scaled
    /// shift takes D = A_s h^2 in the surface layer.
    Fickian {
        coefficient: f64,
        velocity_scaled: bool,
        #[serde(default, skip_serializing_if = "Option::is_none")]
        surface_coefficient: Option<f64>,
        max_dr: f64,
        velocity_correction: bool,
    },
}

/// The choice of every ingredient for one run.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Scheme {
    pub preset: SchemePreset,
    pub free_surface: FreeSurface,
    pub ppe_source: PpeSource,
    pub pressure_gradient: PressureGradientKind,
    pub kernel_correction: bool,
    pub shifting: Shifting,
    /// p <- max(p, 0) after the solve (`boundary::clamp_negative_pressure`).
    #[serde(default)]
    pub clamp_negative_pressure: bool,
    /// The PPE's preconditioner (`linear_solver`, `amg`): numerics, not
    /// physics; every choice solves to the same tolerance.
    #[serde(default)]
    pub ppe_preconditioner: PpePreconditioner,
    /// What a step reuses of an earlier step's AMG hierarchy (numerics:
    /// every choice solves to the same tolerance).
    #[serde(default)]
    pub ppe_amg_reuse: AmgReuse,
    /// Sign rule of the wall and gate rows' source (`ppe_source`).
    #[serde(default)]
    pub wall_source: WallSourceKind,
    /// The free-surface particles' pressure (`pressure_poisson`).
    #[serde(default)]
    pub free_surface_pressure: FreeSurfacePressure,
    /// The free-surface particles' pressure gradient (`pressure_gradient`).
    #[serde(default, skip_serializing_if = "is_as_interior")]
    pub free_surface_gradient: FreeSurfaceGradient,
    /// The PPE's Laplacian (`ppe_laplacian`).
    #[serde(default, skip_serializing_if = "PpeLaplacian::is_shao_lo")]
    pub ppe_laplacian: PpeLaplacian,
    /// How the probes reach their sample times (the time loop in `solver`).
    #[serde(default, skip_serializing_if = "is_land")]
    pub sampling: Sampling,
}

fn is_land(s: &Sampling) -> bool {
    *s == Sampling::Land
}

fn is_as_interior(g: &FreeSurfaceGradient) -> bool {
    *g == FreeSurfaceGradient::AsInterior
}

impl Default for Scheme {
    fn default() -> Self {
        Scheme::of(&Numerics::default())
    }
}

impl Scheme {
    /// The preset's choices, each replaced by the option the scene sets.
    pub fn of(n: &Numerics) -> Scheme {
        let stabilised = n.scheme == SchemePreset::Stabilised;
        // The stabilised preset keeps the paper's free-surface test and
        // uncorrected kernels; its gradient switches to the difference form
        // where p < 0, its surface particles get the flat surface's lift,
        // and its shift follows the speed (docs/stabilisation.md has the
        // measurements behind each).
        let free_surface = n.free_surface.unwrap_or(FreeSurfaceKind::Density);
        let ppe_source = n.ppe_source.unwrap_or(if stabilised {
            PpeSourceKind::Mixed
        } else {
            PpeSourceKind::DensityInvariant
        });
        let shifting = n.shifting.unwrap_or(if stabilised {
            ShiftingKind::FickianVelocity
        } else {
            ShiftingKind::None
        });
        Scheme {
            preset: n.scheme,
            free_surface: match free_surface {
                FreeSurfaceKind::Density => FreeSurface::Density {
                    beta: n.free_surface_beta,
                },
                FreeSurfaceKind::Divergence => FreeSurface::Divergence {
                    threshold: n.free_surface_divergence,
                },
            },
            ppe_source: match ppe_source {
                PpeSourceKind::DensityInvariant => PpeSource::DensityInvariant,
                PpeSourceKind::DivergenceFree => PpeSource::DivergenceFree,
                PpeSourceKind::Mixed => PpeSource::Mixed {
                    relaxation: n.ppe_relaxation,
                },
                PpeSourceKind::Split => PpeSource::Split {
                    relaxation: n.ppe_relaxation,
                },
            },
            pressure_gradient: n.pressure_gradient.unwrap_or(if stabilised {
                PressureGradientKind::TensileSwitch
            } else {
                PressureGradientKind::Symmetric
            }),
            kernel_correction: n.kernel_correction.unwrap_or(false),
            clamp_negative_pressure: n.clamp_negative_pressure.unwrap_or(false),
            wall_source: n.wall_source.unwrap_or_default(),
            free_surface_pressure: n.free_surface_pressure.unwrap_or_default(),
            ppe_laplacian: n.ppe_laplacian.unwrap_or_default(),
            free_surface_gradient: n.free_surface_gradient.unwrap_or(if stabilised {
                FreeSurfaceGradient::LiftScaled
            } else {
                FreeSurfaceGradient::AsInterior
            }),
            // Landing steps buy nothing physical (issue 29: 16 % of the
            // stabilised preset's steps); the paper preset keeps its steps.
            sampling: n.sampling.unwrap_or(if stabilised {
                Sampling::Interpolate
            } else {
                Sampling::Land
            }),
            // The paper preset keeps the solver its results were made with;
            // the stabilised one takes AMG where it is faster.
            ppe_preconditioner: n.ppe_preconditioner.unwrap_or(if stabilised {
                PpePreconditioner::Auto
            } else {
                PpePreconditioner::Ssor
            }),
            // The stabilised preset keeps the coarse levels between full
            // set-ups (docs/stabilisation.md: the set-up is a sixth of a
            // solve at 76,000 unknowns, the reuse costs 0-4 % iterations).
            ppe_amg_reuse: n.ppe_amg_reuse.unwrap_or(if stabilised {
                AmgReuse::Hierarchy
            } else {
                AmgReuse::None
            }),
            shifting: match shifting {
                ShiftingKind::None => Shifting::None,
                ShiftingKind::Fickian => Shifting::Fickian {
                    coefficient: n.shifting_coefficient.unwrap_or(0.01),
                    velocity_scaled: false,
                    surface_coefficient: None,
                    max_dr: n.shifting_max_dr.unwrap_or(0.05),
                    velocity_correction: n.shifting_velocity_correction,
                },
                ShiftingKind::FickianVelocity => Shifting::Fickian {
                    coefficient: n.shifting_coefficient.unwrap_or(2.0),
                    velocity_scaled: true,
                    // The preset's surface layer keeps the constant shift
                    // (a speed-scaled one stirs a p = 0 top row).
                    surface_coefficient: n
                        .shifting_surface_coefficient
                        .or(stabilised.then_some(0.01)),
                    max_dr: n.shifting_max_dr.unwrap_or(0.5),
                    velocity_correction: n.shifting_velocity_correction,
                },
            },
        }
    }

    /// Whether any stage needs the velocity divergence at r*.
    pub fn needs_divergence(&self) -> bool {
        !matches!(self.ppe_source, PpeSource::DensityInvariant)
    }

    /// Whether the free-surface particles are solved with air at p = 0 in
    /// their empty support (`pressure_poisson`, `pressure_gradient`).
    pub fn air_ghost(&self) -> bool {
        self.free_surface_pressure == FreeSurfacePressure::AirGhost
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn presets_and_single_options() {
        let mut n = Numerics::default();
        let paper = Scheme::of(&n);
        assert_eq!(paper.free_surface, FreeSurface::Density { beta: 0.98 });
        assert_eq!(paper.ppe_source, PpeSource::DensityInvariant);
        assert_eq!(paper.pressure_gradient, PressureGradientKind::Symmetric);
        assert!(!paper.kernel_correction);
        assert_eq!(paper.shifting, Shifting::None);
        // One option on top of the paper preset changes that option only.
        n.shifting = Some(ShiftingKind::Fickian);
        let one = Scheme::of(&n);
        assert!(matches!(one.shifting, Shifting::Fickian { .. }));
        assert_eq!(one.ppe_source, paper.ppe_source);
        assert_eq!(one.free_surface, paper.free_surface);
        n.shifting = None;
        n.scheme = SchemePreset::Stabilised;
        let st = Scheme::of(&n);
        assert_eq!(st.ppe_source, PpeSource::Mixed { relaxation: 0.05 });
        assert_eq!(
            st.shifting,
            Shifting::Fickian {
                coefficient: 2.0,
                velocity_scaled: true,
                surface_coefficient: Some(0.01),
                max_dr: 0.5,
                velocity_correction: true,
            }
        );
        assert_eq!(st.pressure_gradient, PressureGradientKind::TensileSwitch);
        assert_eq!(st.free_surface_gradient, FreeSurfaceGradient::LiftScaled);
        assert_eq!(paper.free_surface_gradient, FreeSurfaceGradient::AsInterior);
        assert_eq!(st.free_surface, paper.free_surface);
        // The constant shift keeps its own cap; the speed-scaled one on the
        // paper preset has no surface rule unless asked.
        n.shifting = Some(ShiftingKind::Fickian);
        assert!(
            matches!(Scheme::of(&n).shifting, Shifting::Fickian { max_dr, surface_coefficient: None, .. } if max_dr == 0.05)
        );
        n.scheme = SchemePreset::Paper;
        n.shifting = Some(ShiftingKind::FickianVelocity);
        assert!(matches!(
            Scheme::of(&n).shifting,
            Shifting::Fickian {
                surface_coefficient: None,
                ..
            }
        ));
        n.scheme = SchemePreset::Stabilised;
        // ... and an option can take a stabilised ingredient back out.
        n.shifting = Some(ShiftingKind::None);
        assert_eq!(Scheme::of(&n).shifting, Shifting::None);
        assert_eq!(st.free_surface_pressure, FreeSurfacePressure::Zero);
        n.free_surface_pressure = Some(FreeSurfacePressure::AirGhost);
        assert_eq!(
            Scheme::of(&n).free_surface_pressure,
            FreeSurfacePressure::AirGhost
        );
        assert_eq!(Scheme::of(&n).ppe_source, st.ppe_source);
    }
}

/// A block of fluid on a square lattice with its pairs, for the stages'
/// tests: `nx` x `ny` particles of spacing `dr`, h = 1.2 dr, cubic spline,
/// rho = rho0 = 1000 and the lattice mass.
#[cfg(test)]
pub(crate) fn test_block(
    nx: usize,
    ny: usize,
    dr: f64,
) -> (
    crate::particles::Particles,
    Vec<Vec<crate::neighbours::Pair>>,
    f64,
) {
    use crate::kernel::{CubicSpline, Kernel};
    use crate::neighbours::{pairs_and_density, CellGrid};
    use crate::particles::{ParticleKind, Particles};
    let h = 1.2 * dr;
    let mut ps = Particles::default();
    for j in 0..ny {
        for i in 0..nx {
            let k = ps.len() as u32;
            ps.push(ParticleKind::Fluid, i as f64 * dr, j as f64 * dr, k);
        }
    }
    let m = crate::geometry::lattice_mass::<CubicSpline>(1000.0, dr, h);
    ps.mass.iter_mut().for_each(|v| *v = m);
    let team = crate::team::Team::new(1);
    let (mut grid, mut order, mut cand) = (CellGrid::default(), Vec::new(), Vec::new());
    let radius = CubicSpline::SUPPORT * h * 1.01;
    grid.sort(&team, &ps.x, &ps.y, radius, &mut order);
    ps.permute(&order, &mut Default::default());
    grid.search(&team, &ps.x, &ps.y, radius, |_| true, &mut cand);
    let mut pairs = Vec::new();
    let mut rho = vec![0.0; ps.len()];
    pairs_and_density::<CubicSpline>(
        &team,
        &ps.x,
        &ps.y,
        h,
        0.01 * h * h,
        &ps.mass,
        &cand,
        None,
        &mut pairs,
        &mut rho,
    );
    ps.rho.iter_mut().for_each(|r| *r = 1000.0);
    (ps, pairs, h)
}

#[cfg(test)]
mod stage_tests {
    use super::*;
    use crate::team::Team;

    /// Pairs at the particles' current positions (the arrays sorted by
    /// cell again, as the search needs).
    fn pairs_of(
        ps: &mut crate::particles::Particles,
        dr: f64,
    ) -> Vec<Vec<crate::neighbours::Pair>> {
        use crate::kernel::{CubicSpline, Kernel};
        let h = 1.2 * dr;
        let team = Team::new(1);
        let mut grid = crate::neighbours::CellGrid::default();
        let (mut order, mut cand) = (Vec::new(), Vec::new());
        let radius = CubicSpline::SUPPORT * h * 1.01;
        grid.sort(&team, &ps.x, &ps.y, radius, &mut order);
        ps.permute(&order, &mut Default::default());
        grid.search(&team, &ps.x, &ps.y, radius, |_| true, &mut cand);
        let (mut pairs, mut rho) = (Vec::new(), vec![0.0; ps.len()]);
        crate::neighbours::pairs_and_density::<CubicSpline>(
            &team,
            &ps.x,
            &ps.y,
            h,
            0.01 * h * h,
            &ps.mass,
            &cand,
            None,
            &mut pairs,
            &mut rho,
        );
        pairs
    }

    /// Interior particles: at least 3 support radii (2.4 h = 2.88 dr) from
    /// every edge of the block.
    fn interior(ps: &crate::particles::Particles, n: usize, dr: f64) -> Vec<usize> {
        let far = 3.0 * dr;
        let top = (n - 1) as f64 * dr;
        (0..ps.len())
            .filter(|&i| {
                let (x, y) = (ps.x[i], ps.y[i]);
                x > far && y > far && x < top - far && y < top - far
            })
            .collect()
    }

    #[test]
    fn corrected_gradients_are_exact_for_a_linear_field_even_at_the_edge() {
        let dr = 0.01;
        let (mut ps, pairs, _) = test_block(14, 14, dr);
        let team = Team::new(2);
        let mut l = Vec::new();
        let fallbacks = kernel_correction::renormalise(&team, &ps, &pairs, None, &mut l);
        // Only the four corners (a quarter of a support) are near-singular.
        assert_eq!(fallbacks, 4);
        let top = 13.0 * dr;
        let is_corner = |i: usize| {
            (ps.x[i] == 0.0 || (ps.x[i] - top).abs() < 1e-12)
                && (ps.y[i] == 0.0 || (ps.y[i] - top).abs() < 1e-12)
        };
        // f = 3 x - 2 y: the corrected difference gradient is (3, -2) at
        // every other particle, on the edges too; the uncorrected one is
        // not at the edge.
        let f: Vec<f64> = (0..ps.len())
            .map(|i| 3.0 * ps.x[i] - 2.0 * ps.y[i])
            .collect();
        let grad = |i: usize, l: &[nalgebra::Matrix2<f64>]| {
            let (mut gx, mut gy) = (0.0, 0.0);
            for pr in &pairs[i] {
                let j = pr.j as usize;
                let (wx, wy) = kernel_correction::corrected(l, i, pr);
                let v = ps.mass[j] / ps.rho[j] * (f[j] - f[i]);
                gx += v * wx;
                gy += v * wy;
            }
            (gx, gy)
        };
        for i in (0..ps.len()).filter(|&i| !is_corner(i)) {
            let (gx, gy) = grad(i, &l);
            assert!(
                (gx - 3.0).abs() < 1e-9 && (gy + 2.0).abs() < 1e-9,
                "{i}: ({gx}, {gy})"
            );
        }
        let edge = (0..ps.len())
            .find(|&i| ps.x[i] == 0.0 && ps.y[i] > 0.05)
            .unwrap();
        assert!(
            (grad(edge, &[]).0 - 3.0).abs() > 0.3,
            "uncorrected edge gradient"
        );
        // A free-surface particle keeps the uncorrected gradient (L = I).
        ps.free_surface[edge] = true;
        kernel_correction::renormalise(&team, &ps, &pairs, None, &mut l);
        assert_eq!(l[edge], nalgebra::Matrix2::identity());
    }

    #[test]
    fn position_divergence_is_two_inside_and_marks_the_edges() {
        let dr = 0.01;
        let n = 14;
        let (mut ps, pairs, _) = test_block(n, n, dr);
        let team = Team::new(2);
        let mut div = Vec::new();
        free_surface::position_divergence(&team, &ps, &pairs, None, &mut div);
        for i in interior(&ps, n, dr) {
            assert!((div[i] - 2.0).abs() < 0.03, "interior div r = {}", div[i]);
        }
        let lattice = crate::geometry::lattice_neighbours(2.4);
        free_surface::mark(
            &team,
            FreeSurface::Divergence { threshold: 1.5 },
            1000.0,
            lattice,
            &pairs,
            None,
            &mut ps,
            &mut div,
        );
        for i in 0..ps.len() {
            let edge = ps.x[i] == 0.0 || ps.y[i] == 0.0 || ps.x[i] > 0.129 || ps.y[i] > 0.129;
            if edge {
                assert!(
                    ps.free_surface[i],
                    "edge particle at ({}, {})",
                    ps.x[i], ps.y[i]
                );
            }
            if ps.x[i] > 0.025 && ps.y[i] > 0.025 && ps.x[i] < 0.105 && ps.y[i] < 0.105 {
                assert!(!ps.free_surface[i]);
            }
        }
    }

    /// The PPE rows of a `test_block` (zero source).
    fn assemble_block(
        ppe: &mut crate::pressure_poisson::PressurePoisson,
        team: &Team,
        ps: &crate::particles::Particles,
        pairs: &[Vec<crate::neighbours::Pair>],
        p_old: &[f64],
        air_diagonal: Option<f64>,
        laplacian_correction: &[(f64, f64)],
    ) -> sprs::CsMat<f64> {
        let source = vec![0.0; ps.len()];
        ppe.assemble(
            team,
            &crate::pressure_poisson::PpeInput {
                kind: &ps.kind,
                mass: &ps.mass,
                rho: &ps.rho,
                mirror: &ps.mirror,
                free_surface: &ps.free_surface,
                p_old,
                pairs,
                source: &source,
                air_diagonal,
                rho0: 1000.0,
                laplacian_correction,
            },
        )
    }

    /// The air-ghost free surface: a marked particle's row keeps the full
    /// lattice's diagonal, which an interior row has by itself.
    #[test]
    fn an_air_ghost_row_keeps_the_full_lattice_diagonal() {
        use crate::kernel::CubicSpline;
        use crate::pressure_poisson::{PressurePoisson, NOT_UNKNOWN};
        let (dr, n) = (0.01, 14);
        let (mut ps, pairs, h) = test_block(n, n, dr);
        let team = Team::new(2);
        let full = crate::geometry::lattice_laplacian_diagonal::<CubicSpline>(
            1000.0,
            dr,
            h,
            (0.1 * h) * (0.1 * h),
        );
        let top = (n - 1) as f64 * dr;
        for i in 0..ps.len() {
            ps.free_surface[i] = (ps.y[i] - top).abs() < 1e-12;
        }
        let centre = (0..ps.len())
            .find(|&i| (ps.x[i] - 0.07).abs() < 1e-9 && (ps.y[i] - 0.06).abs() < 1e-9)
            .unwrap();
        let surface = (0..ps.len())
            .find(|&i| (ps.x[i] - 0.07).abs() < 1e-9 && ps.free_surface[i])
            .unwrap();
        let p_old = vec![0.0; ps.len()];
        let mut ppe = PressurePoisson::default();
        let mut assemble = |air: Option<f64>| {
            let a = assemble_block(&mut ppe, &team, &ps, &pairs, &p_old, air, &[]);
            let row = |i: usize| {
                let r = ppe.unknown_of[i];
                (r != NOT_UNKNOWN).then(|| {
                    let view = a.outer_view(r as usize).unwrap();
                    let diag = *a.get(r as usize, r as usize).unwrap();
                    let off: f64 = view
                        .iter()
                        .filter(|e| e.0 != r as usize)
                        .map(|e| -e.1)
                        .sum();
                    (diag, off)
                })
            };
            let out = (row(centre), row(surface), a.rows());
            ppe.recycle(a);
            out
        };
        // eq. 17: the surface row is no unknown; inside, the full diagonal.
        let (inside, none, rows) = assemble(None);
        let (diag, off) = inside.unwrap();
        assert!((diag - full).abs() < 1e-9 * full, "{diag} vs {full}");
        assert!(
            (off - diag).abs() < 1e-9 * diag,
            "interior row sums to zero"
        );
        assert!(none.is_none());
        assert_eq!(rows, ps.len() - n);
        // Air ghosts: the surface row is an unknown with the full diagonal
        // and couplings to its real neighbours only (about 0.68 of it).
        let (_, surf, rows) = assemble(Some(full));
        let (diag, off) = surf.unwrap();
        assert_eq!(rows, ps.len());
        assert!((diag - full).abs() < 1e-9 * full, "{diag} vs {full}");
        assert!(off > 0.6 * full && off < 0.75 * full, "{off} of {full}");
    }

    /// `ppe_laplacian`: under a free surface eq. 7 does not vanish on the
    /// hydrostatic (linear) pressure, the corrected rows do, and in a full
    /// support the correction is zero (eq. 7 is already exact there).
    #[test]
    fn the_corrected_laplacian_is_exact_on_a_linear_pressure_under_the_surface() {
        use crate::pressure_poisson::{PressurePoisson, NOT_UNKNOWN};
        use ppe_laplacian::{correction_vectors, PpeLaplacian};
        let (dr, n) = (0.01, 14);
        let (mut ps, pairs, _) = test_block(n, n, dr);
        let team = Team::new(2);
        let top = (n - 1) as f64 * dr;
        let rho_g = 1000.0 * 9.81;
        let mut p = vec![0.0; ps.len()];
        for i in 0..ps.len() {
            ps.free_surface[i] = (ps.y[i] - top).abs() < 1e-12;
            p[i] = rho_g * (top - ps.y[i]);
        }
        let at = |x: f64, y: f64| {
            (0..ps.len())
                .find(|&i| (ps.x[i] - x).abs() < 1e-9 && (ps.y[i] - y).abs() < 1e-9)
                .unwrap()
        };
        let (below, centre) = (at(0.07, top - dr), at(0.07, 0.06));
        // Row i of A p, and its diagonal (the row's scale).
        let residual = |choice: PpeLaplacian, i: usize| {
            let mut w = Vec::new();
            if !choice.is_shao_lo() {
                correction_vectors(&team, choice, &ps, &pairs, None, &mut w);
            }
            let mut ppe = PressurePoisson::default();
            let a = assemble_block(&mut ppe, &team, &ps, &pairs, &p, None, &w);
            let r = ppe.unknown_of[i];
            assert_ne!(r, NOT_UNKNOWN);
            let view = a.outer_view(r as usize).unwrap();
            let ap: f64 = view
                .iter()
                .map(|(c, v)| v * p[ppe.particle_of[c] as usize])
                .sum();
            (ap, *a.get(r as usize, r as usize).unwrap(), w)
        };
        let (eq7, diag, _) = residual(PpeLaplacian::ShaoLo, below);
        let scale = diag * rho_g * dr;
        // Eq. 7's first-order error (docs/stabilisation.md section 3).
        assert!(
            eq7.abs() > 0.01 * scale,
            "eq. 7 residual {eq7:.3e} of {scale:.3e}"
        );
        for choice in [PpeLaplacian::CorrectedSurface, PpeLaplacian::Corrected] {
            let (fixed, _, _) = residual(choice, below);
            assert!(
                fixed.abs() < 1e-9 * scale,
                "{choice:?}: {fixed:.3e} of {scale:.3e}"
            );
        }
        // A full support: eq. 7 is exact, the correction vanishes.
        let (inside, diag_c, _) = residual(PpeLaplacian::ShaoLo, centre);
        assert!(inside.abs() < 1e-9 * diag_c * rho_g * dr, "{inside:.3e}");
        let (_, _, w) = residual(PpeLaplacian::Corrected, centre);
        let wn = (w[centre].0.hypot(w[centre].1)) * dr;
        let (_, _, w_surface) = residual(PpeLaplacian::CorrectedSurface, centre);
        assert!(wn < 1e-9 * diag_c, "|w| dr = {wn:.3e} against {diag_c:.3e}");
        assert_eq!(w_surface[centre], (0.0, 0.0), "no free-surface neighbour");
        assert!(w_surface[below] != (0.0, 0.0));
    }

    /// With air ghosts a marked particle feels its neighbours' pressure
    /// only: in a uniform pressure its push is half the symmetric form's
    /// (whose p_i term doubles it), and an interior particle feels none.
    #[test]
    fn an_air_ghost_surface_particle_is_pushed_by_its_neighbours_pressure_only() {
        let (dr, n) = (0.01, 14);
        let (mut ps, pairs, _) = test_block(n, n, dr);
        let team = Team::new(2);
        let top = (n - 1) as f64 * dr;
        for i in 0..ps.len() {
            ps.free_surface[i] = (ps.y[i] - top).abs() < 1e-12;
            ps.p[i] = 100.0;
        }
        let surface = (0..ps.len())
            .find(|&i| (ps.x[i] - 0.07).abs() < 1e-9 && ps.free_surface[i])
            .unwrap();
        let centre = (0..ps.len())
            .find(|&i| (ps.x[i] - 0.07).abs() < 1e-9 && (ps.y[i] - 0.06).abs() < 1e-9)
            .unwrap();
        let push = |air: bool| {
            let mut q = ps.clone();
            pressure_gradient::correct_velocity(
                &team,
                PressureGradientKind::Symmetric,
                air,
                1.0,
                &mut q,
                &pairs,
                &[],
                pressure_gradient::SurfaceGradient::AsInterior,
                &mut Vec::new(),
            );
            (q.vy[surface], q.vx[centre].hypot(q.vy[centre]))
        };
        let (plain, plain_inside) = push(false);
        let (ghost, ghost_inside) = push(true);
        assert!(
            plain > 0.0,
            "a uniform pressure pushes the surface out: {plain}"
        );
        assert!(
            (ghost - 0.5 * plain).abs() < 1e-9 * plain,
            "{ghost} vs {plain}"
        );
        assert!(plain_inside < 1e-9 * plain && ghost_inside < 1e-9 * plain);
    }

    /// One corrector step of `form` (dt = 1, rho = 1000) from rest; the
    /// velocity it gives each particle.
    fn pushed(
        ps: &crate::particles::Particles,
        pairs: &[Vec<crate::neighbours::Pair>],
        form: PressureGradientKind,
        surface: pressure_gradient::SurfaceGradient,
    ) -> crate::particles::Particles {
        let mut q = ps.clone();
        q.vx.iter_mut().for_each(|v| *v = 0.0);
        q.vy.iter_mut().for_each(|v| *v = 0.0);
        pressure_gradient::correct_velocity(
            &Team::new(2),
            form,
            false,
            1.0,
            &mut q,
            pairs,
            &[],
            surface,
            &mut Vec::new(),
        );
        q
    }

    /// Sun et al.'s switch: a uniform negative pressure on a disturbed
    /// lattice pulls its particles (the symmetric form's 2 p_i sum V grad W,
    /// the tensile instability) but pushes nobody with the switch, which
    /// takes the difference form there; a positive one acts as in eq. 15.
    #[test]
    fn the_tensile_switch_takes_the_pull_out_of_negative_pressure() {
        let (dr, n) = (0.01, 14);
        let (mut ps, _, _) = test_block(n, n, dr);
        // Disturb the lattice (a fixed pattern), then pairs again.
        for i in 0..ps.len() {
            ps.x[i] += 0.1 * dr * ((i * 7 % 11) as f64 / 11.0 - 0.5);
            ps.y[i] += 0.1 * dr * ((i * 5 % 13) as f64 / 13.0 - 0.5);
        }
        let pairs = pairs_of(&mut ps, dr);
        let inner = interior(&ps, n, dr);
        for level in [-100.0, 100.0] {
            ps.p.iter_mut().for_each(|p| *p = level);
            let sym = pushed(
                &ps,
                &pairs,
                PressureGradientKind::Symmetric,
                pressure_gradient::SurfaceGradient::AsInterior,
            );
            let sw = pushed(
                &ps,
                &pairs,
                PressureGradientKind::TensileSwitch,
                pressure_gradient::SurfaceGradient::AsInterior,
            );
            let biggest = |q: &crate::particles::Particles| {
                inner
                    .iter()
                    .map(|&i| q.vx[i].hypot(q.vy[i]))
                    .fold(0.0, f64::max)
            };
            assert!(biggest(&sym) > 1e-3, "{level}: symmetric {}", biggest(&sym));
            if level < 0.0 {
                assert!(biggest(&sw) < 1e-12, "switch {}", biggest(&sw));
            } else {
                for &i in &inner {
                    assert_eq!((sw.vx[i], sw.vy[i]), (sym.vx[i], sym.vy[i]));
                }
            }
        }
    }

    /// Hydrostatic pressure under a p = 0 top row: eq. 15 lifts the row by
    /// about half of g; scaled by the flat surface's lift it is held at g
    /// (and the rows below are left as they were).
    #[test]
    fn a_lift_scaled_top_row_is_held_at_g() {
        use crate::kernel::{CubicSpline, Kernel};
        let (dr, n, g) = (0.01, 14, 9.81);
        let (mut ps, pairs, h) = test_block(n, n, dr);
        // Densities of the truncated lattice (test_block sets rho0).
        let m = ps.mass[0];
        for i in 0..ps.len() {
            ps.rho[i] = m * CubicSpline::w(0.0, h)
                + pairs[i]
                    .iter()
                    .map(|pr| {
                        let j = pr.j as usize;
                        m * CubicSpline::w((ps.x[i] - ps.x[j]).hypot(ps.y[i] - ps.y[j]), h)
                    })
                    .sum::<f64>();
        }
        let top = (n - 1) as f64 * dr;
        for i in 0..ps.len() {
            ps.free_surface[i] = (ps.y[i] - top).abs() < 1e-12;
            ps.p[i] = 1000.0 * g * (top - ps.y[i]);
        }
        let lift = crate::geometry::flat_surface_lift::<CubicSpline>(dr, h);
        let mid = |y: f64| {
            (0..ps.len())
                .find(|&i| (ps.x[i] - 0.07).abs() < 1e-9 && (ps.y[i] - y).abs() < 1e-9)
                .unwrap()
        };
        let (surface, below) = (mid(top), mid(top - 3.0 * dr));
        let plain = pushed(
            &ps,
            &pairs,
            PressureGradientKind::Symmetric,
            pressure_gradient::SurfaceGradient::AsInterior,
        );
        let scaled = pushed(
            &ps,
            &pairs,
            PressureGradientKind::Symmetric,
            pressure_gradient::SurfaceGradient::LiftScaled { lift },
        );
        assert!(
            (plain.vy[surface] / g - 0.5).abs() < 0.05,
            "{}",
            plain.vy[surface] / g
        );
        assert!(
            (scaled.vy[surface] / g - 1.0).abs() < 0.02,
            "{}",
            scaled.vy[surface] / g
        );
        assert!(scaled.vx[surface].abs() < 1e-9 * g);
        assert_eq!(scaled.vy[below], plain.vy[below]);
    }

    #[test]
    fn a_wall_rows_source_keeps_the_sign_its_rule_allows() {
        use crate::particles::ParticleKind;
        use crate::scene::WallSourceKind;
        let dr = 0.01;
        let n = 14;
        let (mut ps, pairs, _) = test_block(n, n, dr);
        let team = Team::new(2);
        let (dt, rho0, relaxation) = (1e-3, 1000.0, 0.05);
        // An expanding flow (div u = 2: divergence term -2 / dt) and a
        // density deficit at particle 0: both terms negative there.
        for i in 0..ps.len() {
            ps.vx[i] = 2.0 * ps.x[i];
        }
        let k = n * (n / 2) + n / 2;
        ps.rho[k] = 990.0;
        let dens = relaxation * (990.0 - rho0) / (rho0 * dt * dt);
        let rule = PpeSource::Mixed { relaxation };
        let src = |ps: &crate::particles::Particles, wall| {
            let mut out = Vec::new();
            ppe_source::source(&team, rule, wall, rho0, dt, ps, &pairs, &[], &mut out);
            out[k]
        };
        let fluid = src(&ps, WallSourceKind::CompressionOnly);
        assert!(fluid < dens && dens < 0.0, "{fluid} {dens}");
        ps.kind[k] = ParticleKind::Wall;
        assert_eq!(src(&ps, WallSourceKind::CompressionOnly), 0.0);
        let d = src(&ps, WallSourceKind::DensityClamped);
        assert!((d - (fluid - dens)).abs() < 1e-9 * fluid.abs(), "{d}");
        assert_eq!(src(&ps, WallSourceKind::Unclamped), fluid);
        // Compression passes every rule unchanged.
        for i in 0..ps.len() {
            ps.vx[i] = -2.0 * ps.x[i];
        }
        ps.rho[k] = rho0;
        let c = src(&ps, WallSourceKind::CompressionOnly);
        assert!(c > 0.0);
        for wall in [WallSourceKind::DensityClamped, WallSourceKind::Unclamped] {
            assert_eq!(src(&ps, wall), c);
        }
    }

    #[test]
    fn divergence_free_source_is_minus_div_u_over_dt() {
        let dr = 0.01;
        let n = 14;
        let (mut ps, pairs, _) = test_block(n, n, dr);
        let team = Team::new(2);
        let dt = 1e-3;
        // u = (2 x, 0): div u = 2; u = (x, -y): div u = 0.
        for (a, b, div) in [(2.0, 0.0, 2.0), (1.0, -1.0, 0.0)] {
            for i in 0..ps.len() {
                ps.vx[i] = a * ps.x[i];
                ps.vy[i] = b * ps.y[i];
            }
            let mut src = Vec::new();
            ppe_source::source(
                &team,
                PpeSource::DivergenceFree,
                crate::scene::WallSourceKind::CompressionOnly,
                1000.0,
                dt,
                &ps,
                &pairs,
                &[],
                &mut src,
            );
            for i in interior(&ps, n, dr) {
                assert!(
                    (src[i] + div / dt).abs() < 0.02 / dt,
                    "source {} for div {div}",
                    src[i]
                );
            }
            // Mixed adds relaxation times the density term (rho = rho0: 0).
            let mut mixed = Vec::new();
            ps.rho[0] = 1010.0;
            ppe_source::source(
                &team,
                PpeSource::Mixed { relaxation: 0.1 },
                crate::scene::WallSourceKind::CompressionOnly,
                1000.0,
                dt,
                &ps,
                &pairs,
                &[],
                &mut mixed,
            );
            ppe_source::source(
                &team,
                PpeSource::DivergenceFree,
                crate::scene::WallSourceKind::CompressionOnly,
                1000.0,
                dt,
                &ps,
                &pairs,
                &[],
                &mut src,
            );
            let want = src[0] + 0.1 * 10.0 / (1000.0 * dt * dt);
            assert!((mixed[0] - want).abs() < 1e-9 * want.abs());
            ps.rho[0] = 1000.0;
        }
    }

    /// A 14 x 14 lattice with particle `pick(lattice)` moved 0.9 dr towards
    /// its right neighbour, the top row marked free surface when
    /// `surface`, shifted once (A = 0.01, cap 0.05 dr). Returns the pair's
    /// gap before and after (in dr), whether the pair moved apart along x,
    /// and how far a lattice particle far from the pair moved (m).
    fn shift_a_clumped_pair(
        surface: bool,
        pick: impl Fn(&[usize], &crate::particles::Particles) -> usize,
    ) -> (f64, f64, bool, f64) {
        use crate::kernel::CubicSpline;
        let dr = 0.01;
        let n = 14;
        let (mut ps, pairs, h) = test_block(n, n, dr);
        let team = Team::new(2);
        let c = Constants {
            dr,
            h,
            rho0: 1000.0,
            nu: 1e-6,
            g: 9.81,
            eta2: 0.01 * h * h,
            tank_length: 10.0,
            wall_height: 10.0,
            period: None,
        };
        let inner = interior(&ps, n, dr);
        let i = pick(&inner, &ps);
        let j = (0..ps.len())
            .find(|&j| (ps.x[j] - ps.x[i] - dr).abs() < 1e-12 && ps.y[j] == ps.y[i])
            .unwrap();
        ps.x[i] += 0.9 * dr;
        drop(pairs);
        // Pairs at the moved positions, the arrays sorted by cell again.
        let (id_i, id_j, id_far) = (ps.id[i], ps.id[j], ps.id[inner[0]]);
        let mut cand: Vec<Vec<u32>> = Vec::new();
        let mut grid = crate::neighbours::CellGrid::default();
        let mut order = Vec::new();
        let radius = 2.0 * h * 1.01;
        grid.sort(&team, &ps.x, &ps.y, radius, &mut order);
        ps.permute(&order, &mut Default::default());
        grid.search(&team, &ps.x, &ps.y, radius, |_| true, &mut cand);
        let top = (n - 1) as f64 * dr;
        for k in 0..ps.len() {
            ps.free_surface[k] = surface && ps.y[k] > top - 1e-9;
        }
        let at = |id: u32| ps.id.iter().position(|&k| k == id).unwrap();
        let (i, j, far) = (at(id_i), at(id_j), at(id_far));
        let (x0, xj0) = (ps.x[i], ps.x[j]);
        let before = (ps.x[far], ps.y[far]);
        let mut pairs2 = Vec::new();
        let mut rho = vec![0.0; ps.len()];
        crate::neighbours::pairs_and_density::<CubicSpline>(
            &team,
            &ps.x,
            &ps.y,
            h,
            c.eta2,
            &ps.mass,
            &cand,
            None,
            &mut pairs2,
            &mut rho,
        );
        let mut scratch = shifting::ShiftScratch::default();
        shifting::shift::<CubicSpline>(
            &team,
            &c,
            shifting::Diffusion::Constant { a: 0.01 },
            0.05,
            false,
            &mut ps,
            &pairs2,
            &[],
            &mut scratch,
        );
        let gap = |a: f64, b: f64| (b - a) / dr;
        let far_moved = (ps.x[far] - before.0).hypot(ps.y[far] - before.1);
        (
            gap(x0, xj0),
            gap(ps.x[i], ps.x[j]),
            ps.x[i] < x0 && ps.x[j] > xj0,
            far_moved,
        )
    }

    #[test]
    fn shifting_leaves_a_lattice_alone_and_parts_a_clumped_pair() {
        let (before, after, apart, far_moved) =
            shift_a_clumped_pair(false, |inner, _| inner[inner.len() / 2]);
        // The clumped pair moves apart along x ...
        assert!(apart && after > before, "gap {before} -> {after} dr");
        // ... and a lattice particle far from both does not move.
        assert!(far_moved < 1e-12, "{far_moved}");
    }

    #[test]
    fn shifting_parts_a_pair_clumped_in_the_free_surface() {
        // The pair in the top (free-surface) row: the surface keeps only
        // the tangential part of a shift, and the parting shift
        // is tangential, so it must survive (with a normal taken from the
        // tensile grad C, the pair's own axis, it was removed).
        let (before, after, apart, _) = shift_a_clumped_pair(true, |_, ps| {
            let top = ps.y.iter().copied().fold(f64::MIN, f64::max);
            (0..ps.len())
                .find(|&k| ps.y[k] == top && (ps.x[k] - 0.06).abs() < 1e-9)
                .unwrap()
        });
        assert!(apart, "gap {before} -> {after} dr");
        // Each particle moves at most the cap (0.05 dr): most of it.
        assert!(after - before > 0.05, "gap {before} -> {after} dr");
    }
}
