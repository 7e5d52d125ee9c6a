//! The SSOR sweeps of `SsorBiCgStab` over a matrix split at diagonal blocks
//! of rows, and its product with the split-preconditioned matrix by
//! Eisenstat's trick.

use crate::team::Team;

/// Row i's entries split at the SSOR blocks (see `Sweeps`).
#[derive(Clone, Copy, Default)]
pub(super) struct RowSplit {
    pub(super) lo: usize,
    pub(super) diag_pos: usize,
    pub(super) hi: usize,
}

/// The parts of a CSR matrix the sweeps read. Row i's entries are
/// indptr[i] .. lo[i] (columns of earlier blocks), lo[i] .. diag_pos[i]
/// (lower, in block), diag_pos[i] (diagonal), .. hi[i] (upper, in block),
/// hi[i] .. indptr[i + 1] (later blocks).
pub(super) struct Sweeps<'a> {
    pub(super) indptr: &'a [usize],
    /// Column of entry k: relative to the row's block start for
    /// lo[i] <= k < hi[i], else global.
    pub(super) local: &'a [u32],
    pub(super) data: &'a [f64],
    pub(super) split: &'a [RowSplit],
    /// D / omega of the unit-diagonal matrix: 1 / omega.
    pub(super) diag: f64,
    /// omega / D = omega: a product, not a division, on the sweeps'
    /// critical path.
    pub(super) inv_diag: f64,
    /// D^-1/2 of the unscaled matrix: the sweeps work on D^-1/2 A D^-1/2.
    pub(super) unscale: &'a [f64],
    pub(super) block_len: usize,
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
    pub(super) fn backward_block(&self, start: usize, t: &mut [f64]) {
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

    pub(super) fn backward(&self, team: &Team, t: &mut [f64]) {
        assert_eq!(t.len(), self.unscale.len());
        team.chunks_mut(t, self.block_len, |start, tb| {
            self.backward_block(start, tb)
        });
    }

    pub(super) fn forward(&self, team: &Team, y: &mut [f64]) {
        assert_eq!(y.len(), self.unscale.len());
        team.chunks_mut(y, self.block_len, |start, yb| self.forward_block(start, yb));
    }

    /// out = (D/omega + U) v.
    pub(super) fn upper_product(&self, v: &[f64], out: &mut [f64]) {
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
    pub(super) fn product_block(
        &self,
        start: usize,
        v: &[f64],
        k_scale: f64,
        t: &[f64],
        ob: &mut [f64],
    ) {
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
