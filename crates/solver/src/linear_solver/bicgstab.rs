//! BiCGSTAB (van der Vorst 1992) with the preconditioner as a closure:
//! Jacobi (`BiCgStab::solve`) or ILU(0) (`ilu.rs`).

use super::jacobi;
use super::vector::{dot, mat_vec, update};
use super::SolveReport;
use sprs::CsMat;

/// Work vectors kept between solves so the step loop does not allocate.
#[derive(Default)]
pub struct BiCgStab {
    r: Vec<f64>,
    r_hat: Vec<f64>,
    p: Vec<f64>,
    v: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
    p_hat: Vec<f64>,
    s_hat: Vec<f64>,
    inv_diag: Vec<f64>,
    partial: Vec<f64>,
}

impl BiCgStab {
    /// Solve A x = b from the initial guess in `x` (warm start), stopping at
    /// ||b - A x|| <= tol ||b|| or after `max_iter` iterations.
    pub fn solve(
        &mut self,
        a: &CsMat<f64>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> SolveReport {
        self.prepare(b.len());
        self.inv_diag.clear();
        self.inv_diag.resize(b.len(), 0.0);
        // Jacobi preconditioner M = diag(A).
        jacobi::inverse_diagonal(a, &mut self.inv_diag);

        let inv_diag = std::mem::take(&mut self.inv_diag);
        let report = self.iterate(a, b, x, tol, max_iter, |v, out| {
            jacobi::precondition(&inv_diag, v, out)
        });
        self.inv_diag = inv_diag;
        report
    }

    /// The work vectors, zeroed at length n.
    pub(crate) fn prepare(&mut self, n: usize) {
        for v in [
            &mut self.r,
            &mut self.r_hat,
            &mut self.p,
            &mut self.v,
            &mut self.s,
            &mut self.t,
            &mut self.p_hat,
            &mut self.s_hat,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    /// Right-preconditioned BiCGSTAB from the guess in `x`: `apply(v, out)`
    /// sets out = M^-1 v. The work vectors must be `prepare`d at b's length.
    pub(crate) fn iterate(
        &mut self,
        a: &CsMat<f64>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        apply: impl Fn(&[f64], &mut [f64]),
    ) -> SolveReport {
        let b_norm = dot(b, b, &mut self.partial).sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return SolveReport {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        mat_vec(a, x, &mut self.t);
        let ax = &self.t;
        update(&mut self.r, |i, _| b[i] - ax[i]);
        let mut res = dot(&self.r, &self.r, &mut self.partial).sqrt() / b_norm;
        if res <= tol {
            return SolveReport {
                iterations: 0,
                relative_residual: res,
                converged: true,
            };
        }
        self.r_hat.copy_from_slice(&self.r);
        let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
        for it in 1..=max_iter {
            let rho = dot(&self.r_hat, &self.r, &mut self.partial);
            if rho == 0.0 || !rho.is_finite() {
                return SolveReport {
                    iterations: it - 1,
                    relative_residual: res,
                    converged: false,
                };
            }
            let beta = (rho / rho_old) * (alpha / omega);
            let (v, r) = (&self.v, &self.r);
            update(&mut self.p, |i, p| r[i] + beta * (p - omega * v[i]));
            apply(&self.p, &mut self.p_hat);
            mat_vec(a, &self.p_hat, &mut self.v);
            alpha = rho / dot(&self.r_hat, &self.v, &mut self.partial);
            let (v, r) = (&self.v, &self.r);
            update(&mut self.s, |i, _| r[i] - alpha * v[i]);
            let s_norm = dot(&self.s, &self.s, &mut self.partial).sqrt() / b_norm;
            if s_norm <= tol {
                let ph = &self.p_hat;
                update(x, |i, xi| xi + alpha * ph[i]);
                return SolveReport {
                    iterations: it,
                    relative_residual: s_norm,
                    converged: true,
                };
            }
            apply(&self.s, &mut self.s_hat);
            mat_vec(a, &self.s_hat, &mut self.t);
            let tt = dot(&self.t, &self.t, &mut self.partial);
            omega = if tt > 0.0 {
                dot(&self.t, &self.s, &mut self.partial) / tt
            } else {
                0.0
            };
            let (ph, sh) = (&self.p_hat, &self.s_hat);
            update(x, |i, xi| xi + alpha * ph[i] + omega * sh[i]);
            let (s, t) = (&self.s, &self.t);
            update(&mut self.r, |i, _| s[i] - omega * t[i]);
            res = dot(&self.r, &self.r, &mut self.partial).sqrt() / b_norm;
            if res <= tol {
                return SolveReport {
                    iterations: it,
                    relative_residual: res,
                    converged: true,
                };
            }
            if omega == 0.0 {
                return SolveReport {
                    iterations: it,
                    relative_residual: res,
                    converged: false,
                };
            }
            rho_old = rho;
        }
        SolveReport {
            iterations: max_iter,
            relative_residual: res,
            converged: false,
        }
    }
}
