//! BiCGSTAB on the SSOR-split system (`SsorBiCgStab`): the set-up of the
//! blocks and of the scaled matrix, the loop, and its checks of the true
//! residual.

use super::fused::SplitVectors;
use super::sweeps::{RowSplit, Sweeps};
use super::vector::{dot, residual, total};
use super::SolveReport;
use crate::team::Team;
use sprs::CsMat;

/// Symmetric successive over-relaxation (SSOR) as a split preconditioner,
/// applied with Eisenstat's trick (Eisenstat 1981; Saad, Iterative Methods
/// for Sparse Linear Systems, 2nd ed., sec. 9.2.2). With A = D + L + U + O,
/// L and U the strict lower and upper parts inside diagonal blocks of rows
/// and O the couplings between blocks, M1 = D/omega + L, M2 = D/omega + U,
/// BiCGSTAB runs on A^ = M1^-1 A M2^-1, and
///   A^ v = t + M1^-1 (v - (2 - omega) (D/omega) t + O t),  t = M2^-1 v:
/// one backward and one forward sweep, the cost of one product. The blocks
/// (block SSOR) let the sweeps run in parallel; their count depends on the
/// system's size only, never on the thread count, so results do not either.
#[derive(Default)]
pub struct SsorBiCgStab {
    /// The matrix's column indices as u32, in-block ones relative to the
    /// block's first row (half the index traffic of the sweeps, no offset).
    local: Vec<u32>,
    split: Vec<RowSplit>,
    bounds: Vec<usize>,
    /// The matrix scaled to a unit diagonal, D^-1/2 A D^-1/2, and D^-1/2.
    scaled: Vec<f64>,
    unscale: Vec<f64>,
    /// BiCGSTAB's vectors on the split system.
    vectors: SplitVectors,
}

/// Rows per SSOR block: one block below 3,000 unknowns, else an even number
/// of blocks of at least 1,500 rows, so that two threads share the sweeps
/// (`examples/ppe_solver_compare.rs` measures the choice). The count depends
/// on n only.
pub fn ssor_block_len(n: usize) -> usize {
    let blocks = if n < 3000 { 1 } else { (n / 1500) & !1 };
    n.div_ceil(blocks).max(1)
}

/// Rows per part of the parallel set-up.
const SETUP_ROWS: usize = 512;

impl SsorBiCgStab {
    /// Solve A x = b from the initial guess in `x`, stopping at
    /// ||b - A x|| <= tol ||b|| (the true residual, checked on x itself) or
    /// after `max_iter` iterations; `omega` in (0, 2) is the relaxation.
    #[allow(clippy::too_many_arguments)]
    pub fn solve(
        &mut self,
        team: &Team,
        a: &CsMat<f64>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        omega: f64,
    ) -> SolveReport {
        assert!(a.is_csr() && a.rows() == a.cols() && b.len() == a.rows());
        assert!(omega > 0.0 && omega < 2.0, "SSOR needs 0 < omega < 2");
        let n = b.len();
        self.zero_vectors(n);
        assert!(n < u32::MAX as usize, "SSOR indexes columns with u32");
        let block_len = ssor_block_len(n);
        self.split_rows(team, a, block_len);
        self.scale_entries(team, a, block_len);
        let k_scale = 2.0 - omega; // (2/omega - 1) D = (2 - omega) D/omega
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let sw = Sweeps {
            indptr,
            local: &self.local,
            data: &self.scaled,
            split: &self.split,
            // SSOR of the unit-diagonal matrix: D^-1/2 A D^-1/2 = I + L + U.
            diag: 1.0 / omega,
            inv_diag: omega,
            unscale: &self.unscale,
            block_len,
        };

        let k = &mut self.vectors;
        let b_norm = dot(b, b, &mut k.partial).sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return SolveReport {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        // r^ = M1^-1 (b - A x0), y = M2 x0.
        let mut res = residual(team, a, b, x, &mut k.r, &mut k.partial).sqrt() / b_norm;
        if res <= tol {
            return SolveReport {
                iterations: 0,
                relative_residual: res,
                converged: true,
            };
        }
        // The scaled system: r~ = D^-1/2 r, x~ = D^1/2 x.
        k.scale(team, &sw, x);
        // The split system's residual is a proxy for the true one: iterate
        // until the proxy is below `target`, then check the true residual
        // and tighten the target if it is not yet met.
        let r_hat_norm0 = dot(&k.r, &k.r, &mut k.partial).sqrt();
        let mut target = tol / res * r_hat_norm0;
        k.r_hat.copy_from_slice(&k.r);
        let parts = n.div_ceil(block_len);
        k.block_sums.clear();
        k.block_sums.resize(parts, [0.0; 2]);
        // Every vector operation runs inside the team's block jobs (five a
        // iteration), each dot product as per-block partial sums added in
        // block order: the results do not depend on the thread count.
        let (mut rho_old, mut alpha, mut omega_k) = (1.0, 1.0, 1.0);
        let mut rho = dot(&k.r_hat, &k.r, &mut k.partial);
        let mut it = 0;
        while it < max_iter {
            it += 1;
            if rho == 0.0 || !rho.is_finite() {
                break;
            }
            let beta = (rho / rho_old) * (alpha / omega_k);
            // p = r + beta (p - omega v); work = M2^-1 p, block-local.
            k.new_direction(team, &sw, beta, omega_k);
            // v = A^ p; r_hat . v.
            k.product_p(team, &sw, k_scale);
            alpha = rho / total(&k.block_sums, 0);
            // s = r - alpha v; s . s; work = M2^-1 s (spent if s is enough).
            k.residual_s(team, &sw, alpha);
            let s_norm = total(&k.block_sums, 0).sqrt();
            // Half a step is enough when s is small: y += alpha p; else the
            // full step. Either way the true residual is checked when the
            // split system's residual is below the target.
            let half_step = s_norm <= target;
            let checkpoint = if half_step {
                for i in 0..n {
                    k.y[i] += alpha * k.p[i];
                }
                true
            } else {
                // t = A^ s; t . t and t . s.
                k.product_s(team, &sw, k_scale);
                let tt = total(&k.block_sums, 0);
                omega_k = if tt > 0.0 {
                    total(&k.block_sums, 1) / tt
                } else {
                    0.0
                };
                // y += alpha p + omega s; r = s - omega t; r . r and r_hat . r.
                k.full_step(team, &sw, alpha, omega_k);
                let r_norm = total(&k.block_sums, 0).sqrt();
                rho_old = rho;
                rho = total(&k.block_sums, 1);
                r_norm <= target || omega_k == 0.0
            };
            if checkpoint {
                let res_now = k.true_residual(team, a, &sw, b, b_norm, x);
                res = res_now;
                if res_now <= tol {
                    return SolveReport {
                        iterations: it,
                        relative_residual: res_now,
                        converged: true,
                    };
                }
                if !half_step && omega_k == 0.0 {
                    break; // breakdown: t is orthogonal to s
                }
                target *= 0.5 * tol / res_now;
                k.restart(team, &sw);
                (rho_old, alpha, omega_k) = (1.0, 1.0, 1.0);
                rho = dot(&k.r_hat, &k.r, &mut k.partial);
            }
        }
        let res_now = k.true_residual(team, a, &sw, b, b_norm, x);
        SolveReport {
            iterations: it,
            relative_residual: if res_now.is_finite() { res_now } else { res },
            converged: false,
        }
    }

    /// The work vectors and D^-1/2, zeroed at length n.
    fn zero_vectors(&mut self, n: usize) {
        let k = &mut self.vectors;
        for v in [
            &mut self.unscale,
            &mut k.y,
            &mut k.r,
            &mut k.r_hat,
            &mut k.p,
            &mut k.v,
            &mut k.s,
            &mut k.t,
            &mut k.work,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
    }

    /// Each row's split into earlier blocks | lower | diagonal | upper |
    /// later blocks, and D^-1/2; rows in parallel.
    fn split_rows(&mut self, team: &Team, a: &CsMat<f64>, block_len: usize) {
        let n = a.rows();
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let (indices, data) = (a.indices(), a.data());
        self.split.resize(n, RowSplit::default());
        team.for_each_mut2(
            &mut self.split,
            &mut self.unscale,
            512,
            |i, split, unscale| {
                let row = &indices[indptr[i]..indptr[i + 1]];
                assert!(
                    row.windows(2).all(|w| w[0] < w[1]),
                    "SSOR needs sorted rows"
                );
                let block_start = i / block_len * block_len;
                let block_end = (block_start + block_len).min(n);
                let k = indptr[i] + row.partition_point(|&c| c < i);
                let d = if k < indptr[i + 1] && indices[k] == i {
                    data[k]
                } else {
                    0.0
                };
                // A row without a positive diagonal cannot be swept: the caller's
                // matrix is wrong, so say so rather than divide by zero.
                assert!(d > 0.0, "SSOR needs a positive diagonal (row {i}: {d})");
                *split = RowSplit {
                    lo: indptr[i] + row.partition_point(|&c| c < block_start),
                    diag_pos: k,
                    hi: indptr[i] + row.partition_point(|&c| c < block_end),
                };
                *unscale = 1.0 / d.sqrt();
            },
        );
    }

    /// Block-local columns and the scaled entries, chunks of rows in
    /// parallel.
    fn scale_entries(&mut self, team: &Team, a: &CsMat<f64>, block_len: usize) {
        let n = a.rows();
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let (indices, data) = (a.indices(), a.data());
        self.local.resize(data.len(), 0);
        self.scaled.resize(data.len(), 0.0);
        self.bounds.clear();
        self.bounds
            .extend((0..=n.div_ceil(SETUP_ROWS)).map(|c| indptr[(c * SETUP_ROWS).min(n)]));
        let (split, unscale) = (&self.split, &self.unscale);
        team.ranges_mut2(
            &mut self.local,
            &mut self.scaled,
            &self.bounds,
            |c, local, scaled| {
                let first = c * SETUP_ROWS;
                for i in first..(first + SETUP_ROWS).min(n) {
                    let block_start = i / block_len * block_len;
                    let RowSplit { lo, hi, .. } = split[i];
                    for k in indptr[i]..indptr[i + 1] {
                        let col = indices[k];
                        let lk = k - indptr[first];
                        local[lk] = (if (lo..hi).contains(&k) {
                            col - block_start
                        } else {
                            col
                        }) as u32;
                        scaled[lk] = data[k] * unscale[i] * unscale[col];
                    }
                }
            },
        );
    }
}
