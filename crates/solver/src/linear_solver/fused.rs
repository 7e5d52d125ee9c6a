//! The SSOR iteration's vectors and their operations: the five of a step,
//! each fused with the sweep and the dot products that read its result in
//! one team job over the SSOR blocks (the dot products as per-block partial
//! sums, which the caller adds in block order); the scaled start, the true
//! residual and the restart from it.

use super::sweeps::Sweeps;
use super::vector::{block_dot, residual};
use crate::team::Team;
use sprs::CsMat;

/// BiCGSTAB's vectors on the split system.
#[derive(Default)]
pub(super) struct SplitVectors {
    pub(super) y: Vec<f64>,
    pub(super) r: Vec<f64>,
    pub(super) r_hat: Vec<f64>,
    pub(super) p: Vec<f64>,
    pub(super) v: Vec<f64>,
    pub(super) s: Vec<f64>,
    pub(super) t: Vec<f64>,
    pub(super) work: Vec<f64>,
    pub(super) partial: Vec<f64>,
    /// Per-block partial sums of the fused iteration's dot products.
    pub(super) block_sums: Vec<[f64; 2]>,
}

impl SplitVectors {
    /// The scaled system from r = b - A x and x: r~ = D^-1/2 r, x~ = D^1/2
    /// x; then r := M1^-1 r~ and y = M2 x~.
    pub(super) fn scale(&mut self, team: &Team, sw: &Sweeps, x: &[f64]) {
        let n = self.r.len();
        for i in 0..n {
            self.r[i] *= sw.unscale[i];
            self.work[i] = x[i] / sw.unscale[i];
        }
        sw.forward(team, &mut self.r);
        sw.upper_product(&self.work, &mut self.y);
    }

    /// p = r + beta (p - omega v); work = M2^-1 p, block-local.
    pub(super) fn new_direction(&mut self, team: &Team, sw: &Sweeps, beta: f64, omega_k: f64) {
        let block_len = sw.block_len;
        let (rr, vv) = (&*self.r, &*self.v);
        team.chunks_mut_many(
            [&mut self.p[..], &mut self.work[..]],
            block_len,
            &mut self.block_sums,
            |start, [pb, wb]| {
                for (li, e) in pb.iter_mut().enumerate() {
                    *e = rr[start + li] + beta * (*e - omega_k * vv[start + li]);
                }
                wb.copy_from_slice(pb);
                sw.backward_block(start, wb);
                [0.0; 2]
            },
        );
    }

    /// v = A^ p (work holding M2^-1 p); per block, r_hat . v.
    pub(super) fn product_p(&mut self, team: &Team, sw: &Sweeps, k_scale: f64) {
        let block_len = sw.block_len;
        let (pp, ww, rh) = (&*self.p, &*self.work, &*self.r_hat);
        team.chunks_mut_many(
            [&mut self.v[..]],
            block_len,
            &mut self.block_sums,
            |start, [vb]| {
                sw.product_block(start, pp, k_scale, ww, vb);
                [block_dot(&rh[start..start + vb.len()], vb), 0.0]
            },
        );
    }

    /// s = r - alpha v; per block, s . s; work = M2^-1 s (spent if s is
    /// enough).
    pub(super) fn residual_s(&mut self, team: &Team, sw: &Sweeps, alpha: f64) {
        let block_len = sw.block_len;
        let (rr, vv) = (&*self.r, &*self.v);
        team.chunks_mut_many(
            [&mut self.s[..], &mut self.work[..]],
            block_len,
            &mut self.block_sums,
            |start, [sb, wb]| {
                for (li, e) in sb.iter_mut().enumerate() {
                    *e = rr[start + li] - alpha * vv[start + li];
                }
                wb.copy_from_slice(sb);
                sw.backward_block(start, wb);
                [block_dot(sb, sb), 0.0]
            },
        );
    }

    /// t = A^ s (work holding M2^-1 s); per block, t . t and t . s.
    pub(super) fn product_s(&mut self, team: &Team, sw: &Sweeps, k_scale: f64) {
        let block_len = sw.block_len;
        let (ss, ww) = (&*self.s, &*self.work);
        team.chunks_mut_many(
            [&mut self.t[..]],
            block_len,
            &mut self.block_sums,
            |start, [tb]| {
                sw.product_block(start, ss, k_scale, ww, tb);
                let sb = &ss[start..start + tb.len()];
                [block_dot(tb, tb), block_dot(tb, sb)]
            },
        );
    }

    /// y += alpha p + omega s; r = s - omega t; per block, r . r and
    /// r_hat . r.
    pub(super) fn full_step(&mut self, team: &Team, sw: &Sweeps, alpha: f64, omega_k: f64) {
        let block_len = sw.block_len;
        let (pp, ss, tv, rh) = (&*self.p, &*self.s, &*self.t, &*self.r_hat);
        team.chunks_mut_many(
            [&mut self.y[..], &mut self.r[..]],
            block_len,
            &mut self.block_sums,
            |start, [yb, rb]| {
                for li in 0..yb.len() {
                    let i = start + li;
                    yb[li] += alpha * pp[i] + omega_k * ss[i];
                    rb[li] = ss[i] - omega_k * tv[i];
                }
                [
                    block_dot(rb, rb),
                    block_dot(&rh[start..start + rb.len()], rb),
                ]
            },
        );
    }

    /// x = D^-1/2 M2^-1 y and ||b - A x|| / ||b||; `work` is left holding the
    /// scaled system's residual D^-1/2 (b - A x).
    pub(super) fn true_residual(
        &mut self,
        team: &Team,
        a: &CsMat<f64>,
        sw: &Sweeps,
        b: &[f64],
        b_norm: f64,
        x: &mut [f64],
    ) -> f64 {
        x.copy_from_slice(&self.y);
        sw.backward(team, x);
        for (xi, u) in x.iter_mut().zip(sw.unscale) {
            *xi *= u;
        }
        let res = residual(team, a, b, x, &mut self.work, &mut self.partial).sqrt() / b_norm;
        for (w, u) in self.work.iter_mut().zip(sw.unscale) {
            *w *= u;
        }
        res
    }

    /// Restart BiCGSTAB from the true residual (in `work`): r = M1^-1 work.
    pub(super) fn restart(&mut self, team: &Team, sw: &Sweeps) {
        self.r.copy_from_slice(&self.work);
        sw.forward(team, &mut self.r);
        self.r_hat.copy_from_slice(&self.r);
        self.p.iter_mut().for_each(|e| *e = 0.0);
        self.v.iter_mut().for_each(|e| *e = 0.0);
    }
}
