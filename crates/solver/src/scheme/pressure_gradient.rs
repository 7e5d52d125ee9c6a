//! Corrector velocity (paper eq. 13, 15): u^{n+1} = u* - dt grad p_i / rho_i.
//!
//! - symmetric (paper eq. 15): grad p_i / rho_i = sum_j m_j (p_i / rho_i^2 +
//!   p_j / rho_j^2) grad W_ij; conserves momentum, but a particle with a
//!   truncated support (free surface, spray) feels a spurious push;
//! - difference: grad p_i = sum_j V_j (p_j - p_i) grad~W_ij, exact for a
//!   linear p with the kernel correction (first-order consistent).
//!
//! With the air-ghost free surface a marked particle's support is completed
//! by air at p = 0 of the lattice's mass; the ghosts' share of the symmetric
//! sum, m p_i / rho_i^2 grad W over the empty part, is -p_i / rho_i^2 sum_j
//! m_j grad W_ij (a full support's gradients sum to zero), which cancels the
//! p_i term: such a particle is pushed by its neighbours' pressure only.

use super::kernel_correction;
use crate::neighbours::Pair;
use crate::particles::{ParticleKind, Particles};
use crate::scene::PressureGradientKind;
use crate::team::Team;
use nalgebra::Matrix2;

/// u -= dt grad p / rho for every fluid particle.
pub fn correct_velocity(
    team: &Team,
    form: PressureGradientKind,
    air_ghost: bool,
    dt: f64,
    ps: &mut Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
) {
    let (kind, mass, rho, p, fs) = (&ps.kind, &ps.mass, &ps.rho, &ps.p, &ps.free_surface);
    match form {
        PressureGradientKind::Symmetric => {
            team.for_each_mut2(&mut ps.vx, &mut ps.vy, 512, |i, vx, vy| {
                if kind[i] != ParticleKind::Fluid {
                    return;
                }
                let pi = if air_ghost && fs[i] {
                    0.0
                } else {
                    p[i] / (rho[i] * rho[i])
                };
                let (mut gx, mut gy) = (0.0, 0.0);
                for pr in &pairs[i] {
                    let j = pr.j as usize;
                    let c = mass[j] * (pi + p[j] / (rho[j] * rho[j]));
                    let (wx, wy) = if l.is_empty() {
                        (pr.gx, pr.gy)
                    } else {
                        kernel_correction::corrected(l, i, pr)
                    };
                    gx += c * wx;
                    gy += c * wy;
                }
                *vx -= dt * gx;
                *vy -= dt * gy;
            });
        }
        PressureGradientKind::Difference => {
            team.for_each_mut2(&mut ps.vx, &mut ps.vy, 512, |i, vx, vy| {
                if kind[i] != ParticleKind::Fluid {
                    return;
                }
                let (mut gx, mut gy) = (0.0, 0.0);
                for pr in &pairs[i] {
                    let j = pr.j as usize;
                    let c = mass[j] / rho[j] * (p[j] - p[i]);
                    let (wx, wy) = kernel_correction::corrected(l, i, pr);
                    gx += c * wx;
                    gy += c * wy;
                }
                *vx -= dt * gx / rho[i];
                *vy -= dt * gy / rho[i];
            });
        }
    }
}
