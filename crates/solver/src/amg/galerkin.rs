//! The Galerkin product A_c = P^T A P of piecewise-constant prolongation:
//! a sum of entries over aggregate pairs, O(nnz).

use super::aggregation::index_members;
use super::csr::Csr;
use super::{AmgBiCgStab, UNSET};

impl AmgBiCgStab {
    /// The Galerkin product of level `l`'s matrix with aggregates `agg`.
    pub(super) fn galerkin(&mut self, l: usize, agg: &[u32], nc: usize, out: &mut Csr) {
        let a = std::mem::take(&mut self.levels[l].a);
        self.galerkin_of(&a, agg, nc, out);
        self.levels[l].a = a;
    }

    /// out = P^T a P with P the piecewise-constant prolongation of `agg`:
    /// entry (I, J) sums a_ij over i in I, j in J. Rows of out list columns
    /// in first-met order (deterministic).
    pub(super) fn galerkin_of(&mut self, a: &Csr, agg: &[u32], nc: usize, out: &mut Csr) {
        index_members(agg, nc, &mut self.member_start, &mut self.members);
        self.marker.clear();
        self.marker.resize(nc, usize::MAX);
        self.position.clear();
        self.position.resize(nc, 0);
        out.indptr.clear();
        out.col.clear();
        out.val.clear();
        out.indptr.push(0);
        for g in 0..nc {
            for &i in &self.members[self.member_start[g]..self.member_start[g + 1]] {
                let i = i as usize;
                for k in a.indptr[i]..a.indptr[i + 1] {
                    let cg = agg[a.col[k] as usize];
                    if cg == UNSET {
                        continue;
                    }
                    let cg = cg as usize;
                    if self.marker[cg] != g {
                        self.marker[cg] = g;
                        self.position[cg] = out.col.len();
                        out.col.push(cg as u32);
                        out.val.push(a.val[k]);
                    } else {
                        out.val[self.position[cg]] += a.val[k];
                    }
                }
            }
            if self.member_start[g] == self.member_start[g + 1] {
                // An aggregate with no row (after `reuse`): a decoupled
                // identity row, so that the coarse matrix stays regular.
                out.col.push(g as u32);
                out.val.push(1.0);
            }
            // Sorted columns: the smoother's in-block range is one slice.
            let row = *out.indptr.last().unwrap()..out.col.len();
            self.sort_buf.clear();
            self.sort_buf
                .extend(row.clone().map(|k| (out.col[k], out.val[k])));
            self.sort_buf.sort_unstable_by_key(|e| e.0);
            for (k, (c, v)) in row.zip(&self.sort_buf) {
                out.col[k] = *c;
                out.val[k] = *v;
            }
            out.indptr.push(out.col.len());
        }
    }
}
