//! BiCGSTAB (van der Vorst 1992) over an sprs CSR matrix, preconditioned
//! by block SSOR (`SsorBiCgStab`, the default) or Jacobi (`BiCgStab`;
//! `numerics.ppe_preconditioner`). The PPE matrix is not symmetric (dummy particles copy the pressure
//! of another row's unknown), so CG does not apply. Products and dot products
//! run in parallel with a fixed chunking, so that results are bit-identical
//! whatever the thread count.

use crate::team::Team;
use rayon::prelude::*;
use sprs::CsMat;

const CHUNK: usize = 2048;
/// Element-wise work per parallel task: below this, rayon's task overhead
/// outweighs the work (measured: PPE solves at 2,000-6,000 unknowns spent
/// more time in the scheduler than in arithmetic).
const MIN_LEN: usize = 4096;

/// Below this length a vector update runs on the calling thread: rayon's
/// fork-join costs more than the arithmetic (PPE systems of experiment 1 at
/// dr = 0.006 have ~1,200 unknowns).
const SEQUENTIAL_BELOW: usize = 16_384;

/// out[i] = f(i, out[i]) for every i, in parallel for long vectors. Each
/// element is computed the same way either way: results do not depend on
/// the thread count.
#[inline]
fn update<F: Fn(usize, f64) -> f64 + Sync>(out: &mut [f64], f: F) {
    if out.len() < SEQUENTIAL_BELOW {
        for (i, o) in out.iter_mut().enumerate() {
            *o = f(i, *o);
        }
    } else {
        out.par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, o)| *o = f(i, *o));
    }
}

/// Deterministic parallel dot product: fixed chunks summed in order.
pub fn dot(a: &[f64], b: &[f64], partial: &mut Vec<f64>) -> f64 {
    let chunks = a.len().div_ceil(CHUNK);
    partial.resize(chunks, 0.0);
    if a.len() < SEQUENTIAL_BELOW {
        for (c, out) in partial.iter_mut().enumerate() {
            let s = c * CHUNK;
            let e = (s + CHUNK).min(a.len());
            *out = a[s..e].iter().zip(&b[s..e]).map(|(x, y)| x * y).sum();
        }
        return partial.iter().sum();
    }
    partial
        .par_iter_mut()
        .with_min_len(4)
        .enumerate()
        .for_each(|(c, out)| {
            let s = c * CHUNK;
            let e = (s + CHUNK).min(a.len());
            *out = a[s..e].iter().zip(&b[s..e]).map(|(x, y)| x * y).sum();
        });
    partial.iter().sum()
}

/// y = A x, rows in parallel for long vectors. The product is the solver's
/// hot spot (about 60% of all instructions, callgrind, experiment 1 at
/// dr = 0.006), so the row loop indexes without bounds checks.
pub fn mat_vec(a: &CsMat<f64>, x: &[f64], y: &mut [f64]) {
    assert_eq!(x.len(), a.cols(), "x has the matrix's column count");
    assert_eq!(y.len(), a.rows(), "y has the matrix's row count");
    let indptr = a.indptr();
    let indptr = indptr.raw_storage();
    let indices = a.indices();
    let data = a.data();
    let row = |i: usize| {
        let (s, e) = (indptr[i], indptr[i + 1]);
        let mut acc = 0.0;
        for k in s..e {
            // SAFETY: a CsMat's indptr is non-decreasing and bounded by
            // nnz = data.len() = indices.len(), and every column index is
            // below cols = x.len() (checked by CsMat::new and above).
            unsafe { acc += *data.get_unchecked(k) * *x.get_unchecked(*indices.get_unchecked(k)) }
        }
        acc
    };
    if y.len() < 2048 {
        for (i, yi) in y.iter_mut().enumerate() {
            *yi = row(i);
        }
    } else {
        y.par_iter_mut()
            .with_min_len(MIN_LEN / 8)
            .enumerate()
            .for_each(|(i, yi)| *yi = row(i));
    }
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    pub iterations: usize,
    /// ||b - A x|| / ||b|| at exit (0 when b = 0).
    pub relative_residual: f64,
    pub converged: bool,
}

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
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let (indices, data) = (a.indices(), a.data());
        self.inv_diag
            .par_iter_mut()
            .with_min_len(MIN_LEN)
            .enumerate()
            .for_each(|(i, d)| {
                let mut diag = 0.0;
                for k in indptr[i]..indptr[i + 1] {
                    if indices[k] == i {
                        diag = data[k];
                    }
                }
                *d = if diag != 0.0 { 1.0 / diag } else { 1.0 };
            });

        let inv_diag = std::mem::take(&mut self.inv_diag);
        let report = self.iterate(a, b, x, tol, max_iter, |v, out| {
            precondition(&inv_diag, v, out)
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
    y: Vec<f64>,
    r: Vec<f64>,
    r_hat: Vec<f64>,
    p: Vec<f64>,
    v: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
    work: Vec<f64>,
    partial: Vec<f64>,
    /// Per-block partial sums of the fused iteration's dot products.
    block_sums: Vec<[f64; 2]>,
}

/// Rows per SSOR block: one block below 3,000 unknowns, else an even number
/// of blocks of at least 1,500 rows, so that two threads share the sweeps
/// (`examples/ppe_solver_compare.rs` measures the choice). The count depends
/// on n only.
pub fn ssor_block_len(n: usize) -> usize {
    let blocks = if n < 3000 { 1 } else { (n / 1500) & !1 };
    n.div_ceil(blocks).max(1)
}

/// Row i's entries split at the SSOR blocks (see `Sweeps`).
#[derive(Clone, Copy, Default)]
struct RowSplit {
    lo: usize,
    diag_pos: usize,
    hi: usize,
}

/// Rows per part of the parallel set-up.
const SETUP_ROWS: usize = 512;

/// The parts of a CSR matrix the sweeps read. Row i's entries are
/// indptr[i] .. lo[i] (columns of earlier blocks), lo[i] .. diag_pos[i]
/// (lower, in block), diag_pos[i] (diagonal), .. hi[i] (upper, in block),
/// hi[i] .. indptr[i + 1] (later blocks).
struct Sweeps<'a> {
    indptr: &'a [usize],
    /// Column of entry k: relative to the row's block start for
    /// lo[i] <= k < hi[i], else global.
    local: &'a [u32],
    data: &'a [f64],
    split: &'a [RowSplit],
    /// D / omega of the unit-diagonal matrix: 1 / omega.
    diag: f64,
    /// omega / D = omega: a product, not a division, on the sweeps'
    /// critical path.
    inv_diag: f64,
    /// D^-1/2 of the unscaled matrix: the sweeps work on D^-1/2 A D^-1/2.
    unscale: &'a [f64],
    block_len: usize,
}

impl Sweeps<'_> {
    // SAFETY (all sweeps): a CsMat's indptr is non-decreasing and bounded by
    // nnz, every column index is below n = the vectors' length (asserted by
    // `solve`), indptr[i] <= lo[i] <= diag_pos[i] < hi[i] <= indptr[i + 1]
    // and the columns in lo[i] .. hi[i] lie in row i's block (built so), so
    // `c - start` indexes the block's own chunk.

    /// Solve (D/omega + L) y = w in place, block by block (y holds w).
    fn forward_block(&self, start: usize, y: &mut [f64]) {
        for li in 0..y.len() {
            let i = start + li;
            unsafe {
                // Increasing columns: the last term needs the row just
                // solved, so the rest of the sum overlaps its latency.
                let mut acc = *y.get_unchecked(li);
                for k in self.split.get_unchecked(i).lo..self.split.get_unchecked(i).diag_pos {
                    acc -= *self.data.get_unchecked(k)
                        * *y.get_unchecked(*self.local.get_unchecked(k) as usize);
                }
                *y.get_unchecked_mut(li) = acc * self.inv_diag;
            }
        }
    }

    /// Solve (D/omega + U) t = v in place, block by block.
    fn backward_block(&self, start: usize, t: &mut [f64]) {
        for li in (0..t.len()).rev() {
            let i = start + li;
            unsafe {
                // Decreasing columns, for the same reason as the forward sweep.
                let mut acc = *t.get_unchecked(li);
                for k in
                    (self.split.get_unchecked(i).diag_pos + 1..self.split.get_unchecked(i).hi).rev()
                {
                    acc -= *self.data.get_unchecked(k)
                        * *t.get_unchecked(*self.local.get_unchecked(k) as usize);
                }
                *t.get_unchecked_mut(li) = acc * self.inv_diag;
            }
        }
    }

    fn backward(&self, team: &Team, t: &mut [f64]) {
        assert_eq!(t.len(), self.unscale.len());
        team.chunks_mut(t, self.block_len, |start, tb| {
            self.backward_block(start, tb)
        });
    }

    fn forward(&self, team: &Team, y: &mut [f64]) {
        assert_eq!(y.len(), self.unscale.len());
        team.chunks_mut(y, self.block_len, |start, yb| self.forward_block(start, yb));
    }

    /// out = (D/omega + U) v.
    fn upper_product(&self, v: &[f64], out: &mut [f64]) {
        for i in 0..v.len() {
            let mut acc = self.diag * v[i];
            let start = i / self.block_len * self.block_len;
            for k in self.split[i].diag_pos + 1..self.split[i].hi {
                acc += self.data[k] * v[start + self.local[k] as usize];
            }
            out[i] = acc;
        }
    }

    /// Block `start` of out = A^ v = t + M1^-1 (v - (2 - omega) (D/omega) t
    /// + O t), given t = M2^-1 v in full (O: the entries outside the blocks).
    fn product_block(&self, start: usize, v: &[f64], k_scale: f64, t: &[f64], ob: &mut [f64]) {
        assert!(v.len() == t.len() && v.len() == self.unscale.len() && start + ob.len() <= v.len());
        for (li, o) in ob.iter_mut().enumerate() {
            let i = start + li;
            // SAFETY: as for the sweeps; t has n elements.
            unsafe {
                let mut acc = v[i] - k_scale * self.diag * t[i];
                for k in *self.indptr.get_unchecked(i)..self.split.get_unchecked(i).lo {
                    acc += *self.data.get_unchecked(k)
                        * *t.get_unchecked(*self.local.get_unchecked(k) as usize);
                }
                for k in self.split.get_unchecked(i).hi..*self.indptr.get_unchecked(i + 1) {
                    acc += *self.data.get_unchecked(k)
                        * *t.get_unchecked(*self.local.get_unchecked(k) as usize);
                }
                *o = acc;
            }
        }
        self.forward_block(start, ob);
        for (o, ti) in ob.iter_mut().zip(&t[start..]) {
            *o += ti;
        }
    }
}

/// Sum of x_i y_i over one block, in index order.
#[inline]
fn block_dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Sum of per-block partial sums, in block order.
#[inline]
fn total<const K: usize>(partial: &[[f64; K]], k: usize) -> f64 {
    partial.iter().map(|p| p[k]).sum()
}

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
        for v in [
            &mut self.unscale,
            &mut self.y,
            &mut self.r,
            &mut self.r_hat,
            &mut self.p,
            &mut self.v,
            &mut self.s,
            &mut self.t,
            &mut self.work,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
        assert!(n < u32::MAX as usize, "SSOR indexes columns with u32");
        let block_len = ssor_block_len(n);
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let (indices, data) = (a.indices(), a.data());
        self.split.resize(n, RowSplit::default());
        // Each row's split into earlier blocks | lower | diagonal | upper |
        // later blocks, and D^-1/2; rows in parallel.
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
        // Block-local columns and the scaled entries, chunks of rows in
        // parallel.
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
        let k_scale = 2.0 - omega; // (2/omega - 1) D = (2 - omega) D/omega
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

        let b_norm = dot(b, b, &mut self.partial).sqrt();
        if b_norm == 0.0 {
            x.iter_mut().for_each(|v| *v = 0.0);
            return SolveReport {
                iterations: 0,
                relative_residual: 0.0,
                converged: true,
            };
        }
        // r^ = M1^-1 (b - A x0), y = M2 x0.
        let mut res = residual(team, a, b, x, &mut self.r, &mut self.partial).sqrt() / b_norm;
        if res <= tol {
            return SolveReport {
                iterations: 0,
                relative_residual: res,
                converged: true,
            };
        }
        // The scaled system: r~ = D^-1/2 r, x~ = D^1/2 x.
        for i in 0..n {
            self.r[i] *= self.unscale[i];
            self.work[i] = x[i] / self.unscale[i];
        }
        sw.forward(team, &mut self.r);
        sw.upper_product(&self.work, &mut self.y);
        // The split system's residual is a proxy for the true one: iterate
        // until the proxy is below `target`, then check the true residual
        // and tighten the target if it is not yet met.
        let r_hat_norm0 = dot(&self.r, &self.r, &mut self.partial).sqrt();
        let mut target = tol / res * r_hat_norm0;
        self.r_hat.copy_from_slice(&self.r);
        let Self {
            y,
            r,
            r_hat,
            p,
            v,
            s,
            t,
            work,
            partial,
            block_sums,
            ..
        } = self;
        let parts = n.div_ceil(block_len);
        block_sums.clear();
        block_sums.resize(parts, [0.0; 2]);
        // Every vector operation runs inside the team's block jobs (five a
        // iteration), each dot product as per-block partial sums added in
        // block order: the results do not depend on the thread count.
        let (mut rho_old, mut alpha, mut omega_k) = (1.0, 1.0, 1.0);
        let mut rho = dot(r_hat, r, partial);
        let mut it = 0;
        while it < max_iter {
            it += 1;
            if rho == 0.0 || !rho.is_finite() {
                break;
            }
            let beta = (rho / rho_old) * (alpha / omega_k);
            // p = r + beta (p - omega v); work = M2^-1 p, block-local.
            let (rr, vv) = (&*r, &*v);
            team.chunks_mut_many(
                [&mut p[..], &mut work[..]],
                block_len,
                block_sums,
                |start, [pb, wb]| {
                    for (li, e) in pb.iter_mut().enumerate() {
                        *e = rr[start + li] + beta * (*e - omega_k * vv[start + li]);
                    }
                    wb.copy_from_slice(pb);
                    sw.backward_block(start, wb);
                    [0.0; 2]
                },
            );
            // v = A^ p; r_hat . v.
            let (pp, ww, rh) = (&*p, &*work, &*r_hat);
            team.chunks_mut_many([&mut v[..]], block_len, block_sums, |start, [vb]| {
                sw.product_block(start, pp, k_scale, ww, vb);
                [block_dot(&rh[start..start + vb.len()], vb), 0.0]
            });
            alpha = rho / total(block_sums, 0);
            // s = r - alpha v; s . s; work = M2^-1 s (spent if s is enough).
            let (rr, vv) = (&*r, &*v);
            team.chunks_mut_many(
                [&mut s[..], &mut work[..]],
                block_len,
                block_sums,
                |start, [sb, wb]| {
                    for (li, e) in sb.iter_mut().enumerate() {
                        *e = rr[start + li] - alpha * vv[start + li];
                    }
                    wb.copy_from_slice(sb);
                    sw.backward_block(start, wb);
                    [block_dot(sb, sb), 0.0]
                },
            );
            let s_norm = total(block_sums, 0).sqrt();
            // Half a step is enough when s is small: y += alpha p; else the
            // full step. Either way the true residual is checked when the
            // split system's residual is below the target.
            let half_step = s_norm <= target;
            let checkpoint = if half_step {
                for i in 0..n {
                    y[i] += alpha * p[i];
                }
                true
            } else {
                // t = A^ s; t . t and t . s.
                let (ss, ww) = (&*s, &*work);
                team.chunks_mut_many([&mut t[..]], block_len, block_sums, |start, [tb]| {
                    sw.product_block(start, ss, k_scale, ww, tb);
                    let sb = &ss[start..start + tb.len()];
                    [block_dot(tb, tb), block_dot(tb, sb)]
                });
                let tt = total(block_sums, 0);
                omega_k = if tt > 0.0 {
                    total(block_sums, 1) / tt
                } else {
                    0.0
                };
                // y += alpha p + omega s; r = s - omega t; r . r and r_hat . r.
                let (pp, ss, tv, rh) = (&*p, &*s, &*t, &*r_hat);
                team.chunks_mut_many(
                    [&mut y[..], &mut r[..]],
                    block_len,
                    block_sums,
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
                let r_norm = total(block_sums, 0).sqrt();
                rho_old = rho;
                rho = total(block_sums, 1);
                r_norm <= target || omega_k == 0.0
            };
            if checkpoint {
                let res_now = true_residual(team, a, &sw, b, b_norm, y, x, work, partial);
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
                restart(team, &sw, work, r, r_hat, p, v);
                (rho_old, alpha, omega_k) = (1.0, 1.0, 1.0);
                rho = dot(r_hat, r, partial);
            }
        }
        let res_now = true_residual(team, a, &sw, b, b_norm, y, x, work, partial);
        SolveReport {
            iterations: it,
            relative_residual: if res_now.is_finite() { res_now } else { res },
            converged: false,
        }
    }
}

/// Restart BiCGSTAB from the true residual (in `true_r`): r = M1^-1 true_r.
fn restart(
    team: &Team,
    sw: &Sweeps,
    true_r: &[f64],
    r: &mut [f64],
    r_hat: &mut [f64],
    p: &mut [f64],
    v: &mut [f64],
) {
    r.copy_from_slice(true_r);
    sw.forward(team, r);
    r_hat.copy_from_slice(r);
    p.iter_mut().for_each(|e| *e = 0.0);
    v.iter_mut().for_each(|e| *e = 0.0);
}

/// r = b - A x on the team, in fixed chunks of rows; returns ||r||^2 summed
/// chunk by chunk in order (the same whatever the thread count).
fn residual(
    team: &Team,
    a: &CsMat<f64>,
    b: &[f64],
    x: &[f64],
    r: &mut [f64],
    partial: &mut Vec<f64>,
) -> f64 {
    assert!(x.len() == a.cols() && r.len() == a.rows() && b.len() == a.rows());
    let indptr = a.indptr();
    let indptr = indptr.raw_storage();
    let (indices, data) = (a.indices(), a.data());
    partial.clear();
    partial.resize(r.len().div_ceil(CHUNK), 0.0);
    team.chunks_mut_many([r], CHUNK, partial, |start, [rc]| {
        let mut sum = 0.0;
        for (li, ri) in rc.iter_mut().enumerate() {
            let i = start + li;
            let mut acc = b[i];
            for k in indptr[i]..indptr[i + 1] {
                acc -= data[k] * x[indices[k]];
            }
            *ri = acc;
            sum += acc * acc;
        }
        sum
    });
    partial.iter().sum()
}

/// x = D^-1/2 M2^-1 y and ||b - A x|| / ||b||; `work` is left holding the
/// scaled system's residual D^-1/2 (b - A x).
#[allow(clippy::too_many_arguments)]
fn true_residual(
    team: &Team,
    a: &CsMat<f64>,
    sw: &Sweeps,
    b: &[f64],
    b_norm: f64,
    y: &[f64],
    x: &mut [f64],
    work: &mut [f64],
    partial: &mut Vec<f64>,
) -> f64 {
    x.copy_from_slice(y);
    sw.backward(team, x);
    for (xi, u) in x.iter_mut().zip(sw.unscale) {
        *xi *= u;
    }
    let res = residual(team, a, b, x, work, partial).sqrt() / b_norm;
    for (w, u) in work.iter_mut().zip(sw.unscale) {
        *w *= u;
    }
    res
}

fn precondition(inv_diag: &[f64], v: &[f64], out: &mut [f64]) {
    update(out, |i, _| inv_diag[i] * v[i]);
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprs::TriMat;

    /// 2D Poisson problem -lap u = f on the unit square, 5-point stencil,
    /// u = 0 on the boundary, with an unsymmetric perturbation (a convection
    /// term) like the PPE's dummy couplings. The exact discrete solution is
    /// chosen first and b = A x_exact.
    fn system(n: usize, convection: f64) -> (CsMat<f64>, Vec<f64>) {
        let idx = |i: usize, j: usize| j * n + i;
        let hh = 1.0 / (n + 1) as f64;
        let mut t = TriMat::new((n * n, n * n));
        for j in 0..n {
            for i in 0..n {
                let k = idx(i, j);
                t.add_triplet(k, k, 4.0 / (hh * hh));
                let c = convection / (2.0 * hh);
                if i > 0 {
                    t.add_triplet(k, idx(i - 1, j), -1.0 / (hh * hh) - c);
                }
                if i + 1 < n {
                    t.add_triplet(k, idx(i + 1, j), -1.0 / (hh * hh) + c);
                }
                if j > 0 {
                    t.add_triplet(k, idx(i, j - 1), -1.0 / (hh * hh));
                }
                if j + 1 < n {
                    t.add_triplet(k, idx(i, j + 1), -1.0 / (hh * hh));
                }
            }
        }
        let exact: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                let (x, y) = ((i + 1) as f64 * hh, (j + 1) as f64 * hh);
                (3.0 * x).sin() * y * (1.0 - y) + 0.5
            })
            .collect();
        (t.to_csr(), exact)
    }

    #[test]
    fn recovers_a_known_solution_of_an_unsymmetric_poisson_problem() {
        for convection in [0.0, 5.0] {
            let (a, exact) = system(40, convection);
            let mut b = vec![0.0; exact.len()];
            mat_vec(&a, &exact, &mut b);
            let mut x = vec![0.0; exact.len()];
            let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-10, 2000);
            assert!(rep.converged, "{rep:?}");
            assert!(rep.relative_residual <= 1e-10);
            let err = x
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-7, "max error {err} (convection {convection})");
        }
    }

    #[test]
    fn warm_start_from_the_solution_takes_no_iteration_and_limits_are_reported() {
        let (a, exact) = system(20, 1.0);
        let mut b = vec![0.0; exact.len()];
        mat_vec(&a, &exact, &mut b);
        let mut x = exact.clone();
        let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-8, 100);
        assert_eq!(rep.iterations, 0);
        assert!(rep.converged);
        let mut x = vec![0.0; exact.len()];
        let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-14, 3);
        assert!(!rep.converged, "3 iterations cannot reach 1e-14");
        assert_eq!(rep.iterations, 3);
    }

    #[test]
    fn ssor_recovers_a_known_solution_with_one_and_with_several_blocks() {
        // 30 x 30 = 900 unknowns: one block; 64 x 64 = 4096: two blocks.
        for (n, blocks) in [(30usize, 1usize), (64, 2)] {
            assert_eq!((n * n).div_ceil(ssor_block_len(n * n)), blocks);
            for convection in [0.0, 5.0] {
                let (a, exact) = system(n, convection);
                let mut b = vec![0.0; exact.len()];
                mat_vec(&a, &exact, &mut b);
                for omega in [1.0, 1.4] {
                    let mut x = vec![0.0; exact.len()];
                    let rep = SsorBiCgStab::default().solve(
                        &Team::new(2),
                        &a,
                        &b,
                        &mut x,
                        1e-10,
                        2000,
                        omega,
                    );
                    assert!(rep.converged, "{rep:?}");
                    // The reported residual is the true one.
                    let mut ax = vec![0.0; b.len()];
                    mat_vec(&a, &x, &mut ax);
                    let r = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
                    let bn = b.iter().map(|v| v * v).sum::<f64>();
                    assert!((r / bn).sqrt() <= 1e-10);
                    assert!((rep.relative_residual - (r / bn).sqrt()).abs() < 1e-12);
                    let err = x
                        .iter()
                        .zip(&exact)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    assert!(err < 1e-7, "max error {err} (n {n}, omega {omega})");
                }
            }
        }
    }

    #[test]
    fn ssor_needs_fewer_iterations_than_jacobi_and_is_thread_count_independent() {
        let (a, exact) = system(64, 1.0);
        let mut b = vec![0.0; exact.len()];
        mat_vec(&a, &exact, &mut b);
        let mut xj = vec![0.0; b.len()];
        let jacobi = BiCgStab::default().solve(&a, &b, &mut xj, 1e-8, 5000);
        let mut runs = Vec::new();
        for threads in [1, 2, 3] {
            let mut x = vec![0.0; b.len()];
            let rep =
                SsorBiCgStab::default().solve(&Team::new(threads), &a, &b, &mut x, 1e-8, 5000, 1.4);
            runs.push((rep.iterations, x));
        }
        assert!(
            2 * runs[0].0 < jacobi.iterations,
            "SSOR {} vs Jacobi {} iterations",
            runs[0].0,
            jacobi.iterations
        );
        for r in &runs[1..] {
            assert_eq!(r.0, runs[0].0);
            assert!(r
                .1
                .iter()
                .zip(&runs[0].1)
                .all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }

    #[test]
    fn dot_is_identical_across_thread_counts() {
        let a: Vec<f64> = (0..10_000).map(|i| (i as f64 * 0.37).sin()).collect();
        let b: Vec<f64> = (0..10_000).map(|i| (i as f64 * 0.11).cos()).collect();
        let one = rayon::ThreadPoolBuilder::new()
            .num_threads(1)
            .build()
            .unwrap();
        let two = rayon::ThreadPoolBuilder::new()
            .num_threads(2)
            .build()
            .unwrap();
        let d1 = one.install(|| dot(&a, &b, &mut Vec::new()));
        let d2 = two.install(|| dot(&a, &b, &mut Vec::new()));
        assert_eq!(d1.to_bits(), d2.to_bits());
    }
}
