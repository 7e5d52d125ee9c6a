//! The vector operations of the Krylov loops: element-wise updates, dot
//! products, products with A and residuals, in fixed chunks of rows (the
//! results do not depend on the thread count), and the per-block sums of
//! the fused operations.

use crate::team::Team;
use rayon::prelude::*;
use sprs::CsMat;

const CHUNK: usize = 2048;
/// Element-wise work per parallel task: below this, rayon's task overhead
/// outweighs the work (measured: PPE solves at 2,000-6,000 unknowns spent
/// more time in the scheduler than in arithmetic).
pub(super) const MIN_LEN: usize = 4096;

/// Below this length a vector update runs on the calling thread: rayon's
/// fork-join costs more than the arithmetic (PPE systems of experiment 1 at
/// dr = 0.006 have ~1,200 unknowns).
const SEQUENTIAL_BELOW: usize = 16_384;

/// out[i] = f(i, out[i]) for every i, in parallel for long vectors. Each
/// element is computed the same way either way: results do not depend on
/// the thread count.
#[inline]
pub(super) fn update<F: Fn(usize, f64) -> f64 + Sync>(out: &mut [f64], f: F) {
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

/// Sum of x_i y_i over one block, in index order.
#[inline]
pub(super) fn block_dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

/// Sum of per-block partial sums, in block order.
#[inline]
pub(super) fn total<const K: usize>(partial: &[[f64; K]], k: usize) -> f64 {
    partial.iter().map(|p| p[k]).sum()
}

/// r = b - A x on the team, in fixed chunks of rows; returns ||r||^2 summed
/// chunk by chunk in order (the same whatever the thread count).
pub(super) fn residual(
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

#[cfg(test)]
mod tests {
    use super::*;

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
