//! Fickian particle shifting (Lind et al. 2012, eq. 21-24), applied after
//! the corrector (at the start of the next step, on the pairs at r^{n+1}):
//!
//!   delta r_i = -D grad C_i,  D = A h^2,
//!   grad C_i = sum_j V_j (1 + R (W_ij / W(dr))^n) grad W_ij,  R = 0.2, n = 4,
//!
//! over every neighbour (walls and dummies too, so a wall is "occupied" and
//! pushes the shift away from it). At and next to the free surface only the
//! tangential part is kept (Lind et al. 2012): delta r <- delta r -
//! (delta r . n) n, with the normal n = -sum V_j grad W_ij / |...| of the
//! plain kernel gradients, so the surface neither diffuses outwards nor is
//! pressed in.
//! |delta r| is capped at `max_dr` spacings, and no shift carries a particle
//! into a wall (`boundary::shift_inside_tank`). With `velocity_correction`
//! the velocity is moved to the new position by a Taylor step (Xu et al.
//! 2009, eq. 34): u_i <- u_i + (grad u)_i . delta r_i,
//! (grad u)_i = sum_j V_j (u_j - u_i) (x) grad~W_ij.
//!
//! grad W in grad C is taken with the Thomas & Couchman (1992) form: inside
//! the radius where |dW/dr| peaks, its peak value. A kernel's gradient
//! vanishes as r -> 0, so with the plain gradient two particles that came
//! closer than a third of h (the pairing of the cubic spline, seen in our
//! dam breaks at 0.004 dr) feel no shift apart; with the peak value they do.

use super::{boundary, kernel_correction, Constants};
use crate::kernel::Kernel;
use crate::neighbours::{separation, Pair};
use crate::particles::{ParticleKind, Particles};
use crate::team::Team;
use nalgebra::Matrix2;

/// R of the tensile correction 1 + R (W_ij / W(dr))^n of Lind et al.
/// (2012), with their n = 4 (taken in the loop as a square of a square).
const TENSILE_R: f64 = 0.2;

/// Scratch of the shift: per particle delta r and delta u (x, y, u, v),
/// and the volumes m / rho.
#[derive(Default)]
pub struct ShiftScratch {
    delta: Vec<[f64; 4]>,
    volume: Vec<f64>,
}

/// The diffusion coefficient D of the shift.
#[derive(Clone, Copy, Debug)]
pub enum Diffusion {
    /// D = a h^2 (Lind et al. 2012).
    Constant { a: f64 },
    /// D = a h |u_i| dt (Skillen et al. 2013): the shift scales with the
    /// distance a particle travels in the step, so still water is not
    /// stirred by its own shifting.
    Velocity { a: f64, dt: f64 },
    /// D = a h |u_i| dt inside, D = surface h^2 in the surface layer.
    VelocityInside { a: f64, dt: f64, surface: f64 },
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
    diffusion: Diffusion,
    max_dr: f64,
    velocity_correction: bool,
    ps: &mut Particles,
    pairs: &[Vec<Pair>],
    l: &[Matrix2<f64>],
    s: &mut ShiftScratch,
) -> ShiftTally {
    let n = ps.len();
    s.delta.clear();
    s.delta.resize(n, [0.0; 4]);
    s.volume.clear();
    s.volume
        .extend(ps.mass.iter().zip(&ps.rho).map(|(m, rho)| m / rho));
    let cap = max_dr * c.dr;
    let inv_w_dr = 1.0 / K::w(c.dr, c.h);
    let (r_peak, dw_peak) = peak_gradient::<K>(c.h);
    // W falls with r: a pair inside the peak radius has W above W(r_peak)
    // (the pair record's W is f32; the test needs no r).
    let w_peak = K::w(r_peak, c.h) as f32;
    let (kind, x, y, fs, volume) = (&ps.kind, &ps.x, &ps.y, &ps.free_surface, &s.volume);
    let (vx, vy) = (&ps.vx, &ps.vy);
    let (length, top, gap) = (c.tank_length, c.wall_height, 0.5 * c.dr);
    // One pass over the pairs: grad C, the surface normal and, for the
    // velocity correction, grad u (applied to the shift once it is known).
    team.for_each_mut(&mut s.delta, 512, |i, out| {
        if kind[i] != ParticleKind::Fluid {
            return;
        }
        let (mut cx, mut cy) = (0.0, 0.0);
        let (mut nx_sum, mut ny_sum) = (0.0, 0.0);
        // grad u: [du/dx, du/dy, dv/dx, dv/dy]
        let mut grad_u = [0.0; 4];
        let mut near_surface = fs[i];
        for pr in &pairs[i] {
            let j = pr.j as usize;
            // 1 + R (W_ij / W(dr))^n, n = 4.
            let ratio = pr.w as f64 * inv_w_dr;
            let ratio2 = ratio * ratio;
            let tensile = 1.0 + TENSILE_R * ratio2 * ratio2;
            let v = volume[j];
            let (gx, gy) = if pr.w > w_peak {
                let (dx, dy) = separation(c.period, x[i] - x[j], y[i] - y[j]);
                let r2 = dx * dx + dy * dy;
                if r2 > 0.0 {
                    let k = dw_peak / r2.sqrt();
                    (k * dx, k * dy)
                } else {
                    (pr.gx, pr.gy)
                }
            } else {
                (pr.gx, pr.gy)
            };
            cx += v * tensile * gx;
            cy += v * tensile * gy;
            // The surface normal from the plain kernel gradients: grad C with
            // the tensile and peak-slope terms is dominated by a clumped pair,
            // whose axis would then be the "normal", and the outward part
            // removed would be the very shift that parts the pair.
            nx_sum += v * pr.gx;
            ny_sum += v * pr.gy;
            near_surface |= fs[j] && kind[j] == ParticleKind::Fluid;
            if velocity_correction {
                let (gx, gy) = kernel_correction::corrected(l, i, pr);
                let (du, dv) = (v * (vx[j] - vx[i]), v * (vy[j] - vy[i]));
                grad_u[0] += du * gx;
                grad_u[1] += du * gy;
                grad_u[2] += dv * gx;
                grad_u[3] += dv * gy;
            }
        }
        let d = match diffusion {
            Diffusion::Constant { a } => a * c.h * c.h,
            Diffusion::Velocity { a, dt } => a * c.h * vx[i].hypot(vy[i]) * dt,
            Diffusion::VelocityInside { surface, .. } if near_surface => surface * c.h * c.h,
            Diffusion::VelocityInside { a, dt, .. } => a * c.h * vx[i].hypot(vy[i]) * dt,
        };
        let (mut dx, mut dy) = (-d * cx, -d * cy);
        if near_surface {
            // Lind et al. (2012): only the tangential part at the surface.
            let norm = nx_sum.hypot(ny_sum);
            if norm > 0.0 {
                let (nx, ny) = (-nx_sum / norm, -ny_sum / norm);
                let normal = dx * nx + dy * ny;
                dx -= normal * nx;
                dy -= normal * ny;
            }
        }
        let len = dx.hypot(dy);
        if len > cap {
            dx *= cap / len;
            dy *= cap / len;
        }
        let (sx, sy) = if c.period.is_some() {
            (dx, dy) // no walls
        } else {
            boundary::shift_inside_tank(x[i], y[i], (dx, dy), length, top, gap)
        };
        // Xu et al. (2009), eq. 34: u_i += (grad u)_i . delta r_i.
        let (du, dv) = (
            grad_u[0] * sx + grad_u[1] * sy,
            grad_u[2] * sx + grad_u[3] * sy,
        );
        *out = [sx, sy, du, dv];
    });
    let mut tally = ShiftTally::default();
    for i in 0..n {
        if ps.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let [sx, sy, du, dv] = s.delta[i];
        let len = sx.hypot(sy);
        tally.largest_m = tally.largest_m.max(len);
        if len >= cap * (1.0 - 1e-12) {
            tally.capped += 1;
        }
        ps.x[i] += sx;
        ps.y[i] += sy;
        ps.vx[i] += du;
        ps.vy[i] += dv;
    }
    tally
}

/// Where |dW/dr| peaks and its (negative) value there.
pub fn peak_gradient<K: Kernel>(h: f64) -> (f64, f64) {
    let (mut r_best, mut best) = (0.0, 0.0);
    for k in 1..=2000 {
        let r = K::SUPPORT * h * k as f64 / 2000.0;
        let d = K::dw_dr(r, h);
        if d < best {
            best = d;
            r_best = r;
        }
    }
    (r_best, best)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::kernel::CubicSpline;

    #[test]
    fn the_cubic_splines_gradient_peaks_at_two_thirds_of_h() {
        let (r, d) = peak_gradient::<CubicSpline>(1.0);
        assert!((r - 2.0 / 3.0).abs() < 2e-3, "peak at {r}");
        // M4: dW/dr at q = 2/3 is -(10/7 pi) (3q - 9q^2/4) = -(10/7 pi).
        let want = -10.0 / (7.0 * std::f64::consts::PI);
        assert!((d - want).abs() < 1e-5 * want.abs(), "{d} vs {want}");
    }
}
