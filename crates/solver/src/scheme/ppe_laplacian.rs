//! The PPE's Laplacian: the Shao & Lo (2003) form (paper eq. 7) or that form
//! with its first-order error taken out (Schwaiger 2008; Fatehi & Manzari
//! 2011), so that a linear pressure field has a zero Laplacian also where
//! the support is truncated.
//!
//! Row i of the assembled matrix is A_i(p) = sum_j a_ij (p_i - p_j), a_ij =
//! -8 m_j F_ij / (rho_i + rho_j)^2 >= 0. For a linear p, p_i - p_j = r_ij .
//! grad p, so A_i(p) = e_i . grad p with e_i = sum_j a_ij r_ij: zero in a
//! full symmetric support, not under a free surface (the still-water
//! hydrostatic field gives -0.166 rho0 g / dr in the second row,
//! docs/stabilisation.md section 3), so the projection's pressure there is
//! not the hydrostatic one and the divergence it removes is not the
//! compression that happens. The corrected row subtracts e_i . G_i(p), G_i
//! the renormalised gradient sum_j V_j (p_j - p_i) L_i grad W_ij (exact for
//! a linear p, `kernel_correction`):
//!
//!   A'_i(p) = sum_j (a_ij + V_j w_i . grad W_ij) (p_i - p_j),  w_i = L_i^T e_i,
//!
//! the same stencil, exact (zero) on a linear field, no longer symmetric.

use super::kernel_correction::inverse_moment;
use crate::neighbours::{Pair, Period};
use crate::particles::{ParticleKind, Particles};
use crate::team::Team;
use serde::{Deserialize, Serialize};

/// `numerics.ppe_laplacian`.
#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum PpeLaplacian {
    /// Paper eq. 7 in every row.
    #[default]
    ShaoLo,
    /// Eq. 7 with its first-order error removed in the rows of the surface
    /// layer (fluid unknowns with a free-surface neighbour), eq. 7 elsewhere.
    CorrectedSurface,
    /// Eq. 7 with its first-order error removed in every fluid row.
    Corrected,
}

impl PpeLaplacian {
    pub fn is_shao_lo(&self) -> bool {
        *self == PpeLaplacian::ShaoLo
    }
}

/// w_i of every particle (zero where the row keeps eq. 7: not fluid, a
/// free-surface particle, outside the layer the choice names, or a support
/// too empty to invert B, as in `kernel_correction`).
pub fn correction_vectors(
    team: &Team,
    choice: PpeLaplacian,
    ps: &Particles,
    pairs: &[Vec<Pair>],
    period: Option<Period>,
    w: &mut Vec<(f64, f64)>,
) {
    w.resize(ps.len(), (0.0, 0.0));
    let (kind, mass, rho, fs) = (&ps.kind, &ps.mass, &ps.rho, &ps.free_surface);
    let surface_only = choice == PpeLaplacian::CorrectedSurface;
    team.for_each_mut(w, 512, |i, wi| {
        *wi = (0.0, 0.0);
        if choice.is_shao_lo() || kind[i] != ParticleKind::Fluid || fs[i] {
            return;
        }
        if surface_only && !pairs[i].iter().any(|pr| fs[pr.j as usize]) {
            return;
        }
        let (mut ex, mut ey) = (0.0, 0.0);
        let l = inverse_moment(ps, pairs, period, i, |pr, dx, dy| {
            let j = pr.j as usize;
            let rho_sum = rho[i] + rho[j];
            let a = -8.0 * mass[j] * pr.lap / (rho_sum * rho_sum);
            ex -= a * dx;
            ey -= a * dy;
        });
        if let Some(l) = l {
            *wi = (
                l[(0, 0)] * ex + l[(1, 0)] * ey,
                l[(0, 1)] * ex + l[(1, 1)] * ey,
            );
        }
    });
}
