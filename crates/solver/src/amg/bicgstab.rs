//! BiCGSTAB (van der Vorst 1992) right-preconditioned by the cycle, its
//! vector operations fused with their dot products over the fine level's
//! blocks of rows.

use super::csr::Csr;
use super::AmgBiCgStab;
use crate::linear_solver::SolveReport;
use crate::team::Team;

impl AmgBiCgStab {
    /// Solve A x = b (A the matrix of the last `setup`) from the guess in x
    /// with right-preconditioned BiCGSTAB (van der Vorst 1992), stopping at
    /// ||b - A x|| <= tol ||b|| or after `max_iter` iterations.
    pub fn solve(
        &mut self,
        team: &Team,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> SolveReport {
        let n = b.len();
        assert_eq!(n, self.levels[0].a.rows(), "solve follows setup");
        let mut r = std::mem::take(&mut self.r);
        let mut r_hat = std::mem::take(&mut self.r_hat);
        let mut p = std::mem::take(&mut self.p);
        let mut v = std::mem::take(&mut self.v);
        let mut s = std::mem::take(&mut self.s);
        let mut t = std::mem::take(&mut self.t);
        let mut p_hat = std::mem::take(&mut self.p_hat);
        let mut s_hat = std::mem::take(&mut self.s_hat);
        let mut scratch = std::mem::take(&mut self.scratch);
        for w in [
            &mut r,
            &mut r_hat,
            &mut p,
            &mut v,
            &mut s,
            &mut t,
            &mut p_hat,
            &mut s_hat,
            &mut scratch,
        ] {
            w.clear();
            w.resize(n, 0.0);
        }
        let report = self.iterate(
            team,
            b,
            x,
            tol,
            max_iter,
            [
                &mut r,
                &mut r_hat,
                &mut p,
                &mut v,
                &mut s,
                &mut t,
                &mut p_hat,
                &mut s_hat,
                &mut scratch,
            ],
        );
        (self.r, self.r_hat, self.p, self.v) = (r, r_hat, p, v);
        (self.s, self.t, self.p_hat, self.s_hat) = (s, t, p_hat, s_hat);
        self.scratch = scratch;
        report
    }

    /// BiCGSTAB's loop. Every vector operation runs in the team's jobs over
    /// the fine level's blocks of rows, each dot product as per-block sums
    /// added in block order: the results do not depend on the thread count.
    fn iterate(
        &mut self,
        team: &Team,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        work: [&mut Vec<f64>; 9],
    ) -> SolveReport {
        let [r, r_hat, p, v, s, t, p_hat, s_hat, scratch] = work;
        let n = b.len();
        let block = self.levels[0].a.block.max(1);
        let mut sums = std::mem::take(&mut self.sums);
        sums.clear();
        sums.resize(n.div_ceil(block), [0.0; 2]);
        let total = |sums: &[[f64; 2]], k: usize| sums.iter().map(|s| s[k]).sum::<f64>();
        // r = b - A x; r . r and b . b.
        residual_and_norms(team, &self.levels[0].a, b, x, r, block, &mut sums);
        let b_norm = total(&sums, 1).sqrt();
        let report = 'solve: {
            if b_norm == 0.0 {
                x.iter_mut().for_each(|v| *v = 0.0);
                break 'solve SolveReport {
                    iterations: 0,
                    relative_residual: 0.0,
                    converged: true,
                };
            }
            let mut rho = total(&sums, 0); // r_hat . r with r_hat = r
            let mut res = rho.sqrt() / b_norm;
            if res <= tol {
                break 'solve SolveReport {
                    iterations: 0,
                    relative_residual: res,
                    converged: true,
                };
            }
            r_hat.copy_from_slice(r);
            let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
            for it in 1..=max_iter {
                if rho == 0.0 || !rho.is_finite() {
                    break 'solve SolveReport {
                        iterations: it - 1,
                        relative_residual: res,
                        converged: false,
                    };
                }
                let beta = (rho / rho_old) * (alpha / omega);
                // p = r + beta (p - omega v).
                new_direction(team, p, r, v, beta, omega, block);
                self.precondition(team, p, p_hat, scratch);
                // v = A p_hat; r_hat . v.
                product_and_dot(team, &self.levels[0].a, p_hat, r_hat, v, block, &mut sums);
                alpha = rho / total(&sums, 0);
                // s = r - alpha v; s . s.
                subtract_and_norm(team, r, v, alpha, s, block, &mut sums);
                let s_norm = total(&sums, 0).sqrt() / b_norm;
                if s_norm <= tol {
                    // x += alpha p_hat.
                    add_scaled(team, x, p_hat, alpha, block);
                    break 'solve SolveReport {
                        iterations: it,
                        relative_residual: s_norm,
                        converged: true,
                    };
                }
                self.precondition(team, s, s_hat, scratch);
                // t = A s_hat; t . t and t . s.
                product_and_norms(team, &self.levels[0].a, s_hat, s, t, block, &mut sums);
                let tt = total(&sums, 0);
                omega = if tt > 0.0 { total(&sums, 1) / tt } else { 0.0 };
                // x += alpha p_hat + omega s_hat; r = s - omega t; r . r and
                // r_hat . r.
                {
                    let (ph, sh, ss, tv, rh) = (&*p_hat, &*s_hat, &*s, &*t, &*r_hat);
                    team.chunks_mut_many(
                        [&mut x[..], &mut r[..]],
                        block,
                        &mut sums,
                        |lo, [xb, rb]| {
                            for li in 0..xb.len() {
                                let i = lo + li;
                                xb[li] += alpha * ph[i] + omega * sh[i];
                                rb[li] = ss[i] - omega * tv[i];
                            }
                            [block_dot(rb, rb), block_dot(&rh[lo..lo + rb.len()], rb)]
                        },
                    );
                }
                res = total(&sums, 0).sqrt() / b_norm;
                if res <= tol || omega == 0.0 {
                    break 'solve SolveReport {
                        iterations: it,
                        relative_residual: res,
                        converged: res <= tol,
                    };
                }
                rho_old = rho;
                rho = total(&sums, 1);
            }
            SolveReport {
                iterations: max_iter,
                relative_residual: res,
                converged: false,
            }
        };
        self.sums = sums;
        report
    }
}

/// r = b - A x; per block, r . r and b . b.
fn residual_and_norms(
    team: &Team,
    fine: &Csr,
    b: &[f64],
    x: &[f64],
    r: &mut [f64],
    block: usize,
    sums: &mut [[f64; 2]],
) {
    team.chunks_mut_many([r], block, sums, |lo, [rb]| {
        fine.product_rows(x, rb, lo);
        let bb = &b[lo..lo + rb.len()];
        for (e, bi) in rb.iter_mut().zip(bb) {
            *e = bi - *e;
        }
        [block_dot(rb, rb), block_dot(bb, bb)]
    });
}

/// p = r + beta (p - omega v).
fn new_direction(
    team: &Team,
    p: &mut [f64],
    r: &[f64],
    v: &[f64],
    beta: f64,
    omega: f64,
    block: usize,
) {
    team.chunks_mut(p, block, |lo, pb| {
        for (li, e) in pb.iter_mut().enumerate() {
            *e = r[lo + li] + beta * (*e - omega * v[lo + li]);
        }
    });
}

/// v = A p_hat; per block, r_hat . v.
fn product_and_dot(
    team: &Team,
    fine: &Csr,
    p_hat: &[f64],
    r_hat: &[f64],
    v: &mut [f64],
    block: usize,
    sums: &mut [[f64; 2]],
) {
    team.chunks_mut_many([v], block, sums, |lo, [vb]| {
        fine.product_rows(p_hat, vb, lo);
        [block_dot(&r_hat[lo..lo + vb.len()], vb), 0.0]
    });
}

/// s = r - alpha v; per block, s . s.
fn subtract_and_norm(
    team: &Team,
    r: &[f64],
    v: &[f64],
    alpha: f64,
    s: &mut [f64],
    block: usize,
    sums: &mut [[f64; 2]],
) {
    team.chunks_mut_many([s], block, sums, |lo, [sb]| {
        for (li, e) in sb.iter_mut().enumerate() {
            *e = r[lo + li] - alpha * v[lo + li];
        }
        [block_dot(sb, sb), 0.0]
    });
}

/// x += alpha p_hat.
fn add_scaled(team: &Team, x: &mut [f64], p_hat: &[f64], alpha: f64, block: usize) {
    team.chunks_mut(x, block, |lo, xb| {
        for (li, e) in xb.iter_mut().enumerate() {
            *e += alpha * p_hat[lo + li];
        }
    });
}

/// t = A s_hat; per block, t . t and t . s.
fn product_and_norms(
    team: &Team,
    fine: &Csr,
    s_hat: &[f64],
    s: &[f64],
    t: &mut [f64],
    block: usize,
    sums: &mut [[f64; 2]],
) {
    team.chunks_mut_many([t], block, sums, |lo, [tb]| {
        fine.product_rows(s_hat, tb, lo);
        let sb = &s[lo..lo + tb.len()];
        [block_dot(tb, tb), block_dot(tb, sb)]
    });
}

/// Sum of x_i y_i over one block, in index order.
#[inline]
fn block_dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}
