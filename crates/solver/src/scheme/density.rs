//! Summation density (paper eq. 10), computed with the pairs in one pass
//! (`neighbours::pairs_and_density`); a dummy takes its wall particle's.

use crate::particles::{ParticleKind, Particles};

/// Boundary condition of Fig. 3: a dummy copies the density of its wall
/// particle.
pub fn copy_to_dummies(ps: &mut Particles) {
    for i in 0..ps.len() {
        if ps.kind[i] == ParticleKind::Dummy {
            ps.rho[i] = ps.rho[ps.mirror[i] as usize];
        }
    }
}
