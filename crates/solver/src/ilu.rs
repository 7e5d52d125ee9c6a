//! Block ILU(0) preconditioned BiCGSTAB (`numerics.ppe_preconditioner =
//! "ilu0"`): the incomplete LU factorisation with no fill (Saad, Iterative
//! Methods for Sparse Linear Systems, 2nd ed., Algorithm 10.4) of each
//! diagonal block of rows, the couplings between blocks dropped (block
//! Jacobi), so that the two triangular solves run one block per task. The
//! blocks are those of the SSOR sweeps (`linear_solver::ssor_block_len`): a
//! function of n only, so results do not depend on the thread count.

use crate::linear_solver::{ssor_block_len, BiCgStab, SolveReport};
use rayon::prelude::*;
use sprs::CsMat;

/// The factor and the Krylov work vectors, kept between solves.
#[derive(Default)]
pub struct IluBiCgStab {
    krylov: BiCgStab,
    factor: BlockIlu0,
}

/// L (unit lower) and U of each diagonal block, on A's in-block pattern.
#[derive(Default)]
pub struct BlockIlu0 {
    block_len: usize,
    /// Row i's in-block entries are start[i] .. start[i + 1]; the diagonal
    /// is at diag[i], L left of it, U right of it.
    start: Vec<usize>,
    diag: Vec<usize>,
    /// Column relative to the row's block start.
    cols: Vec<u32>,
    vals: Vec<f64>,
    /// 1 / u_ii.
    inv_pivot: Vec<f64>,
    /// Per block: where row i's entry of each local column is (set-up).
    marks: Vec<Vec<usize>>,
}

const UNMARKED: usize = usize::MAX;

impl BlockIlu0 {
    /// Factor A's diagonal blocks (rows must be sorted, as sprs keeps them).
    pub fn setup(&mut self, a: &CsMat<f64>) {
        assert!(a.is_csr() && a.rows() == a.cols());
        let n = a.rows();
        assert!(n < u32::MAX as usize, "ILU indexes columns with u32");
        let block_len = ssor_block_len(n);
        self.block_len = block_len;
        let indptr = a.indptr();
        let indptr = indptr.raw_storage();
        let (indices, data) = (a.indices(), a.data());
        self.start.clear();
        self.diag.clear();
        self.cols.clear();
        self.vals.clear();
        self.start.push(0);
        for i in 0..n {
            let block_start = i / block_len * block_len;
            let block_end = (block_start + block_len).min(n);
            let mut diag = UNMARKED;
            for k in indptr[i]..indptr[i + 1] {
                let c = indices[k];
                if c >= block_start && c < block_end {
                    if c == i {
                        diag = self.cols.len();
                    }
                    self.cols.push((c - block_start) as u32);
                    self.vals.push(data[k]);
                }
            }
            if diag == UNMARKED {
                // A zero diagonal: an explicit entry to pivot on (ILU(0)
                // then gives a unit pivot there).
                let local = (i - block_start) as u32;
                let row = self.start[i];
                let at = row + self.cols[row..].partition_point(|&c| c < local);
                self.cols.insert(at, local);
                self.vals.insert(at, 0.0);
                diag = at;
            }
            self.diag.push(diag);
            self.start.push(self.cols.len());
        }
        self.inv_pivot.clear();
        self.inv_pivot.resize(n, 0.0);
        let blocks = n.div_ceil(block_len.max(1));
        self.marks.resize_with(blocks, Vec::new);
        // Each block factors its own rows: split vals and inv_pivot at the
        // block boundaries.
        let (start, diag, cols) = (&self.start, &self.diag, &self.cols);
        let mut val_parts = Vec::with_capacity(blocks);
        let mut rest = &mut self.vals[..];
        for b in 0..blocks {
            let end_row = ((b + 1) * block_len).min(n);
            let len = start[end_row] - start[b * block_len];
            let (head, tail) = rest.split_at_mut(len);
            val_parts.push(head);
            rest = tail;
        }
        val_parts
            .into_par_iter()
            .zip(self.inv_pivot.par_chunks_mut(block_len.max(1)))
            .zip(self.marks.par_iter_mut())
            .enumerate()
            .for_each(|(b, ((vals, inv_pivot), marks))| {
                let row0 = b * block_len;
                let base = start[row0];
                marks.clear();
                marks.resize(inv_pivot.len(), UNMARKED);
                for (li, pivot) in inv_pivot.iter_mut().enumerate() {
                    let i = row0 + li;
                    let (s, e, d) = (start[i] - base, start[i + 1] - base, diag[i] - base);
                    for p in s..e {
                        marks[cols[base + p] as usize] = p;
                    }
                    // IKJ: row i minus l_ik times row k of U, k < i, on the
                    // pattern of row i only (no fill).
                    for p in s..d {
                        let k = row0 + cols[base + p] as usize;
                        let l = vals[p] / vals[diag[k] - base];
                        vals[p] = l;
                        for q in diag[k] + 1 - base..start[k + 1] - base {
                            let m = marks[cols[base + q] as usize];
                            if m != UNMARKED {
                                vals[m] -= l * vals[q];
                            }
                        }
                    }
                    let u = vals[d];
                    *pivot = if u != 0.0 && u.is_finite() {
                        1.0 / u
                    } else {
                        1.0
                    };
                    if u == 0.0 || !u.is_finite() {
                        vals[d] = 1.0;
                    }
                    for p in s..e {
                        marks[cols[base + p] as usize] = UNMARKED;
                    }
                }
            });
    }

    /// out = (L U)^-1 v, block by block.
    pub fn apply(&self, v: &[f64], out: &mut [f64]) {
        let bl = self.block_len.max(1);
        let solve_block = |b: usize, z: &mut [f64]| {
            let row0 = b * bl;
            // SAFETY: every local column is below the block's length (built
            // so in `setup`), start/diag index vals, rows are in range.
            unsafe {
                for li in 0..z.len() {
                    let i = row0 + li;
                    let mut acc = *v.get_unchecked(i);
                    for p in *self.start.get_unchecked(i)..*self.diag.get_unchecked(i) {
                        acc -= self.vals.get_unchecked(p)
                            * z.get_unchecked(*self.cols.get_unchecked(p) as usize);
                    }
                    *z.get_unchecked_mut(li) = acc;
                }
                for li in (0..z.len()).rev() {
                    let i = row0 + li;
                    let mut acc = *z.get_unchecked(li);
                    for p in self.diag.get_unchecked(i) + 1..*self.start.get_unchecked(i + 1) {
                        acc -= self.vals.get_unchecked(p)
                            * z.get_unchecked(*self.cols.get_unchecked(p) as usize);
                    }
                    *z.get_unchecked_mut(li) = acc * self.inv_pivot.get_unchecked(i);
                }
            }
        };
        if out.len() <= bl {
            solve_block(0, out);
        } else {
            out.par_chunks_mut(bl)
                .enumerate()
                .for_each(|(b, z)| solve_block(b, z));
        }
    }
}

impl IluBiCgStab {
    /// Factor A, then solve A x = b from the guess in `x` to
    /// ||b - A x|| <= tol ||b|| or `max_iter` iterations.
    pub fn solve(
        &mut self,
        a: &CsMat<f64>,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> SolveReport {
        self.factor.setup(a);
        self.krylov.prepare(b.len());
        let factor = &self.factor;
        self.krylov
            .iterate(a, b, x, tol, max_iter, |v, out| factor.apply(v, out))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear_solver::SsorBiCgStab;
    use crate::team::Team;
    use sprs::TriMat;

    /// 5-point Laplacian on an m x m grid with a convection term (not
    /// symmetric, like the PPE with its dummy couplings).
    fn system(m: usize, convection: f64) -> (CsMat<f64>, Vec<f64>, Vec<f64>) {
        let n = m * m;
        let mut t = TriMat::new((n, n));
        for i in 0..m {
            for j in 0..m {
                let r = i * m + j;
                t.add_triplet(r, r, 4.0);
                if i > 0 {
                    t.add_triplet(r, r - m, -1.0 - convection);
                }
                if i + 1 < m {
                    t.add_triplet(r, r + m, -1.0 + convection);
                }
                if j > 0 {
                    t.add_triplet(r, r - 1, -1.0);
                }
                if j + 1 < m {
                    t.add_triplet(r, r + 1, -1.0);
                }
            }
        }
        let a: CsMat<f64> = t.to_csr();
        let exact: Vec<f64> = (0..n)
            .map(|k| ((k * 37) % 101) as f64 / 101.0 - 0.4)
            .collect();
        let mut b = vec![0.0; n];
        crate::linear_solver::mat_vec(&a, &exact, &mut b);
        (a, b, exact)
    }

    /// On a tridiagonal matrix ILU(0) has no dropped fill: it is the exact
    /// LU, so one block solves the system in one iteration.
    #[test]
    fn is_exact_on_a_tridiagonal_matrix() {
        let n = 200;
        let mut t = TriMat::new((n, n));
        for i in 0..n {
            t.add_triplet(i, i, 2.5 + (i % 3) as f64);
            if i > 0 {
                t.add_triplet(i, i - 1, -1.0);
            }
            if i + 1 < n {
                t.add_triplet(i, i + 1, -1.3);
            }
        }
        let a: CsMat<f64> = t.to_csr();
        let v: Vec<f64> = (0..n).map(|k| (k as f64 * 0.37).sin()).collect();
        let mut f = BlockIlu0::default();
        f.setup(&a);
        let mut z = vec![0.0; n];
        f.apply(&v, &mut z);
        let mut back = vec![0.0; n];
        crate::linear_solver::mat_vec(&a, &z, &mut back);
        for (x, y) in back.iter().zip(&v) {
            assert!((x - y).abs() < 1e-12, "{x} vs {y}");
        }
    }

    /// Recovers a known solution with one block and with several, in fewer
    /// iterations than SSOR, and the same bits whatever the thread count.
    #[test]
    fn recovers_a_known_solution_in_fewer_iterations_than_ssor() {
        for m in [30, 80] {
            let (a, b, exact) = system(m, 0.2);
            let mut ilu = IluBiCgStab::default();
            let mut x = vec![0.0; b.len()];
            let rep = ilu.solve(&a, &b, &mut x, 1e-10, 1000);
            assert!(rep.converged, "{rep:?}");
            let err = x
                .iter()
                .zip(&exact)
                .map(|(u, v)| (u - v).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-7, "m {m}: error {err}");
            let mut ssor = SsorBiCgStab::default();
            let mut xs = vec![0.0; b.len()];
            let team = Team::new(2);
            let rs = ssor.solve(&team, &a, &b, &mut xs, 1e-10, 1000, 1.0);
            assert!(
                rep.iterations < rs.iterations,
                "ILU {} vs SSOR(1) {}",
                rep.iterations,
                rs.iterations
            );
            let one = rayon::ThreadPoolBuilder::new()
                .num_threads(1)
                .build()
                .unwrap();
            let mut x1 = vec![0.0; b.len()];
            one.install(|| IluBiCgStab::default().solve(&a, &b, &mut x1, 1e-10, 1000));
            assert_eq!(x, x1, "m {m}");
        }
    }
}
