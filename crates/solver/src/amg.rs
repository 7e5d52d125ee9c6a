//! Aggregation algebraic multigrid (AMG) as the preconditioner of the PPE's
//! BiCGSTAB: the iteration count then depends little on the resolution,
//! where SSOR's doubles with each halving of dr.
//!
//! - Coarsening: double pairwise aggregation (Notay 2010, "An
//!   aggregation-based algebraic multigrid method", ETNA 37:123): each pass
//!   pairs a row with its strongest negative coupling (-a_ij >= beta
//!   max_k -a_ik, beta = 0.25), two passes make aggregates of about four
//!   rows. Piecewise-constant prolongation P (unsmoothed aggregation), so the
//!   Galerkin product A_c = P^T A P is a sum of entries over aggregate pairs,
//!   O(nnz), cheap enough to rebuild every step.
//! - Cycle: a V- or W-cycle (the W-cycle stands in for Notay's K-cycle,
//!   which unsmoothed aggregation needs to be scalable), Gauss-Seidel
//!   smoothing, forward before and backward after the coarse correction, so
//!   that the cycle is a fixed linear operator BiCGSTAB can be preconditioned
//!   with; the coarsest system (at most `COARSEST` rows) by dense LU, or,
//!   when it is singular, by its pseudo-inverse (`CoarseSolve`).
//! - Determinism: the set-up is sequential and the fine level's smoothing
//!   runs in blocks of rows whose size depends on n only (Gauss-Seidel
//!   inside a block, Jacobi between blocks), so results do not depend on the
//!   thread count.
//!
//! The PPE matrix is an M-matrix up to the dummy particles' couplings
//! (positive diagonal, non-positive off-diagonals, weakly diagonally
//! dominant, strictly near the free surface), for which aggregation keeps
//! every coarse diagonal positive; a row whose diagonal is not positive is
//! left unsmoothed rather than divided by.
//!
//! A periodic box's PPE is pure Neumann: A 1 = 0, so every Galerkin product
//! P^T A P is singular too (P 1_c = 1), the coarsest included. Its LU does
//! not break down, rounding leaves a last pivot of ~1e-16 of the matrix's
//! scale instead of 0, and the solve with it multiplies the coarse
//! right-hand side's component along the null space, rounding noise (and
//! the f32 smoother's inconsistency), by ~1e15: the cycle returned a huge
//! constant that swamped BiCGSTAB (2,000 iterations at residual 0.1 on the
//! Taylor-Green vortex). Such a level is solved in the least-squares sense
//! instead, x = A^+ b, which drops that component and gives x no null-space
//! part; a regular level keeps its LU, so nothing changes there.

use crate::linear_solver::SolveReport;
use crate::team::Team;
use nalgebra::DMatrix;
use sprs::CsMat;

/// Strength threshold of the pairwise aggregation (Notay 2010 uses 0.25).
const STRONG: f64 = 0.25;
/// Systems of at most this many rows are solved directly.
const COARSEST: usize = 48;
/// The coarsest level counts as singular when its LU has a pivot of at most
/// this times its largest |entry| (pure Neumann: ~1e-16; the regular
/// coarsest levels of the dam-break, tank and standing-wave scenes at the
/// spacings tried: above 1e-2), and its pseudo-inverse drops the singular
/// values of at most this times the largest.
const SINGULAR: f64 = 1e-10;
/// A level that shrinks by less than this factor ends the hierarchy.
const MIN_COARSENING: f64 = 1.5;
/// Rows per smoothing block of an n-row level: the SSOR path's blocks (one
/// below 3,000 rows, else an even number of at least 1,500), a function of
/// n alone, so that results do not depend on the thread count.
fn smooth_block(n: usize) -> usize {
    crate::linear_solver::ssor_block_len(n)
}

const UNSET: u32 = u32::MAX;

/// Rows per part of the restriction and prolongation: above one part they
/// run on the team (each row is computed alike either way).
const TRANSFER_PART: usize = 4096;

/// The rows of each of `nc` aggregates, ascending, by counting sort:
/// members[start[g] .. start[g + 1]] are the rows i with agg[i] = g (rows
/// without an aggregate, UNSET, are in none).
fn index_members(agg: &[u32], nc: usize, start: &mut Vec<usize>, members: &mut Vec<u32>) {
    start.clear();
    start.resize(nc + 1, 0);
    for &g in agg.iter().filter(|&&g| (g as usize) < nc) {
        start[g as usize + 1] += 1;
    }
    for g in 0..nc {
        start[g + 1] += start[g];
    }
    members.clear();
    members.resize(start[nc], 0);
    // start[g] serves as aggregate g's cursor, which leaves it at start[g +
    // 1]; the shift afterwards restores the starts.
    for (i, &g) in agg.iter().enumerate() {
        if (g as usize) < nc {
            members[start[g as usize]] = i as u32;
            start[g as usize] += 1;
        }
    }
    for g in (1..=nc).rev() {
        start[g] = start[g - 1];
    }
    start[0] = 0;
}

/// From this many unknowns `ppe_preconditioner = "auto"` takes AMG instead
/// of SSOR: where whole runs of experiment 1 on 2 threads cost the same
/// with either (reports/bench/scaling.md: SSOR faster at dr = 0.003 m, 4,700
/// unknowns, equal at 0.002 m, 11,000, AMG 1.45x faster at 0.0015 m).
pub const AUTO_AMG_UNKNOWNS: usize = 10_000;

/// `key`'s aggregate at the last full set-up (`UNSET`: it was no row then).
#[inline]
fn aggregate_of(key: u32, agg_of_key: &[u32]) -> u32 {
    agg_of_key.get(key as usize).copied().unwrap_or(UNSET)
}

/// A compressed sparse row matrix owned by the hierarchy, rows sorted by
/// column.
#[derive(Default, Clone)]
struct Csr {
    indptr: Vec<usize>,
    col: Vec<u32>,
    val: Vec<f64>,
    /// The values rounded to f32, which the cycle's sweeps and residuals
    /// read (8 bytes an entry to stream instead of 12); the cycle stays a
    /// fixed linear operator, and BiCGSTAB's products and the true
    /// residual use `val`.
    val32: Vec<f32>,
    /// 1 / a_ii of the rounded values, or 0 where a_ii <= 0 (left
    /// unsmoothed).
    inv_diag: Vec<f64>,
    /// Row i's entries with columns in its smoothing block are
    /// block_lo[i] .. block_hi[i] (sorted rows: one range).
    block_lo: Vec<usize>,
    block_hi: Vec<usize>,
    /// Position of row i's diagonal entry (or of its first column above i).
    diag_pos: Vec<usize>,
    /// Rows per smoothing block (`smooth_block`).
    block: usize,
}

impl Csr {
    fn rows(&self) -> usize {
        self.indptr.len().saturating_sub(1)
    }

    /// The inverse diagonal and each row's in-block range.
    fn prepare(&mut self) {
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
    fn product_rows(&self, x: &[f64], y: &mut [f64], lo: usize) {
        self.product_rows_of(&self.val, x, y, lo)
    }

    /// y = A x over rows lo..lo + y.len(), with the values `vals` (`val`,
    /// or the cycle's `val32`).
    #[inline]
    fn product_rows_of<V: Copy + Into<f64>>(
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
    fn gauss_seidel_block(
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
    fn forward_from_zero_block(&self, b: &[f64], x_block: &mut [f64], lo: usize) {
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
    fn residual_after_first_sweep(&self, b: &[f64], x: &[f64], r: &mut [f64], lo: usize) {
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

/// One level of the hierarchy: its matrix, the map of its rows to the next
/// level's, and the level's vectors.
#[derive(Default)]
struct Level {
    a: Csr,
    /// Row -> aggregate (the next level's row); empty on the coarsest level.
    agg: Vec<u32>,
    /// The rows of aggregate g, ascending: members[member_start[g] ..
    /// member_start[g + 1]] (`index_members`), so that the restriction runs
    /// over the coarse rows in parallel.
    members: Vec<u32>,
    member_start: Vec<usize>,
    b: Vec<f64>,
    x: Vec<f64>,
    r: Vec<f64>,
}

/// How the cycle solves the coarsest level.
#[derive(Default)]
enum CoarseSolve {
    /// Gauss-Seidel sweeps (no factorisation: the SVD failed).
    #[default]
    Smooth,
    /// Dense LU of a regular level.
    Lu(nalgebra::LU<f64, nalgebra::Dyn, nalgebra::Dyn>),
    /// The pseudo-inverse A^+ of a singular level (pure Neumann: A 1 = 0):
    /// x = A^+ b is the minimum-norm least-squares solution, with no
    /// component along the null space whatever b's rounding.
    PseudoInverse(DMatrix<f64>),
}

/// The cycle applied as the preconditioner.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Cycle {
    V,
    #[default]
    W,
}

/// What the hierarchy looks like, for reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct HierarchyInfo {
    pub rows: Vec<usize>,
    pub nnz: Vec<usize>,
    /// Sum over levels of nnz / fine nnz (the operator complexity).
    pub operator_complexity: f64,
    /// Bytes held by the hierarchy's matrices and vectors.
    pub bytes: usize,
}

/// The AMG hierarchy and the BiCGSTAB work vectors; kept between steps so
/// that the step loop does not allocate once the sizes have settled.
#[derive(Default)]
pub struct AmgBiCgStab {
    levels: Vec<Level>,
    coarse: CoarseSolve,
    pair: Vec<u32>,
    members: Vec<u32>,
    member_start: Vec<usize>,
    marker: Vec<usize>,
    position: Vec<usize>,
    sort_buf: Vec<(u32, f64)>,
    /// Each key's (the caller's name of a row, e.g. a particle id) aggregate
    /// at the last full `setup` (`UNSET`: not a row then).
    agg_of_key: Vec<u32>,
    cycle: Cycle,
    /// Gauss-Seidel sweeps before and after the coarse correction.
    sweeps: usize,
    r: Vec<f64>,
    r_hat: Vec<f64>,
    p: Vec<f64>,
    v: Vec<f64>,
    s: Vec<f64>,
    t: Vec<f64>,
    p_hat: Vec<f64>,
    s_hat: Vec<f64>,
    /// The block smoother's snapshot of x.
    scratch: Vec<f64>,
    /// Per-block partial sums of BiCGSTAB's dot products.
    sums: Vec<[f64; 2]>,
}

/// Pairwise aggregation of `a` into `agg` (row -> pair index); returns the
/// number of pairs (singletons included). Rows are visited in order and each
/// pairs with its unpaired strongest negative coupling (the smallest column
/// on a tie), so the result is a function of the matrix alone.
fn pairwise(a: &Csr, agg: &mut Vec<u32>) -> usize {
    let n = a.rows();
    agg.clear();
    agg.resize(n, UNSET);
    let mut pairs = 0u32;
    for i in 0..n {
        if agg[i] != UNSET {
            continue;
        }
        let row = a.indptr[i]..a.indptr[i + 1];
        let strongest = row
            .clone()
            .filter(|&k| a.col[k] as usize != i)
            .map(|k| -a.val[k])
            .fold(0.0, f64::max);
        let mut best: Option<(f64, usize)> = None;
        if strongest > 0.0 {
            for k in row {
                let j = a.col[k] as usize;
                let w = -a.val[k];
                if j == i || agg[j] != UNSET || w < STRONG * strongest {
                    continue;
                }
                if best.is_none_or(|(bw, bj)| w > bw || (w == bw && j < bj)) {
                    best = Some((w, j));
                }
            }
        }
        agg[i] = pairs;
        if let Some((_, j)) = best {
            agg[j] = pairs;
        }
        pairs += 1;
    }
    pairs as usize
}

impl AmgBiCgStab {
    /// A solver applying `cycle` with `sweeps` Gauss-Seidel sweeps before
    /// and after each coarse correction.
    pub fn new(cycle: Cycle, sweeps: usize) -> Self {
        AmgBiCgStab {
            cycle,
            sweeps: sweeps.max(1),
            ..Default::default()
        }
    }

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

    /// Rows of the fine level of the current hierarchy (0 before any set-up).
    pub fn rows(&self) -> usize {
        self.levels.first().map_or(0, |l| l.a.rows())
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
    fn index_level(&mut self, l: usize) {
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
    fn copy_fine(&mut self, a: &CsMat<f64>) {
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

    /// The coarsest level's matrix, dense.
    fn coarsest_dense(&self) -> DMatrix<f64> {
        let last = &self.levels[self.levels.len() - 1].a;
        let m = last.rows();
        let mut dense = DMatrix::<f64>::zeros(m, m);
        for i in 0..m {
            for k in last.indptr[i]..last.indptr[i + 1] {
                dense[(i, last.col[k] as usize)] += last.val[k];
            }
        }
        dense
    }

    /// Dense LU of the coarsest level, or its pseudo-inverse if the LU
    /// shows it singular (a pivot of at most `SINGULAR` times the largest
    /// |entry|).
    fn factor_coarsest(&mut self) {
        let dense = self.coarsest_dense();
        let m = dense.nrows();
        let scale = dense.amax();
        let lu = dense.lu();
        let regular = lu.is_invertible() && (m == 0 || lu.u().diagonal().amin() > SINGULAR * scale);
        self.coarse = if regular {
            CoarseSolve::Lu(lu)
        } else {
            let svd = nalgebra::SVD::try_new(self.coarsest_dense(), true, true, f64::EPSILON, 0);
            svd.and_then(|svd| {
                let eps = SINGULAR * svd.singular_values.max();
                svd.pseudo_inverse(eps).ok()
            })
            .map_or(CoarseSolve::Smooth, CoarseSolve::PseudoInverse)
        };
    }

    /// The Galerkin product of level `l`'s matrix with aggregates `agg`.
    fn galerkin(&mut self, l: usize, agg: &[u32], nc: usize, out: &mut Csr) {
        let a = std::mem::take(&mut self.levels[l].a);
        self.galerkin_of(&a, agg, nc, out);
        self.levels[l].a = a;
    }

    /// out = P^T a P with P the piecewise-constant prolongation of `agg`:
    /// entry (I, J) sums a_ij over i in I, j in J. Rows of out list columns
    /// in first-met order (deterministic).
    fn galerkin_of(&mut self, a: &Csr, agg: &[u32], nc: usize, out: &mut Csr) {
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

    /// Levels, sizes and memory of the current hierarchy.
    pub fn info(&self) -> HierarchyInfo {
        let rows: Vec<usize> = self.levels.iter().map(|l| l.a.rows()).collect();
        let nnz: Vec<usize> = self.levels.iter().map(|l| l.a.col.len()).collect();
        let fine = nnz.first().copied().unwrap_or(1).max(1) as f64;
        let bytes = self
            .levels
            .iter()
            .map(|l| {
                l.a.indptr.len() * 8
                    + l.a.col.len() * 4
                    + l.a.val.len() * 8
                    + l.a.val32.len() * 4
                    + l.a.inv_diag.len() * 24
                    + l.agg.len() * 4
                    + 3 * l.b.len() * 8
            })
            .sum::<usize>()
            + rows.last().map_or(0, |m| m * m * 8);
        HierarchyInfo {
            operator_complexity: nnz.iter().sum::<usize>() as f64 / fine,
            rows,
            nnz,
            bytes,
        }
    }

    /// Smooth level `l`'s x towards A x = b: Gauss-Seidel in blocks of
    /// `smooth_block` rows, on the team.
    fn smooth(team: &Team, level: &mut Level, forward: bool, scratch: &mut [f64]) {
        let n = level.a.rows();
        let block = level.a.block;
        if n <= block {
            let (a, b) = (&level.a, &level.b);
            // One block: x_outer is never read.
            a.gauss_seidel_block(b, &[], &mut level.x, 0, forward);
            return;
        }
        scratch[..n].copy_from_slice(&level.x);
        let (a, b, outer) = (&level.a, &level.b, &scratch[..n]);
        team.chunks_mut(&mut level.x, block, |lo, xb| {
            a.gauss_seidel_block(b, outer, xb, lo, forward)
        });
    }

    /// x = cycle(b) on level `l` and below, from x = 0.
    fn cycle_at(&mut self, team: &Team, l: usize, scratch: &mut [f64]) {
        let last = self.levels.len() - 1;
        if l == last {
            let level = &mut self.levels[l];
            let m = level.x.len();
            match &self.coarse {
                CoarseSolve::Lu(lu) => {
                    // In place (no allocation; `LU::solve` is this on a copy).
                    level.x.copy_from_slice(&level.b);
                    let mut x = nalgebra::DVectorViewMut::from_slice(&mut level.x, m);
                    assert!(lu.solve_mut(&mut x), "invertible");
                }
                CoarseSolve::PseudoInverse(pinv) => {
                    let b = nalgebra::DVectorView::from_slice(&level.b, m);
                    let mut x = nalgebra::DVectorViewMut::from_slice(&mut level.x, m);
                    // beta = 0: x is only written.
                    x.gemv(1.0, pinv, &b, 0.0);
                }
                CoarseSolve::Smooth => {
                    level.x.iter_mut().for_each(|v| *v = 0.0);
                    for _ in 0..10 {
                        Self::smooth(team, level, true, scratch);
                        Self::smooth(team, level, false, scratch);
                    }
                }
            }
            return;
        }
        let visits = match self.cycle {
            Cycle::V => 1,
            Cycle::W if l + 1 < last => 2,
            Cycle::W => 1,
        };
        let sweeps = self.sweeps.max(1);
        {
            let level = &mut self.levels[l];
            let (a, b) = (&level.a, &level.b);
            if level.x.len() > a.block {
                team.chunks_mut(&mut level.x, a.block, |lo, xb| {
                    a.forward_from_zero_block(b, xb, lo)
                });
            } else {
                a.forward_from_zero_block(b, &mut level.x, 0);
            }
            for _ in 1..sweeps {
                Self::smooth(team, level, true, scratch);
            }
        }
        for visit in 0..visits {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fine, coarse) = (&mut fine[l], &mut coarse[0]);
            let n = fine.a.rows();
            let (a, x, b) = (&fine.a, &fine.x, &fine.b);
            // r = b - A x: half a product right after the first sweep.
            let first = visit == 0 && sweeps == 1;
            let residual = |lo: usize, rb: &mut [f64]| {
                if first {
                    a.residual_after_first_sweep(b, x, rb, lo)
                } else {
                    a.product_rows_of(&a.val32, x, rb, lo);
                    for (li, r) in rb.iter_mut().enumerate() {
                        *r = b[lo + li] - *r;
                    }
                }
            };
            if n > a.block {
                team.chunks_mut(&mut fine.r, a.block, residual);
            } else {
                residual(0, &mut fine.r);
            }
            // Restriction, b_c = P^T r: each coarse row sums its rows in
            // ascending order, as a scatter over the fine rows would.
            let (r, members, start) = (&fine.r, &fine.members, &fine.member_start);
            let restrict = |lo: usize, bb: &mut [f64]| {
                for (lg, b) in bb.iter_mut().enumerate() {
                    let g = lo + lg;
                    let mut acc = 0.0;
                    for &i in &members[start[g]..start[g + 1]] {
                        acc += r[i as usize];
                    }
                    *b = acc;
                }
            };
            if coarse.b.len() > TRANSFER_PART {
                team.chunks_mut(&mut coarse.b, TRANSFER_PART, restrict);
            } else {
                restrict(0, &mut coarse.b);
            }
            self.cycle_at(team, l + 1, scratch);
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fine, coarse) = (&mut fine[l], &coarse[0]);
            // Prolongation, x += P x_c. UNSET (a row without an aggregate,
            // after `reuse`) sits past the end: the `get` leaves it out.
            let (agg, xc) = (&fine.agg, &coarse.x);
            let prolong = |lo: usize, xb: &mut [f64]| {
                for (li, x) in xb.iter_mut().enumerate() {
                    if let Some(c) = xc.get(agg[lo + li] as usize) {
                        *x += c;
                    }
                }
            };
            if n > TRANSFER_PART {
                team.chunks_mut(&mut fine.x, TRANSFER_PART, prolong);
            } else {
                prolong(0, &mut fine.x);
            }
        }
        let level = &mut self.levels[l];
        for _ in 0..sweeps {
            Self::smooth(team, level, false, scratch);
        }
    }

    /// out = M^-1 v, one cycle from zero. v and out are lent to the fine
    /// level as its b and x (the cycle reads b and overwrites all of x), so
    /// nothing is copied.
    fn precondition(
        &mut self,
        team: &Team,
        v: &mut Vec<f64>,
        out: &mut Vec<f64>,
        scratch: &mut [f64],
    ) {
        debug_assert!(v.len() == self.levels[0].b.len() && out.len() == v.len());
        std::mem::swap(&mut self.levels[0].b, v);
        std::mem::swap(&mut self.levels[0].x, out);
        self.cycle_at(team, 0, scratch);
        std::mem::swap(&mut self.levels[0].b, v);
        std::mem::swap(&mut self.levels[0].x, out);
    }

    /// Solve A x = b (A the matrix of the last `setup`) from the guess in x
    /// with right-preconditioned BiCGSTAB (van der Vorst 1992), stopping at
    /// ||b - A x|| <= tol ||b|| or after `max_iter` iterations.
    pub fn solve(
        &mut self,
        team: &Team,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
    ) -> SolveReport {
        let n = b.len();
        assert_eq!(n, self.levels[0].a.rows(), "solve follows setup");
        let mut r = std::mem::take(&mut self.r);
        let mut r_hat = std::mem::take(&mut self.r_hat);
        let mut p = std::mem::take(&mut self.p);
        let mut v = std::mem::take(&mut self.v);
        let mut s = std::mem::take(&mut self.s);
        let mut t = std::mem::take(&mut self.t);
        let mut p_hat = std::mem::take(&mut self.p_hat);
        let mut s_hat = std::mem::take(&mut self.s_hat);
        let mut scratch = std::mem::take(&mut self.scratch);
        for w in [
            &mut r,
            &mut r_hat,
            &mut p,
            &mut v,
            &mut s,
            &mut t,
            &mut p_hat,
            &mut s_hat,
            &mut scratch,
        ] {
            w.clear();
            w.resize(n, 0.0);
        }
        let report = self.iterate(
            team,
            b,
            x,
            tol,
            max_iter,
            [
                &mut r,
                &mut r_hat,
                &mut p,
                &mut v,
                &mut s,
                &mut t,
                &mut p_hat,
                &mut s_hat,
                &mut scratch,
            ],
        );
        (self.r, self.r_hat, self.p, self.v) = (r, r_hat, p, v);
        (self.s, self.t, self.p_hat, self.s_hat) = (s, t, p_hat, s_hat);
        self.scratch = scratch;
        report
    }

    /// BiCGSTAB's loop. Every vector operation runs in the team's jobs over
    /// the fine level's blocks of rows, each dot product as per-block sums
    /// added in block order: the results do not depend on the thread count.
    fn iterate(
        &mut self,
        team: &Team,
        b: &[f64],
        x: &mut [f64],
        tol: f64,
        max_iter: usize,
        work: [&mut Vec<f64>; 9],
    ) -> SolveReport {
        let [r, r_hat, p, v, s, t, p_hat, s_hat, scratch] = work;
        let n = b.len();
        let block = self.levels[0].a.block.max(1);
        let mut sums = std::mem::take(&mut self.sums);
        sums.clear();
        sums.resize(n.div_ceil(block), [0.0; 2]);
        let total = |sums: &[[f64; 2]], k: usize| sums.iter().map(|s| s[k]).sum::<f64>();
        // r = b - A x; r . r and b . b.
        {
            let fine = &self.levels[0].a;
            let xx = &*x;
            team.chunks_mut_many([&mut r[..]], block, &mut sums, |lo, [rb]| {
                fine.product_rows(xx, rb, lo);
                let bb = &b[lo..lo + rb.len()];
                for (e, bi) in rb.iter_mut().zip(bb) {
                    *e = bi - *e;
                }
                [block_dot(rb, rb), block_dot(bb, bb)]
            });
        }
        let b_norm = total(&sums, 1).sqrt();
        let report = 'solve: {
            if b_norm == 0.0 {
                x.iter_mut().for_each(|v| *v = 0.0);
                break 'solve SolveReport {
                    iterations: 0,
                    relative_residual: 0.0,
                    converged: true,
                };
            }
            let mut rho = total(&sums, 0); // r_hat . r with r_hat = r
            let mut res = rho.sqrt() / b_norm;
            if res <= tol {
                break 'solve SolveReport {
                    iterations: 0,
                    relative_residual: res,
                    converged: true,
                };
            }
            r_hat.copy_from_slice(r);
            let (mut rho_old, mut alpha, mut omega) = (1.0, 1.0, 1.0);
            for it in 1..=max_iter {
                if rho == 0.0 || !rho.is_finite() {
                    break 'solve SolveReport {
                        iterations: it - 1,
                        relative_residual: res,
                        converged: false,
                    };
                }
                let beta = (rho / rho_old) * (alpha / omega);
                {
                    let (rr, vv) = (&*r, &*v);
                    team.chunks_mut(p, block, |lo, pb| {
                        for (li, e) in pb.iter_mut().enumerate() {
                            *e = rr[lo + li] + beta * (*e - omega * vv[lo + li]);
                        }
                    });
                }
                self.precondition(team, p, p_hat, scratch);
                // v = A p_hat; r_hat . v.
                {
                    let (fine, ph, rh) = (&self.levels[0].a, &*p_hat, &*r_hat);
                    team.chunks_mut_many([&mut v[..]], block, &mut sums, |lo, [vb]| {
                        fine.product_rows(ph, vb, lo);
                        [block_dot(&rh[lo..lo + vb.len()], vb), 0.0]
                    });
                }
                alpha = rho / total(&sums, 0);
                // s = r - alpha v; s . s.
                {
                    let (rr, vv) = (&*r, &*v);
                    team.chunks_mut_many([&mut s[..]], block, &mut sums, |lo, [sb]| {
                        for (li, e) in sb.iter_mut().enumerate() {
                            *e = rr[lo + li] - alpha * vv[lo + li];
                        }
                        [block_dot(sb, sb), 0.0]
                    });
                }
                let s_norm = total(&sums, 0).sqrt() / b_norm;
                if s_norm <= tol {
                    let ph = &*p_hat;
                    team.chunks_mut(x, block, |lo, xb| {
                        for (li, e) in xb.iter_mut().enumerate() {
                            *e += alpha * ph[lo + li];
                        }
                    });
                    break 'solve SolveReport {
                        iterations: it,
                        relative_residual: s_norm,
                        converged: true,
                    };
                }
                self.precondition(team, s, s_hat, scratch);
                // t = A s_hat; t . t and t . s.
                {
                    let (fine, sh, ss) = (&self.levels[0].a, &*s_hat, &*s);
                    team.chunks_mut_many([&mut t[..]], block, &mut sums, |lo, [tb]| {
                        fine.product_rows(sh, tb, lo);
                        let sb = &ss[lo..lo + tb.len()];
                        [block_dot(tb, tb), block_dot(tb, sb)]
                    });
                }
                let tt = total(&sums, 0);
                omega = if tt > 0.0 { total(&sums, 1) / tt } else { 0.0 };
                // x += alpha p_hat + omega s_hat; r = s - omega t; r . r and
                // r_hat . r.
                {
                    let (ph, sh, ss, tv, rh) = (&*p_hat, &*s_hat, &*s, &*t, &*r_hat);
                    team.chunks_mut_many(
                        [&mut x[..], &mut r[..]],
                        block,
                        &mut sums,
                        |lo, [xb, rb]| {
                            for li in 0..xb.len() {
                                let i = lo + li;
                                xb[li] += alpha * ph[i] + omega * sh[i];
                                rb[li] = ss[i] - omega * tv[i];
                            }
                            [block_dot(rb, rb), block_dot(&rh[lo..lo + rb.len()], rb)]
                        },
                    );
                }
                res = total(&sums, 0).sqrt() / b_norm;
                if res <= tol || omega == 0.0 {
                    break 'solve SolveReport {
                        iterations: it,
                        relative_residual: res,
                        converged: res <= tol,
                    };
                }
                rho_old = rho;
                rho = total(&sums, 1);
            }
            SolveReport {
                iterations: max_iter,
                relative_residual: res,
                converged: false,
            }
        };
        self.sums = sums;
        report
    }
}

/// Sum of x_i y_i over one block, in index order.
#[inline]
fn block_dot(x: &[f64], y: &[f64]) -> f64 {
    x.iter().zip(y).map(|(a, b)| a * b).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use sprs::TriMat;

    /// The 5-point Laplacian on an m x m grid with Dirichlet walls, plus a
    /// small convection term that makes it unsymmetric.
    fn poisson(m: usize, convection: f64) -> CsMat<f64> {
        let n = m * m;
        let mut t = TriMat::new((n, n));
        for iy in 0..m {
            for ix in 0..m {
                let i = iy * m + ix;
                t.add_triplet(i, i, 4.0);
                if ix > 0 {
                    t.add_triplet(i, i - 1, -1.0 - convection);
                }
                if ix + 1 < m {
                    t.add_triplet(i, i + 1, -1.0 + convection);
                }
                if iy > 0 {
                    t.add_triplet(i, i - m, -1.0);
                }
                if iy + 1 < m {
                    t.add_triplet(i, i + m, -1.0);
                }
            }
        }
        t.to_csr()
    }

    fn solve(m: usize, cycle: Cycle, team: &Team) -> (SolveReport, Vec<f64>, Vec<f64>) {
        let a = poisson(m, 0.2);
        let n = a.rows();
        let exact: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 101.0).collect();
        let mut b = vec![0.0; n];
        crate::linear_solver::mat_vec(&a, &exact, &mut b);
        let mut amg = AmgBiCgStab::new(cycle, 1);
        amg.setup(&a);
        let mut x = vec![0.0; n];
        let report = amg.solve(team, &b, &mut x, 1e-10, 500);
        (report, x, exact)
    }

    /// The 5-point Laplacian on a periodic m x m grid: pure Neumann,
    /// symmetric, A 1 = 0 (singular).
    fn periodic_poisson(m: usize) -> CsMat<f64> {
        let n = m * m;
        let mut t = TriMat::new((n, n));
        for iy in 0..m {
            for ix in 0..m {
                let i = iy * m + ix;
                t.add_triplet(i, i, 4.0);
                t.add_triplet(i, iy * m + (ix + m - 1) % m, -1.0);
                t.add_triplet(i, iy * m + (ix + 1) % m, -1.0);
                t.add_triplet(i, (iy + m - 1) % m * m + ix, -1.0);
                t.add_triplet(i, (iy + 1) % m * m + ix, -1.0);
            }
        }
        t.to_csr()
    }

    /// An SPH-like Laplacian on a periodic m x m lattice (m >= 5), like the
    /// PPE of a periodic box: every node couples to the nodes within two
    /// spacings with a kernel-like weight of the distance, scaled by a
    /// symmetric factor that varies from row to row; the diagonal is the
    /// sum of the couplings. Symmetric, A 1 = 0 up to rounding, and entries
    /// that f32 does not hold exactly.
    fn periodic_sph_like(m: usize) -> CsMat<f64> {
        let n = m * m;
        let factor = |i: usize| 1.0 + 0.3 * ((i * 37) % 101) as f64 / 101.0;
        let mut t = TriMat::new((n, n));
        for iy in 0..m {
            for ix in 0..m {
                let i = iy * m + ix;
                let mut diag = 0.0;
                for dy in -2i64..=2 {
                    for dx in -2i64..=2 {
                        let r2 = (dx * dx + dy * dy) as f64;
                        if r2 == 0.0 || r2 > 4.0 {
                            continue;
                        }
                        let jx = (ix as i64 + dx).rem_euclid(m as i64) as usize;
                        let jy = (iy as i64 + dy).rem_euclid(m as i64) as usize;
                        let j = jy * m + jx;
                        let w = (1.0 - r2.sqrt() / 2.4).powi(3) / r2;
                        let c = w * (factor(i) + factor(j));
                        t.add_triplet(i, j, -c);
                        diag += c;
                    }
                }
                t.add_triplet(i, i, diag);
            }
        }
        t.to_csr()
    }

    fn minus_mean(x: &[f64]) -> Vec<f64> {
        let mean = x.iter().sum::<f64>() / x.len() as f64;
        x.iter().map(|v| v - mean).collect()
    }

    #[test]
    fn solves_singular_periodic_systems_as_ssor_does() {
        // Pure Neumann (a periodic box's PPE): A 1 = 0, so every Galerkin
        // product P^T A P is singular too, the coarsest level included. With
        // a consistent right-hand side (zero mean) the preconditioned solve
        // must converge as on a regular system, to SSOR's solution up to
        // the free constant.
        let team = Team::new(1);
        let tol = 1e-10;
        let cases = [
            ("5-point 6^2 (one level)", periodic_poisson(6)),
            ("5-point 16^2", periodic_poisson(16)),
            ("5-point 40^2", periodic_poisson(40)),
            ("SPH-like 24^2", periodic_sph_like(24)),
            ("SPH-like 40^2", periodic_sph_like(40)),
        ];
        for (name, a) in cases {
            let n = a.rows();
            let raw: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 101.0).collect();
            let b = minus_mean(&raw);
            let mut amg = AmgBiCgStab::default();
            amg.setup(&a);
            let mut x = vec![0.0; n];
            let report = amg.solve(&team, &b, &mut x, tol, 200);
            assert!(report.converged, "{name}: {report:?}");
            assert!(report.relative_residual <= tol, "{name}: {report:?}");
            assert!(report.iterations <= 25, "{name}: {report:?}");
            // The true residual, not only BiCGSTAB's.
            let mut ax = vec![0.0; n];
            crate::linear_solver::mat_vec(&a, &x, &mut ax);
            let res = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
            let b_norm = b.iter().map(|v| v * v).sum::<f64>();
            assert!(
                res.sqrt() <= 2.0 * tol * b_norm.sqrt(),
                "{name}: true residual"
            );
            let mut y = vec![0.0; n];
            let ssor = crate::linear_solver::SsorBiCgStab::default()
                .solve(&team, &a, &b, &mut y, tol, 2000, 1.4);
            assert!(ssor.converged, "{name}: SSOR {ssor:?}");
            let (x, y) = (minus_mean(&x), minus_mean(&y));
            let scale = y.iter().fold(0.0, |m: f64, v| m.max(v.abs()));
            let err = max_error(&x, &y);
            assert!(
                err <= 1e-7 * scale,
                "{name}: max |AMG - SSOR| {err:e}, max |x| {scale:e}"
            );
        }
    }

    #[test]
    fn taylor_green_ppe_converges_every_step_with_amg() {
        // The periodic box of the verification (pure-Neumann PPE) at L/dr =
        // 50, stabilised scheme, AMG with each way of reusing the hierarchy:
        // before the singular coarsest level was solved by its
        // pseudo-inverse, every step ran out of iterations (2,000, residual
        // 0.09 at the first step); now 5 to 6 per step to 0.05 s, where
        // SSOR takes 13 to 19.
        use crate::scene::{AmgReuse, PpePreconditioner, Scene, SchemePreset};
        let path = format!(
            "{}/../../studies/scenes/taylor_green.toml",
            env!("CARGO_MANIFEST_DIR")
        );
        let text = std::fs::read_to_string(&path).unwrap();
        for reuse in [AmgReuse::None, AmgReuse::Aggregates, AmgReuse::Hierarchy] {
            let mut scene: Scene = toml::from_str(&text).unwrap();
            scene.numerics.scheme = SchemePreset::Stabilised;
            scene.numerics.ppe_preconditioner = Some(PpePreconditioner::Amg);
            scene.numerics.ppe_amg_reuse = Some(reuse);
            let settings = crate::RunSettings {
                spacing_m: 0.02,
                kernel: crate::KernelKind::Cubic,
                end_time_s: Some(0.03),
            };
            let out = crate::run(&scene, &settings, &mut crate::output::Quiet).unwrap();
            assert!(out.fault.is_none(), "{reuse:?}: {:?}", out.fault);
            assert!(out.steps.len() >= 3, "{reuse:?}: {} steps", out.steps.len());
            for s in &out.steps {
                assert!(
                    s.ppe_converged && s.ppe_residual <= scene.numerics.ppe_tolerance,
                    "{reuse:?}, step {}: {} iterations, residual {:e}",
                    s.step,
                    s.ppe_iterations,
                    s.ppe_residual
                );
                assert!(
                    s.ppe_iterations <= 20,
                    "{reuse:?}, step {}: {}",
                    s.step,
                    s.ppe_iterations
                );
            }
        }
    }

    #[test]
    fn members_list_each_aggregates_rows_in_ascending_order() {
        let agg = [2, 0, UNSET, 2, 1, 0, 2, UNSET];
        let (mut start, mut members) = (vec![7], vec![9, 9]);
        index_members(&agg, 3, &mut start, &mut members);
        assert_eq!(start, [0, 2, 3, 6]);
        assert_eq!(members, [1, 5, 4, 0, 3, 6]);
        // An aggregate without rows has an empty range.
        index_members(&[1, 1], 3, &mut start, &mut members);
        assert_eq!(start, [0, 0, 2, 2]);
        assert_eq!(members, [0, 1]);
    }

    #[test]
    fn recovers_a_known_solution_of_an_unsymmetric_poisson_problem() {
        let team = Team::new(1);
        for cycle in [Cycle::V, Cycle::W] {
            let (report, x, exact) = solve(60, cycle, &team);
            assert!(report.converged, "{cycle:?}: {report:?}");
            let err = x
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-7, "{cycle:?}: max error {err}");
        }
    }

    #[test]
    fn w_cycle_iterations_barely_grow_under_refinement() {
        // SSOR's and Jacobi's counts double with each halving of the
        // spacing; a scalable preconditioner's stay nearly flat.
        let team = Team::new(1);
        let coarse = solve(32, Cycle::W, &team).0.iterations;
        let fine = solve(256, Cycle::W, &team).0.iterations;
        assert!(
            fine as f64 <= 1.6 * coarse as f64 + 2.0,
            "iterations {coarse} at 32^2, {fine} at 256^2"
        );
    }

    #[test]
    fn aggregates_hold_about_four_rows_and_the_galerkin_product_sums_entries() {
        let a = poisson(64, 0.0);
        let mut amg = AmgBiCgStab::default();
        amg.setup(&a);
        let info = amg.info();
        let ratio = info.rows[0] as f64 / info.rows[1] as f64;
        assert!((3.0..=4.0).contains(&ratio), "coarsening ratio {ratio}");
        // Row sums of P^T A P are sums of A's row sums over the aggregate.
        let fine = &amg.levels[0];
        let coarse = &amg.levels[1].a;
        let mut want = vec![0.0; coarse.rows()];
        for i in 0..fine.a.rows() {
            let s: f64 = fine.a.val[fine.a.indptr[i]..fine.a.indptr[i + 1]]
                .iter()
                .sum();
            want[fine.agg[i] as usize] += s;
        }
        for (g, w) in want.iter().enumerate() {
            let got: f64 = coarse.val[coarse.indptr[g]..coarse.indptr[g + 1]]
                .iter()
                .sum();
            assert!((got - w).abs() < 1e-12, "coarse row {g}: {got} vs {w}");
        }
    }

    #[test]
    fn the_half_residual_after_the_first_sweep_is_the_residual() {
        // Several smoothing blocks, so that out-of-block columns occur.
        let a = poisson(100, 0.3);
        let mut amg = AmgBiCgStab::default();
        amg.setup(&a);
        let fine = &amg.levels[0].a;
        let n = fine.rows();
        let block = fine.block;
        assert!(n > 2 * block);
        let b: Vec<f64> = (0..n).map(|i| ((i * 31) % 17) as f64 - 8.0).collect();
        let mut x = vec![0.0; n];
        for lo in (0..n).step_by(block) {
            let hi = (lo + block).min(n);
            fine.forward_from_zero_block(&b, &mut x[lo..hi], lo);
        }
        let mut half = vec![0.0; n];
        fine.residual_after_first_sweep(&b, &x, &mut half, 0);
        // The cycle's matrix: the rounded values its sweeps read.
        let mut ax = vec![0.0; n];
        fine.product_rows_of(&fine.val32, &x, &mut ax, 0);
        for i in 0..n {
            let full = b[i] - ax[i];
            assert!(
                (half[i] - full).abs() < 1e-12 * (1.0 + b[i].abs()),
                "row {i}: {} vs {full}",
                half[i]
            );
        }
        // And the first sweep from zero is a Gauss-Seidel sweep from zero.
        let mut y = vec![0.0; n];
        let outer = vec![0.0; n];
        for lo in (0..n).step_by(block) {
            let hi = (lo + block).min(n);
            fine.gauss_seidel_block(&b, &outer, &mut y[lo..hi], lo, true);
        }
        assert!(x.iter().zip(&y).all(|(p, q)| (p - q).abs() < 1e-12));
    }

    /// A solution of `a` x = b with a known x.
    fn known_solution(a: &CsMat<f64>) -> (Vec<f64>, Vec<f64>) {
        let n = a.rows();
        let exact: Vec<f64> = (0..n).map(|i| ((i * 7919) % 101) as f64 / 101.0).collect();
        let mut b = vec![0.0; n];
        crate::linear_solver::mat_vec(a, &exact, &mut b);
        (exact, b)
    }

    fn max_error(x: &[f64], exact: &[f64]) -> f64 {
        x.iter()
            .zip(exact)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn recomputed_coarse_matrices_are_the_galerkin_products_of_the_new_matrix() {
        // Set up on one matrix, reuse the aggregates on another with the
        // rows in reverse order (keys follow the rows): each coarse entry
        // (I, J) must be the sum of the new a_ij over i in I, j in J.
        let old = poisson(40, 0.0);
        let n = old.rows();
        let new_natural = poisson(40, 0.3);
        // The new matrix with its rows and columns reversed: row r is key n-1-r.
        let mut t = TriMat::new((n, n));
        for (v, (i, j)) in new_natural.iter() {
            t.add_triplet(n - 1 - i, n - 1 - j, *v);
        }
        let new: CsMat<f64> = t.to_csr();
        let keys_old: Vec<u32> = (0..n as u32).collect();
        let keys_new: Vec<u32> = (0..n as u32).rev().collect();
        let mut amg = AmgBiCgStab::default();
        amg.setup(&old);
        amg.remember_keys(&keys_old);
        let old_agg = amg.levels[0].agg.clone();
        let before = amg.levels[1].a.val.clone();
        assert_eq!(amg.new_keys(&keys_new), 0);
        amg.reuse(&new, &keys_new, true);
        let fine = &amg.levels[0];
        for r in 0..n {
            assert_eq!(
                fine.agg[r],
                old_agg[n - 1 - r],
                "row {r} keeps its key's aggregate"
            );
        }
        let coarse = &amg.levels[1].a;
        assert_ne!(before, coarse.val, "the coarse values must change");
        let mut want = std::collections::HashMap::new();
        for (v, (i, j)) in new.iter() {
            *want.entry((fine.agg[i], fine.agg[j])).or_insert(0.0) += *v;
        }
        let mut entries = 0;
        for g in 0..coarse.rows() {
            for k in coarse.indptr[g]..coarse.indptr[g + 1] {
                let w = want[&(g as u32, coarse.col[k])];
                assert!(
                    (coarse.val[k] - w).abs() < 1e-12,
                    "({g}, {})",
                    coarse.col[k]
                );
                entries += 1;
            }
        }
        assert_eq!(entries, want.len(), "every aggregate pair is an entry");
    }

    #[test]
    fn a_reused_hierarchy_still_solves_the_new_system() {
        // The new system lost some rows and gained others (keys never seen):
        // kept or recomputed, the preconditioner must still give the exact
        // solution, in at most 1.5x the iterations of a fresh set-up.
        let team = Team::new(1);
        // A small change of the values, as between two steps.
        let old = poisson(60, 0.0);
        let new = poisson(60, 0.05);
        let n = new.rows();
        let mut amg = AmgBiCgStab::default();
        amg.setup(&old);
        // Old row i was key i; new row i is key i, except every 40th row,
        // which is a key the old system did not have.
        let keys_old: Vec<u32> = (0..n as u32).collect();
        let keys_new: Vec<u32> = (0..n as u32)
            .map(|i| if i % 40 == 0 { n as u32 + i } else { i })
            .collect();
        amg.remember_keys(&keys_old);
        assert_eq!(amg.new_keys(&keys_new), n.div_ceil(40));
        let (exact, b) = known_solution(&new);
        let fresh = {
            let mut amg = AmgBiCgStab::default();
            amg.setup(&new);
            let mut x = vec![0.0; n];
            amg.solve(&team, &b, &mut x, 1e-10, 500).iterations
        };
        for recompute in [true, false] {
            let mut amg = AmgBiCgStab::default();
            amg.setup(&old);
            amg.remember_keys(&keys_old);
            amg.reuse(&new, &keys_new, recompute);
            let mut x = vec![0.0; n];
            let report = amg.solve(&team, &b, &mut x, 1e-10, 500);
            assert!(report.converged, "recompute {recompute}: {report:?}");
            assert!(max_error(&x, &exact) < 1e-7, "recompute {recompute}");
            // Without the new rows' aggregates: 18 and 39 iterations here.
            assert!(
                2 * report.iterations <= 3 * fresh + 2,
                "recompute {recompute}: {} iterations, fresh {fresh}",
                report.iterations
            );
        }
    }

    #[test]
    fn results_do_not_depend_on_the_thread_count() {
        // 25,600 rows: the restriction (6,400 coarse rows) and the
        // prolongation run in parts on the team (TRANSFER_PART).
        let one = solve(160, Cycle::W, &Team::new(1));
        let two = solve(160, Cycle::W, &Team::new(2));
        assert_eq!(one.0, two.0);
        assert!(one
            .1
            .iter()
            .zip(&two.1)
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }
}
