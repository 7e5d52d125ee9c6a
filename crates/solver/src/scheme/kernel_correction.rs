//! Renormalised kernel gradients (Bonet & Lok 1999): grad~W_ij = L_i grad W_ij
//! with L_i = B_i^-1, B_i = sum_j V_j grad_i W_ij (x) (r_j - r_i), so that
//! sum_j V_j (f_j - f_i) grad~W_ij is exact for a linear f. A particle with
//! few neighbours (|det B| below `MIN_DET`, e.g. a splash droplet) keeps the
//! uncorrected gradient (L = I), counted. Free-surface particles keep it too
//! (not counted): their support is truncated by construction, and the
//! inverse of a half-empty B amplifies the gradient along the normal. (That
//! amplification is exact for a linear pressure, but it takes away the lift
//! a particle loses when it leaves the surface: with it, still water's top
//! row rises and stirs; docs/stabilisation.md.)

use crate::neighbours::{separation, Pair, Period};
use crate::particles::{ParticleKind, Particles};
use crate::team::Team;
use nalgebra::Matrix2;

/// det B of a full support is 1; below this the inverse is not trusted.
pub const MIN_DET: f64 = 0.25;

/// L_i of every fluid particle (identity for the others); returns how many
/// fluid particles fell back to the identity.
pub fn renormalise(
    team: &Team,
    ps: &Particles,
    pairs: &[Vec<Pair>],
    period: Option<Period>,
    l: &mut Vec<Matrix2<f64>>,
) -> usize {
    l.resize(ps.len(), Matrix2::identity());
    let (kind, fs) = (&ps.kind, &ps.free_surface);
    let skip = |i: usize| kind[i] != ParticleKind::Fluid || fs[i];
    team.for_each_mut(l, 512, |i, li| {
        *li = Matrix2::identity();
        if skip(i) {
            return;
        }
        if let Some(inv) = inverse_moment(ps, pairs, period, i, |_, _, _| {}) {
            *li = inv;
        }
    });
    (0..ps.len())
        .filter(|&i| !skip(i) && l[i] == Matrix2::identity())
        .count()
}

/// L_i = B_i^-1, or None where |det B_i| < `MIN_DET` or B_i is singular;
/// `each` sees every pair with its separation r_j - r_i as B is summed.
#[inline(always)]
pub fn inverse_moment(
    ps: &Particles,
    pairs: &[Vec<Pair>],
    period: Option<Period>,
    i: usize,
    mut each: impl FnMut(&Pair, f64, f64),
) -> Option<Matrix2<f64>> {
    let (x, y, mass, rho) = (&ps.x, &ps.y, &ps.mass, &ps.rho);
    let mut b = Matrix2::<f64>::zeros();
    for pr in &pairs[i] {
        let j = pr.j as usize;
        let v = mass[j] / rho[j];
        let (dx, dy) = separation(period, x[j] - x[i], y[j] - y[i]);
        b[(0, 0)] += v * pr.gx * dx;
        b[(0, 1)] += v * pr.gx * dy;
        b[(1, 0)] += v * pr.gy * dx;
        b[(1, 1)] += v * pr.gy * dy;
        each(pr, dx, dy);
    }
    if b.determinant().abs() < MIN_DET {
        return None;
    }
    b.try_inverse()
}

/// grad W of a pair as corrected for particle i (`l` empty: uncorrected).
#[inline(always)]
pub fn corrected(l: &[Matrix2<f64>], i: usize, pr: &Pair) -> (f64, f64) {
    if l.is_empty() {
        (pr.gx, pr.gy)
    } else {
        let m = &l[i];
        (
            m[(0, 0)] * pr.gx + m[(0, 1)] * pr.gy,
            m[(1, 0)] * pr.gx + m[(1, 1)] * pr.gy,
        )
    }
}
