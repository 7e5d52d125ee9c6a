//! Fickian particle shifting (Lind et al. 2012, eq. 21-24), applied after
//! the corrector (at the start of the next step, on the pairs at r^{n+1}):
//!
//!   delta r_i = -D grad C_i,  D = A h^2,
//!   grad C_i = sum_j V_j (1 + R (W_ij / W(dr))^n) grad W_ij,  R = 0.2, n = 4,
//!
//! over every neighbour (walls and dummies too, so a wall is "occupied" and
//! pushes the shift away from it). At and next to the free surface only the
//! part tangential to the surface is kept (normal n = grad C / |grad C|,
//! delta r <- (I - n n) delta r), so the surface does not diffuse outwards.
//! |delta r| is capped at `max_dr` spacings, and no shift carries a particle
//! into a wall (`boundary::shift_inside_tank`). With `velocity_correction`
//! the velocity is moved to the new position by a Taylor step (Xu et al.
//! 2009, eq. 34): u_i <- u_i + (grad u)_i . delta r_i,
//! (grad u)_i = sum_j V_j (u_j - u_i) (x) grad~W_ij.

use super::{boundary, kernel_correction, Constants};
use crate::kernel::Kernel;
use crate::neighbours::Pair;
use crate::particles::{ParticleKind, Particles};
use crate::team::Team;
use nalgebra::Matrix2;

/// Tensile-correction constants of Lind et al. (2012).
const TENSILE_R: f64 = 0.2;
const TENSILE_N: i32 = 4;

/// Scratch of the shift: per particle delta r and delta u.
#[derive(Default)]
pub struct ShiftScratch {
    dx: Vec<f64>,
    dy: Vec<f64>,
    du: Vec<f64>,
    dv: Vec<f64>,
}

/// What one shift did, for the run's summary.
#[derive(Clone, Copy, Debug, Default)]
pub struct ShiftTally {
    pub largest_m: f64,
    pub capped: usize,
}

#[allow(clippy::too_many_arguments)]
pub fn shift<K: Kernel>(
    team: &Team,
    c: &Constants,
    coefficient: f64,
    max_dr: f64,
    velocity_correction: bool,
    ps: &mut Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
    s: &mut ShiftScratch,
) -> ShiftTally {
    let n = ps.len();
    for v in [&mut s.dx, &mut s.dy, &mut s.du, &mut s.dv] {
        v.clear();
        v.resize(n, 0.0);
    }
    let d = coefficient * c.h * c.h;
    let cap = max_dr * c.dr;
    let w_dr = K::w(c.dr, c.h);
    let (kind, x, y, mass, rho, fs) = (&ps.kind, &ps.x, &ps.y, &ps.mass, &ps.rho, &ps.free_surface);
    let (length, top, gap) = (c.tank_length, c.wall_height, 0.5 * c.dr);
    team.for_each_mut2(&mut s.dx, &mut s.dy, 512, |i, sx, sy| {
        if kind[i] != ParticleKind::Fluid {
            return;
        }
        let (mut cx, mut cy) = (0.0, 0.0);
        let mut near_surface = fs[i];
        for pr in &pairs[i] {
            let j = pr.j as usize;
            let r = (x[i] - x[j]).hypot(y[i] - y[j]);
            let tensile = 1.0 + TENSILE_R * (K::w(r, c.h) / w_dr).powi(TENSILE_N);
            let v = mass[j] / rho[j];
            cx += v * tensile * pr.gx;
            cy += v * tensile * pr.gy;
            near_surface |= fs[j] && kind[j] == ParticleKind::Fluid;
        }
        let (mut dx, mut dy) = (-d * cx, -d * cy);
        if near_surface {
            let norm = cx.hypot(cy);
            if norm > 0.0 {
                let (nx, ny) = (cx / norm, cy / norm);
                let dn = dx * nx + dy * ny;
                dx -= dn * nx;
                dy -= dn * ny;
            }
        }
        let len = dx.hypot(dy);
        if len > cap {
            dx *= cap / len;
            dy *= cap / len;
        }
        (*sx, *sy) = boundary::shift_inside_tank(x[i], y[i], (dx, dy), length, top, gap);
    });
    if velocity_correction {
        let (vx, vy, sx, sy) = (&ps.vx, &ps.vy, &s.dx, &s.dy);
        team.for_each_mut2(&mut s.du, &mut s.dv, 512, |i, du, dv| {
            if kind[i] != ParticleKind::Fluid {
                return;
            }
            // (grad u)_i . delta r_i, with (grad u)_ab = sum V (u_j - u_i)_a gW_b.
            let (mut a, mut b) = (0.0, 0.0);
            for pr in &pairs[i] {
                let j = pr.j as usize;
                let (gx, gy) = kernel_correction::corrected(l, i, pr);
                let w = mass[j] / rho[j] * (gx * sx[i] + gy * sy[i]);
                a += (vx[j] - vx[i]) * w;
                b += (vy[j] - vy[i]) * w;
            }
            *du = a;
            *dv = b;
        });
    }
    let mut tally = ShiftTally::default();
    for i in 0..n {
        if ps.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let len = s.dx[i].hypot(s.dy[i]);
        tally.largest_m = tally.largest_m.max(len);
        if len >= cap * (1.0 - 1e-12) {
            tally.capped += 1;
        }
        ps.x[i] += s.dx[i];
        ps.y[i] += s.dy[i];
        ps.vx[i] += s.du[i];
        ps.vy[i] += s.dv[i];
    }
    tally
}
