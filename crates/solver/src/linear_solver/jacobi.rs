//! The Jacobi preconditioner M = diag(A) of `BiCgStab`.

use super::vector::{update, MIN_LEN};
use rayon::prelude::*;
use sprs::CsMat;

/// inv_diag[i] = 1 / a_ii (1 where a_ii = 0), rows in parallel.
pub(super) fn inverse_diagonal(a: &CsMat<f64>, inv_diag: &mut [f64]) {
    let indptr = a.indptr();
    let indptr = indptr.raw_storage();
    let (indices, data) = (a.indices(), a.data());
    inv_diag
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
}

/// out = M^-1 v.
pub(super) fn precondition(inv_diag: &[f64], v: &[f64], out: &mut [f64]) {
    update(out, |i, _| inv_diag[i] * v[i]);
}
