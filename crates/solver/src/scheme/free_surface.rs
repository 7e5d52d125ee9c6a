//! Free-surface detection at r*: the particles it marks get p = 0 and are
//! no PPE unknowns.
//!
//! - density (paper eq. 17): rho*_i < beta rho0;
//! - divergence (Lee et al. 2008): div r_i = -sum_j V_j r_ij . grad_i W_ij
//!   < threshold, with V_j = m_j / rho*_j; div r = 2 inside a full 2D
//!   support and falls towards 1 on a flat surface.
//!
//! Both also mark a fluid particle with fewer than half a full lattice's
//! neighbours: a clump of a few particles pressed together can pass either
//! test, and a clump with no p = 0 particle makes a singular (pure Neumann)
//! block of the PPE.

use super::FreeSurface;
use crate::neighbours::{separation, Pair, Period};
use crate::particles::{ParticleKind, Particles};
use crate::team::Team;

/// Set `ps.free_surface` (dummies copy their wall particle's mark);
/// `div_r` is scratch, and holds div r after a divergence test.
#[allow(clippy::too_many_arguments)]
pub fn mark(
    team: &Team,
    rule: FreeSurface,
    rho0: f64,
    lattice_neighbours: usize,
    pairs: &[Vec<Pair>],
    period: Option<Period>,
    ps: &mut Particles,
    div_r: &mut Vec<f64>,
) {
    if period.is_some() {
        // A periodic box has no free surface.
        ps.free_surface.iter_mut().for_each(|f| *f = false);
        return;
    }
    let min_neighbours = lattice_neighbours / 2;
    match rule {
        FreeSurface::Density { beta } => {
            let limit = beta * rho0;
            for i in 0..ps.len() {
                ps.free_surface[i] = ps.kind[i].in_ppe()
                    && (ps.rho[i] < limit
                        || (ps.kind[i] == ParticleKind::Fluid && pairs[i].len() < min_neighbours));
            }
        }
        FreeSurface::Divergence { threshold } => {
            position_divergence(team, ps, pairs, period, div_r);
            for i in 0..ps.len() {
                ps.free_surface[i] = ps.kind[i].in_ppe()
                    && (div_r[i] < threshold
                        || (ps.kind[i] == ParticleKind::Fluid && pairs[i].len() < min_neighbours));
            }
        }
    }
    for i in 0..ps.len() {
        if ps.kind[i] == ParticleKind::Dummy {
            ps.free_surface[i] = ps.free_surface[ps.mirror[i] as usize];
        }
    }
}

/// div r_i = -sum_j (m_j / rho_j) r_ij . grad_i W_ij (Lee et al. 2008).
pub fn position_divergence(
    team: &Team,
    ps: &Particles,
    pairs: &[Vec<Pair>],
    period: Option<Period>,
    out: &mut Vec<f64>,
) {
    out.resize(ps.len(), 0.0);
    let (x, y, mass, rho) = (&ps.x, &ps.y, &ps.mass, &ps.rho);
    team.for_each_mut(out, 512, |i, d| {
        let mut s = 0.0;
        for pr in &pairs[i] {
            let j = pr.j as usize;
            let (dx, dy) = separation(period, x[i] - x[j], y[i] - y[j]);
            s -= mass[j] / rho[j] * (dx * pr.gx + dy * pr.gy);
        }
        *d = s;
    });
}
