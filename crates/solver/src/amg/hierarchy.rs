//! The hierarchy's set-up: the levels by double pairwise aggregation
//! (`setup`), or from the aggregates of the last set-up (`reuse`).

use super::aggregation::{aggregate_of, index_members, pairwise};
use super::csr::Csr;
use super::{AmgBiCgStab, Level, UNSET};
use sprs::CsMat;

/// Systems of at most this many rows are solved directly.
const COARSEST: usize = 48;
/// A level that shrinks by less than this factor ends the hierarchy.
const MIN_COARSENING: f64 = 1.5;

impl AmgBiCgStab {
    /// Rebuild the hierarchy for `a` (the values and the pattern may both
    /// have changed since the last call; the buffers are reused).
    pub fn setup(&mut self, a: &CsMat<f64>) {
        assert!(a.rows() < UNSET as usize, "AMG indexes rows with u32");
        let n = a.rows();
        self.copy_fine(a);
        let mut depth = 1;
        let mut rows = n;
        while rows > COARSEST {
            // Two pairwise passes: the first on this level's matrix, the
            // second on the pairs' matrix; the level's aggregates compose them.
            let mut half = Csr::default();
            let mut agg1 = std::mem::take(&mut self.pair);
            let pairs = pairwise(&self.levels[depth - 1].a, &mut agg1);
            self.galerkin(depth - 1, &agg1, pairs, &mut half);
            let mut agg2 = Vec::new();
            let quads = pairwise(&half, &mut agg2);
            if self.levels.len() <= depth {
                self.levels.push(Level::default());
            }
            let mut coarse = std::mem::take(&mut self.levels[depth].a);
            self.galerkin_of(&half, &agg2, quads, &mut coarse);
            coarse.prepare();
            self.levels[depth].a = coarse;
            let level = &mut self.levels[depth - 1];
            level.agg.clear();
            level.agg.extend(agg1.iter().map(|&p| agg2[p as usize]));
            self.pair = agg1;
            depth += 1;
            let stalled = (rows as f64) < MIN_COARSENING * quads as f64;
            rows = quads;
            if stalled {
                break;
            }
        }
        self.levels.truncate(depth);
        self.levels[depth - 1].agg.clear();
        for l in 0..depth - 1 {
            self.index_level(l);
        }
        for level in &mut self.levels {
            let m = level.a.rows();
            for v in [&mut level.b, &mut level.x, &mut level.r] {
                v.clear();
                v.resize(m, 0.0);
            }
        }
        self.factor_coarsest();
    }

    /// Name the rows of the last `setup`: row i is `keys[i]` (any u32 below
    /// `UNSET`, each at most once), so that a later `reuse` can find each
    /// key's aggregate whatever the row order then.
    pub fn remember_keys(&mut self, keys: &[u32]) {
        let agg = &self.levels[0].agg;
        assert_eq!(keys.len(), self.rows());
        self.agg_of_key.clear();
        let top = keys.iter().max().map_or(0, |&k| k as usize + 1);
        self.agg_of_key.resize(top, UNSET);
        if agg.is_empty() {
            return; // one level: nothing to keep
        }
        for (&k, &g) in keys.iter().zip(agg) {
            self.agg_of_key[k as usize] = g;
        }
    }

    /// The hierarchy for `a`, whose row i is `keys[i]`, from the last full
    /// `setup`: each row takes its key's aggregate then, and a row whose key
    /// was not a row then the aggregate of its strongest coupling to a row
    /// that was (none if it has no such coupling: smoothing only).
    /// `recompute`: the coarse matrices are recomputed as the Galerkin
    /// products of `a` with those aggregates (an aggregate left with no row
    /// becomes an identity row); otherwise the coarse levels are kept as
    /// they were and only the fine matrix is replaced.
    pub fn reuse(&mut self, a: &CsMat<f64>, keys: &[u32], recompute: bool) {
        assert_eq!(a.rows(), keys.len());
        self.copy_fine(a);
        let last = self.levels.len() - 1;
        let n = a.rows();
        {
            let level = &mut self.levels[0];
            for v in [&mut level.b, &mut level.x, &mut level.r] {
                v.clear();
                v.resize(n, 0.0);
            }
            if last == 0 {
                // One level: the direct solve of this matrix.
                self.factor_coarsest();
                return;
            }
            level.agg.clear();
            let known = &self.agg_of_key;
            level
                .agg
                .extend(keys.iter().map(|&k| aggregate_of(k, known)));
            // A row new to the hierarchy joins the aggregate of its strongest
            // negative coupling among the rows that kept theirs (the smallest
            // column on a tie); one with none gets no coarse correction.
            let fine = &level.a;
            for i in 0..n {
                if level.agg[i] != UNSET {
                    continue;
                }
                let mut best: Option<(f64, usize)> = None;
                for k in fine.indptr[i]..fine.indptr[i + 1] {
                    let j = fine.col[k] as usize;
                    let w = -fine.val[k];
                    if j == i || w <= 0.0 || aggregate_of(keys[j], known) == UNSET {
                        continue;
                    }
                    if best.is_none_or(|(bw, bj)| w > bw || (w == bw && j < bj)) {
                        best = Some((w, j));
                    }
                }
                if let Some((_, j)) = best {
                    level.agg[i] = level.agg[j];
                }
            }
        }
        // Only the fine rows' aggregates changed; the coarser levels keep
        // theirs, and their members with them.
        self.index_level(0);
        if recompute {
            for l in 0..last {
                let nc = self.levels[l + 1].a.rows();
                let agg = std::mem::take(&mut self.levels[l].agg);
                let mut coarse = std::mem::take(&mut self.levels[l + 1].a);
                self.galerkin(l, &agg, nc, &mut coarse);
                coarse.prepare();
                self.levels[l].agg = agg;
                self.levels[l + 1].a = coarse;
            }
            self.factor_coarsest();
        }
    }

    /// Level l's aggregate members, from its `agg` (`index_members`); l is
    /// not the coarsest level.
    pub(super) fn index_level(&mut self, l: usize) {
        let nc = self.levels[l + 1].a.rows();
        let Level {
            agg,
            members,
            member_start,
            ..
        } = &mut self.levels[l];
        index_members(agg, nc, member_start, members);
    }

    /// Rows among `keys` that were no row at the last full `setup` (`reuse`
    /// gives them a neighbour's aggregate, or none).
    pub fn new_keys(&self, keys: &[u32]) -> usize {
        if self.levels.len() < 2 {
            return 0;
        }
        keys.iter()
            .filter(|&&k| aggregate_of(k, &self.agg_of_key) == UNSET)
            .count()
    }

    /// Level 0's matrix := a, prepared for smoothing.
    pub(super) fn copy_fine(&mut self, a: &CsMat<f64>) {
        assert!(a.is_csr() && a.rows() == a.cols());
        if self.levels.is_empty() {
            self.levels.push(Level::default());
        }
        let fine = &mut self.levels[0].a;
        fine.indptr.clear();
        fine.indptr.extend_from_slice(a.indptr().raw_storage());
        fine.col.clear();
        fine.col.extend(a.indices().iter().map(|&c| c as u32));
        fine.val.clear();
        fine.val.extend_from_slice(a.data());
        fine.prepare();
    }
}
