//! The source of the pressure Poisson equation at r*, per particle, in the
//! sign of the assembled rows (which are multiplied by -1 so that the
//! diagonal is positive): positive where the flow compresses.
//!
//! - density_invariant (paper eq. 14): (rho*_i - rho0) / (rho0 dt^2);
//! - divergence_free (Cummins & Rudman 1999, Lind et al. 2012):
//!   -div u*_i / dt, div u*_i = sum_j V_j (u*_j - u*_i) . grad~W_ij;
//! - mixed (Asai et al. 2012): the divergence-free source plus
//!   `relaxation` times the density-invariant one: the density error is
//!   still corrected, but gently, so the 1/dt^2 growth of the pure
//!   density source at small dt no longer drives the pressure.
//!
//! A wall or gate row is partly wetted more often than not, so a density
//! deficit or an opening flow there is missing fluid, not expansion: a wall
//! pushes back under compression and never pulls (its source is clamped at
//! zero; beyond the paper, stated in ARCHITECTURE.md). A free-surface
//! fluid row (an unknown only with the air-ghost free surface) is partly
//! empty in the same way and takes the wall rows' rule.

use super::{kernel_correction, PpeSource};
use crate::neighbours::Pair;
use crate::particles::{ParticleKind, Particles};
use crate::scene::WallSourceKind;
use crate::team::Team;
use nalgebra::Matrix2;

/// `source[i]` for every PPE particle (others: 0). `l`: the
/// renormalisation matrices, or empty for uncorrected gradients.
#[allow(clippy::too_many_arguments)]
pub fn source(
    team: &Team,
    rule: PpeSource,
    wall: WallSourceKind,
    rho0: f64,
    dt: f64,
    ps: &Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
    source: &mut Vec<f64>,
) {
    source.resize(ps.len(), 0.0);
    let inv_dt2 = 1.0 / (rho0 * dt * dt);
    let (kind, rho, fs) = (&ps.kind, &ps.rho, &ps.free_surface);
    let density_term = |i: usize| (rho[i] - rho0) * inv_dt2;
    // A wall row's divergence and density terms, combined by `wall`.
    let combine = |i: usize, div_term: f64, dens_term: f64| {
        if kind[i] == ParticleKind::Fluid && !fs[i] {
            return div_term + dens_term;
        }
        match wall {
            WallSourceKind::CompressionOnly => (div_term + dens_term).max(0.0),
            WallSourceKind::DensityClamped => div_term + dens_term.max(0.0),
            WallSourceKind::Unclamped => div_term + dens_term,
        }
    };
    match rule {
        PpeSource::DensityInvariant => {
            for i in 0..ps.len() {
                source[i] = combine(i, 0.0, density_term(i));
            }
        }
        PpeSource::DivergenceFree | PpeSource::Mixed { .. } | PpeSource::Split { .. } => {
            let relaxation = match rule {
                PpeSource::Mixed { relaxation } => relaxation,
                _ => 0.0,
            };
            let (vx, vy, mass) = (&ps.vx, &ps.vy, &ps.mass);
            team.for_each_mut(source, 512, |i, b| {
                if !kind[i].in_ppe() {
                    *b = 0.0;
                    return;
                }
                let mut div = 0.0;
                for pr in &pairs[i] {
                    let j = pr.j as usize;
                    let (gx, gy) = kernel_correction::corrected(l, i, pr);
                    div += mass[j] / rho[j] * ((vx[j] - vx[i]) * gx + (vy[j] - vy[i]) * gy);
                }
                let dens = if relaxation > 0.0 {
                    relaxation * density_term(i)
                } else {
                    0.0
                };
                *b = combine(i, -div / dt, dens);
            });
        }
    }
}

/// The split source's second right-hand side: `relaxation` (rho*_i - rho0)
/// / (rho0 dt^2) on every PPE particle (others 0), the wall rows' rule as
/// in `source`.
pub fn density_source(
    relaxation: f64,
    wall: WallSourceKind,
    rho0: f64,
    dt: f64,
    ps: &Particles,
    source: &mut Vec<f64>,
) {
    source.resize(ps.len(), 0.0);
    let inv_dt2 = relaxation / (rho0 * dt * dt);
    for i in 0..ps.len() {
        let dens = (ps.rho[i] - rho0) * inv_dt2;
        source[i] = if !ps.kind[i].in_ppe() {
            0.0
        } else if ps.kind[i] == ParticleKind::Fluid && !ps.free_surface[i] {
            dens
        } else {
            match wall {
                WallSourceKind::CompressionOnly | WallSourceKind::DensityClamped => dens.max(0.0),
                WallSourceKind::Unclamped => dens,
            }
        };
    }
}
