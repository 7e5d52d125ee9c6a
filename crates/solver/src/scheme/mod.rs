//! The physical ingredients of a step, one module each, and the choice of
//! them for a run (`Scheme::of` the scene's `[numerics]`): a preset
//! ("paper" or "stabilised") with any option replaced one by one.
//!
//! Every stage is a plain function that reads the step's constants
//! (`Constants`), the pairs and the particle arrays it names, and writes its
//! own outputs; `solver.rs` lists the stages of a step in order. The
//! formulas, constants and sources are in docs/stabilisation.md.

pub mod boundary;
pub mod density;
pub mod free_surface;
pub mod kernel_correction;
pub mod ppe_source;
pub mod pressure_gradient;
pub mod shifting;
pub mod viscosity;

use crate::scene::{
    FreeSurfaceKind, Numerics, PpeSourceKind, PressureGradientKind, SchemePreset, ShiftingKind,
};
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
    /// Inner tank length and wall height (m).
    pub tank_length: f64,
    pub wall_height: f64,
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
}

/// Particle shifting after the corrector.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Shifting {
    None,
    /// delta r = -A h^2 grad C (Lind et al. 2012), capped at `max_dr` dr.
    Fickian {
        coefficient: f64,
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
        let free_surface = n.free_surface.unwrap_or(if stabilised {
            FreeSurfaceKind::Divergence
        } else {
            FreeSurfaceKind::Density
        });
        let ppe_source = n.ppe_source.unwrap_or(if stabilised {
            PpeSourceKind::Mixed
        } else {
            PpeSourceKind::DensityInvariant
        });
        let shifting = n.shifting.unwrap_or(if stabilised {
            ShiftingKind::Fickian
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
            },
            pressure_gradient: n.pressure_gradient.unwrap_or(if stabilised {
                PressureGradientKind::Difference
            } else {
                PressureGradientKind::Symmetric
            }),
            kernel_correction: n.kernel_correction.unwrap_or(stabilised),
            shifting: match shifting {
                ShiftingKind::None => Shifting::None,
                ShiftingKind::Fickian => Shifting::Fickian {
                    coefficient: n.shifting_coefficient,
                    max_dr: n.shifting_max_dr,
                    velocity_correction: n.shifting_velocity_correction,
                },
            },
        }
    }

    /// Whether any stage needs the velocity divergence at r*.
    pub fn needs_divergence(&self) -> bool {
        !matches!(self.ppe_source, PpeSource::DensityInvariant)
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
        assert_eq!(st.free_surface, FreeSurface::Divergence { threshold: 1.5 });
        assert!(st.kernel_correction);
        // ... and an option can take a stabilised ingredient back out.
        n.kernel_correction = Some(false);
        assert!(!Scheme::of(&n).kernel_correction);
    }
}
