//! Predictor (paper eq. 8, 11-12): u* = u^n + (g + nu lap u) dt with the
//! laminar viscosity of Morris et al. (1997), at r^n.

use super::Constants;
use crate::neighbours::Pair;
use crate::particles::ParticleKind;
use crate::team::Team;

/// u* of every fluid particle from u^n (`vx0`, `vy0`).
#[allow(clippy::too_many_arguments)]
pub fn predict_velocity(
    team: &Team,
    c: &Constants,
    dt: f64,
    kind: &[ParticleKind],
    mass: &[f64],
    rho: &[f64],
    vx0: &[f64],
    vy0: &[f64],
    pairs: &[Vec<Pair>],
    vx: &mut [f64],
    vy: &mut [f64],
) {
    let (nu, g) = (c.nu, c.g);
    team.for_each_mut2(vx, vy, 512, |i, vx, vy| {
        if kind[i] != ParticleKind::Fluid {
            return;
        }
        // Laminar viscosity, Morris et al. (1997) / paper eq. 8.
        let (mut ax, mut ay) = (0.0, -g);
        if nu > 0.0 {
            for pr in &pairs[i] {
                let j = pr.j as usize;
                let c = mass[j] * 4.0 * nu * pr.lap / (rho[i] + rho[j]);
                ax += c * (vx0[i] - vx0[j]);
                ay += c * (vy0[i] - vy0[j]);
            }
        }
        *vx = vx0[i] + ax * dt;
        *vy = vy0[i] + ay * dt;
    });
}
