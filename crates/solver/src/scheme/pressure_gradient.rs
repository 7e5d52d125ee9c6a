//! Corrector velocity (paper eq. 13, 15): u^{n+1} = u* - dt grad p_i / rho_i.
//!
//! - symmetric (paper eq. 15): grad p_i / rho_i = sum_j m_j (p_i / rho_i^2 +
//!   p_j / rho_j^2) grad W_ij; conserves momentum, but a particle with a
//!   truncated support (free surface, spray) feels a spurious push;
//! - difference: grad p_i = sum_j V_j (p_j - p_i) grad~W_ij, exact for a
//!   linear p with the kernel correction (first-order consistent);
//! - hybrid: the difference form, but the symmetric one in the boundary
//!   layer (a free-surface particle, or one with a free-surface fluid
//!   neighbour or a wall, gate or dummy neighbour). The difference form has
//!   no zeroth-order error, so it does not feel the pressure level (the
//!   symmetric form's 2 p_i sum_j V_j grad W_ij, which at a negative level
//!   pulls particles into pairs: the tensile instability of the
//!   Taylor-Green vortex);
//! - tensile_switch (Sun et al. 2017, delta+-SPH, their tensile-instability
//!   control): the symmetric form where p_i >= 0 or in the surface layer,
//!   the difference form where p_i < 0; the stabilised preset's;
//! - local_reference: the symmetric form of p - p_ref,i, p_ref,i the
//!   lowest pressure of the support: the difference form plus a repulsion
//!   2 (p_i - p_ref,i) sum_j V_j grad W_ij of the local pressure range.
//!
//! In a hydrostatic bulk the symmetric form's p_i term is what holds the
//! particles still (docs/stabilisation.md: still water stirs at 0.1-0.2
//! sqrt(gH) with any of the level-blind forms in the bulk), and where p < 0
//! it is what pairs them; hence the preset's switch.
//!
//! `free_surface_gradient = "lift_scaled"` then rescales the normal part of
//! a free-surface particle's pressure acceleration by 1 / (the lift of a
//! flat p = 0 top row, `geometry::flat_surface_lift`, 0.498 for the cubic
//! spline at h = 1.2 dr): eq. 15 lifts such a row by only half of g, so
//! still water's top row sank into the second and stirred; with the scaling
//! a flat surface is held at g, and a particle that leaves it still loses
//! lift with its support (the renormalised gradient, exact for any support,
//! keeps that lift and lets the surface rise and stir).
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

/// u -= dt grad p / rho for every fluid particle, the free-surface ones as
/// `surface` says.
#[allow(clippy::too_many_arguments)]
pub fn correct_velocity(
    team: &Team,
    form: PressureGradientKind,
    air_ghost: bool,
    dt: f64,
    ps: &mut Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
    surface: SurfaceGradient,
    surface_scratch: &mut Vec<(u32, [f64; 4])>,
) {
    // The free-surface particles' own gradient: their velocities before the
    // form's update (and the outward normal), kept to redo it after.
    surface_scratch.clear();
    if !matches!(surface, SurfaceGradient::AsInterior) {
        for i in 0..ps.len() {
            if ps.kind[i] != ParticleKind::Fluid || !ps.free_surface[i] {
                continue;
            }
            let (vx, vy) = (ps.vx[i], ps.vy[i]);
            // The outward normal n = -sum_j V_j grad W_ij / |...|.
            let (mut nx, mut ny) = (0.0, 0.0);
            for pr in &pairs[i] {
                let v = ps.mass[pr.j as usize] / ps.rho[pr.j as usize];
                nx -= v * pr.gx;
                ny -= v * pr.gy;
            }
            let norm = nx.hypot(ny);
            let entry = if norm > 0.0 {
                [vx, vy, nx / norm, ny / norm]
            } else {
                [vx, vy, 0.0, 0.0]
            };
            surface_scratch.push((i as u32, entry));
        }
    }
    correct_velocity_of_form(team, form, air_ghost, dt, ps, pairs, l);
    for &(i, [a, b, nx, ny]) in surface_scratch.iter() {
        let i = i as usize;
        match surface {
            SurfaceGradient::LiftScaled { lift } => {
                // The form's change of velocity, its normal part over the lift.
                let (dx, dy) = (ps.vx[i] - a, ps.vy[i] - b);
                let extra = (1.0 / lift - 1.0) * (dx * nx + dy * ny);
                ps.vx[i] += extra * nx;
                ps.vy[i] += extra * ny;
            }
            SurfaceGradient::AsInterior => {}
        }
    }
}

/// The free-surface particles' pressure gradient (`FreeSurfaceGradient`).
#[derive(Clone, Copy)]
pub enum SurfaceGradient {
    AsInterior,
    /// `geometry::flat_surface_lift` of the run's kernel and h.
    LiftScaled {
        lift: f64,
    },
}

#[allow(clippy::too_many_arguments)]
fn correct_velocity_of_form(
    team: &Team,
    form: PressureGradientKind,
    air_ghost: bool,
    dt: f64,
    ps: &mut Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
) {
    let (kind, mass, rho, p, fs) = (&ps.kind, &ps.mass, &ps.rho, &ps.p, &ps.free_surface);
    if form == PressureGradientKind::LocalReference {
        team.for_each_mut2(&mut ps.vx, &mut ps.vy, 512, |i, vx, vy| {
            if kind[i] != ParticleKind::Fluid {
                return;
            }
            let p_ref = pairs[i]
                .iter()
                .fold(p[i], |lowest, pr| lowest.min(p[pr.j as usize]));
            let pi = (p[i] - p_ref) / (rho[i] * rho[i]);
            let (mut gx, mut gy) = (0.0, 0.0);
            for pr in &pairs[i] {
                let j = pr.j as usize;
                let c = mass[j] * (pi + (p[j] - p_ref) / (rho[j] * rho[j]));
                gx += c * pr.gx;
                gy += c * pr.gy;
            }
            *vx -= dt * gx;
            *vy -= dt * gy;
        });
        return;
    }
    if form == PressureGradientKind::TensileSwitch {
        team.for_each_mut2(&mut ps.vx, &mut ps.vy, 512, |i, vx, vy| {
            if kind[i] != ParticleKind::Fluid {
                return;
            }
            let surface = fs[i]
                || pairs[i]
                    .iter()
                    .any(|pr| fs[pr.j as usize] && kind[pr.j as usize] == ParticleKind::Fluid);
            let (gx, gy) = if surface || p[i] >= 0.0 {
                symmetric(i, air_ghost, mass, rho, p, fs, &pairs[i], &[])
            } else {
                difference(i, mass, rho, p, &pairs[i], l)
            };
            *vx -= dt * gx;
            *vy -= dt * gy;
        });
        return;
    }
    if form == PressureGradientKind::Hybrid {
        team.for_each_mut2(&mut ps.vx, &mut ps.vy, 512, |i, vx, vy| {
            if kind[i] != ParticleKind::Fluid {
                return;
            }
            // The boundary layer: a free-surface particle, or one with a
            // free-surface fluid neighbour or a wall, gate or dummy one.
            let surface = fs[i]
                || pairs[i].iter().any(|pr| {
                    let j = pr.j as usize;
                    kind[j] != ParticleKind::Fluid || fs[j]
                });
            // The surface layer's support is truncated: the symmetric form
            // is used as the paper has it, with plain kernel gradients.
            let (gx, gy) = if surface {
                symmetric(i, air_ghost, mass, rho, p, fs, &pairs[i], &[])
            } else {
                difference(i, mass, rho, p, &pairs[i], l)
            };
            *vx -= dt * gx;
            *vy -= dt * gy;
        });
        return;
    }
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
        PressureGradientKind::Hybrid
        | PressureGradientKind::TensileSwitch
        | PressureGradientKind::LocalReference => {
            unreachable!("handled above")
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

/// grad p_i / rho_i, symmetric form (paper eq. 15).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn symmetric(
    i: usize,
    air_ghost: bool,
    mass: &[f64],
    rho: &[f64],
    p: &[f64],
    fs: &[bool],
    pairs: &[Pair],
    l: &[Matrix2<f64>],
) -> (f64, f64) {
    let pi = if air_ghost && fs[i] {
        0.0
    } else {
        p[i] / (rho[i] * rho[i])
    };
    let (mut gx, mut gy) = (0.0, 0.0);
    for pr in pairs {
        let j = pr.j as usize;
        let c = mass[j] * (pi + p[j] / (rho[j] * rho[j]));
        let (wx, wy) = kernel_correction::corrected(l, i, pr);
        gx += c * wx;
        gy += c * wy;
    }
    (gx, gy)
}

/// grad p_i / rho_i, difference form.
#[inline(always)]
fn difference(
    i: usize,
    mass: &[f64],
    rho: &[f64],
    p: &[f64],
    pairs: &[Pair],
    l: &[Matrix2<f64>],
) -> (f64, f64) {
    let (mut gx, mut gy) = (0.0, 0.0);
    for pr in pairs {
        let j = pr.j as usize;
        let c = mass[j] / rho[j] * (p[j] - p[i]);
        let (wx, wy) = kernel_correction::corrected(l, i, pr);
        gx += c * wx;
        gy += c * wy;
    }
    (gx / rho[i], gy / rho[i])
}
