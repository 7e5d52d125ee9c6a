//! The hierarchy's matrices: CSR rows sorted by column, with the f32 copy
//! of the values and the per-row ranges the block smoother reads, and the
//! kernels over them (products, Gauss-Seidel sweeps, residuals).

/// Rows per smoothing block of an n-row level: the SSOR path's blocks (one
/// below 3,000 rows, else an even number of at least 1,500), a function of
/// n alone, so that results do not depend on the thread count.
fn smooth_block(n: usize) -> usize {
    crate::linear_solver::ssor_block_len(n)
}

/// A compressed sparse row matrix owned by the hierarchy, rows sorted by
/// column.
#[derive(Default, Clone)]
pub(super) struct Csr {
    pub(super) indptr: Vec<usize>,
    pub(super) col: Vec<u32>,
    pub(super) val: Vec<f64>,
    /// The values rounded to f32, which the cycle's sweeps and residuals
    /// read (8 bytes an entry to stream instead of 12); the cycle stays a
    /// fixed linear operator, and BiCGSTAB's products and the true
    /// residual use `val`.
    pub(super) val32: Vec<f32>,
    /// 1 / a_ii of the rounded values, or 0 where a_ii <= 0 (left
    /// unsmoothed).
    pub(super) inv_diag: Vec<f64>,
    /// Row i's entries with columns in its smoothing block are
    /// block_lo[i] .. block_hi[i] (sorted rows: one range).
    pub(super) block_lo: Vec<usize>,
    pub(super) block_hi: Vec<usize>,
    /// Position of row i's diagonal entry (or of its first column above i).
    pub(super) diag_pos: Vec<usize>,
    /// Rows per smoothing block (`smooth_block`).
    pub(super) block: usize,
}

impl Csr {
    pub(super) fn rows(&self) -> usize {
        self.indptr.len().saturating_sub(1)
    }

    /// The inverse diagonal and each row's in-block range.
    pub(super) fn prepare(&mut self) {
        let n = self.rows();
        self.inv_diag.clear();
        self.inv_diag.resize(n, 0.0);
        self.block_lo.clear();
        self.block_hi.clear();
        self.diag_pos.clear();
        self.block = smooth_block(n);
        self.val32.clear();
        self.val32.extend(self.val.iter().map(|&v| v as f32));
        for i in 0..n {
            let (s, e) = (self.indptr[i], self.indptr[i + 1]);
            let row = &self.col[s..e];
            debug_assert!(row.windows(2).all(|w| w[0] < w[1]), "sorted rows");
            match row.binary_search(&(i as u32)) {
                Ok(k) => {
                    if self.val32[s + k] > 0.0 {
                        self.inv_diag[i] = 1.0 / f64::from(self.val32[s + k]);
                    }
                    self.diag_pos.push(s + k);
                }
                Err(k) => self.diag_pos.push(s + k),
            }
            let first = (i / self.block * self.block) as u32;
            let last = first.saturating_add(self.block as u32);
            self.block_lo.push(s + row.partition_point(|&c| c < first));
            self.block_hi.push(s + row.partition_point(|&c| c < last));
        }
    }

    /// sum over k in s..e of vals[k] x[col[k] - offset], with two
    /// accumulators so that the additions do not wait on one another.
    ///
    /// # Safety
    /// s..e lies in the matrix's entries and every col[k] - offset indexes x.
    #[inline(always)]
    unsafe fn row_sum<V: Copy + Into<f64>>(
        &self,
        vals: &[V],
        s: usize,
        e: usize,
        x: &[f64],
        offset: usize,
    ) -> f64 {
        let (mut a0, mut a1) = (0.0, 0.0);
        let mut k = s;
        while k + 1 < e {
            a0 += (*vals.get_unchecked(k)).into()
                * *x.get_unchecked(*self.col.get_unchecked(k) as usize - offset);
            a1 += (*vals.get_unchecked(k + 1)).into()
                * *x.get_unchecked(*self.col.get_unchecked(k + 1) as usize - offset);
            k += 2;
        }
        if k < e {
            a0 += (*vals.get_unchecked(k)).into()
                * *x.get_unchecked(*self.col.get_unchecked(k) as usize - offset);
        }
        a0 + a1
    }

    /// y = A x over rows lo..lo + y.len(), with the f64 values.
    #[inline]
    pub(super) fn product_rows(&self, x: &[f64], y: &mut [f64], lo: usize) {
        self.product_rows_of(&self.val, x, y, lo)
    }

    /// y = A x over rows lo..lo + y.len(), with the values `vals` (`val`,
    /// or the cycle's `val32`).
    #[inline]
    pub(super) fn product_rows_of<V: Copy + Into<f64>>(
        &self,
        vals: &[V],
        x: &[f64],
        y: &mut [f64],
        lo: usize,
    ) {
        assert!(lo + y.len() <= self.rows() && x.len() >= self.rows());
        assert_eq!(vals.len(), self.col.len());
        for (li, yi) in y.iter_mut().enumerate() {
            let i = lo + li;
            // SAFETY: indptr is non-decreasing and bounded by nnz = vals.len()
            // (asserted), and every column is below rows() <= x.len().
            *yi = unsafe {
                self.row_sum(
                    vals,
                    *self.indptr.get_unchecked(i),
                    *self.indptr.get_unchecked(i + 1),
                    x,
                    0,
                )
            };
        }
    }

    /// One Gauss-Seidel sweep over the block of rows lo..lo + x_block.len(),
    /// forward or backward, as x_i += (b_i - sum_j a_ij x_j) / a_ii;
    /// columns outside the block read `x_outer` (the values at the start
    /// of the sweep: Jacobi between blocks).
    #[inline]
    pub(super) fn gauss_seidel_block(
        &self,
        b: &[f64],
        x_outer: &[f64],
        x_block: &mut [f64],
        lo: usize,
        forward: bool,
    ) {
        let m = x_block.len();
        assert!(lo + m <= self.rows() && b.len() == self.rows());
        assert!(m == self.rows() || x_outer.len() == self.rows());
        let mut sweep_row = |li: usize| {
            let i = lo + li;
            // SAFETY: as in `product_rows`; the columns in
            // block_lo[i] .. block_hi[i] lie in lo .. lo + m (`prepare`), and
            // the others exist only when there are several blocks, when
            // x_outer has every row (asserted).
            unsafe {
                let d = *self.inv_diag.get_unchecked(i);
                if d == 0.0 {
                    return;
                }
                let (s, e) = (
                    *self.indptr.get_unchecked(i),
                    *self.indptr.get_unchecked(i + 1),
                );
                let (bl, bh) = (
                    *self.block_lo.get_unchecked(i),
                    *self.block_hi.get_unchecked(i),
                );
                let v = &self.val32;
                let mut acc = *b.get_unchecked(i) - self.row_sum(v, bl, bh, x_block, lo);
                if s < bl || bh < e {
                    acc -= self.row_sum(v, s, bl, x_outer, 0) + self.row_sum(v, bh, e, x_outer, 0);
                }
                *x_block.get_unchecked_mut(li) += acc * d;
            }
        };
        if forward {
            (0..m).for_each(&mut sweep_row);
        } else {
            (0..m).rev().for_each(&mut sweep_row);
        }
    }

    /// The first forward sweep from x = 0 over a block: only the in-block
    /// columns below the diagonal are non-zero, so x_i = (b_i - sum_{j<i}
    /// a_ij x_j) / a_ii costs half a sweep.
    #[inline]
    pub(super) fn forward_from_zero_block(&self, b: &[f64], x_block: &mut [f64], lo: usize) {
        let m = x_block.len();
        assert!(lo + m <= self.rows() && b.len() == self.rows());
        for li in 0..m {
            let i = lo + li;
            // SAFETY: as in `gauss_seidel_block`; block_lo[i] .. diag_pos[i]
            // are in-block columns below i.
            unsafe {
                let d = *self.inv_diag.get_unchecked(i);
                let (bl, dp) = (
                    *self.block_lo.get_unchecked(i),
                    *self.diag_pos.get_unchecked(i),
                );
                let acc = *b.get_unchecked(i) - self.row_sum(&self.val32, bl, dp, x_block, lo);
                *x_block.get_unchecked_mut(li) = acc * d;
            }
        }
    }

    /// b - A x after `forward_from_zero_block` over every block: the
    /// in-block lower part is already balanced, so r_i = -(sum over the
    /// other columns of a_ij x_j), half a product. Rows the smoother skips
    /// (no positive diagonal) keep x_i = 0 and r_i = b_i.
    #[inline]
    pub(super) fn residual_after_first_sweep(
        &self,
        b: &[f64],
        x: &[f64],
        r: &mut [f64],
        lo: usize,
    ) {
        assert!(lo + r.len() <= self.rows() && x.len() == self.rows());
        for (li, ri) in r.iter_mut().enumerate() {
            let i = lo + li;
            // SAFETY: as in `product_rows`.
            unsafe {
                let (s, e) = (
                    *self.indptr.get_unchecked(i),
                    *self.indptr.get_unchecked(i + 1),
                );
                let (bl, dp) = (
                    *self.block_lo.get_unchecked(i),
                    *self.diag_pos.get_unchecked(i),
                );
                let v = &self.val32;
                *ri = if *self.inv_diag.get_unchecked(i) == 0.0 {
                    *b.get_unchecked(i) - self.row_sum(v, s, e, x, 0)
                } else {
                    -(self.row_sum(v, s, bl, x, 0) + self.row_sum(v, dp + 1, e, x, 0))
                };
            }
        }
    }
}
