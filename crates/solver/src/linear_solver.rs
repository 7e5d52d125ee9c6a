//! Jacobi-preconditioned BiCGSTAB (van der Vorst 1992) over an sprs CSR
//! matrix. The PPE matrix is not symmetric (dummy particles copy the pressure
//! of another row's unknown), so CG does not apply. Products and dot products
//! run in parallel with a fixed chunking, so that results are bit-identical
//! whatever the thread count.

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
        let n = b.len();
        for v in [
            &mut self.r,
            &mut self.r_hat,
            &mut self.p,
            &mut self.v,
            &mut self.s,
            &mut self.t,
            &mut self.p_hat,
            &mut self.s_hat,
            &mut self.inv_diag,
        ] {
            v.clear();
            v.resize(n, 0.0);
        }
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
            precondition(&self.inv_diag, &self.p, &mut self.p_hat);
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
            precondition(&self.inv_diag, &self.s, &mut self.s_hat);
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
