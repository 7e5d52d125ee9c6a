//! The cycle applied as the preconditioner: block Gauss-Seidel smoothing,
//! the residual's restriction, the coarse correction (recursively, once on
//! a V-cycle, twice on a W-cycle) and its prolongation.

use super::{AmgBiCgStab, Cycle, Level};
use crate::team::Team;

/// Rows per part of the restriction and prolongation: above one part they
/// run on the team (each row is computed alike either way).
const TRANSFER_PART: usize = 4096;

impl AmgBiCgStab {
    /// Smooth level `l`'s x towards A x = b: Gauss-Seidel in blocks of
    /// `smooth_block` rows, on the team.
    pub(super) fn smooth(team: &Team, level: &mut Level, forward: bool, scratch: &mut [f64]) {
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
            self.solve_coarsest(team, scratch);
            return;
        }
        let visits = match self.cycle {
            Cycle::V => 1,
            Cycle::W if l + 1 < last => 2,
            Cycle::W => 1,
        };
        let sweeps = self.sweeps.max(1);
        Self::pre_smooth(team, &mut self.levels[l], sweeps, scratch);
        for visit in 0..visits {
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fine, coarse) = (&mut fine[l], &mut coarse[0]);
            // r = b - A x: half a product right after the first sweep.
            let first = visit == 0 && sweeps == 1;
            Self::restrict_residual(team, fine, coarse, first);
            self.cycle_at(team, l + 1, scratch);
            let (fine, coarse) = self.levels.split_at_mut(l + 1);
            let (fine, coarse) = (&mut fine[l], &coarse[0]);
            Self::prolong(team, fine, coarse);
        }
        let level = &mut self.levels[l];
        for _ in 0..sweeps {
            Self::smooth(team, level, false, scratch);
        }
    }

    /// The smoothing before the coarse correction, from x = 0: the first
    /// forward sweep (half a sweep), then `sweeps - 1` full ones.
    fn pre_smooth(team: &Team, level: &mut Level, sweeps: usize, scratch: &mut [f64]) {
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

    /// fine.r = b - A x (`first`: right after the first sweep from zero),
    /// and its restriction to coarse.b.
    fn restrict_residual(team: &Team, fine: &mut Level, coarse: &mut Level, first: bool) {
        let n = fine.a.rows();
        let (a, x, b) = (&fine.a, &fine.x, &fine.b);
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
    }

    /// fine.x += P coarse.x.
    fn prolong(team: &Team, fine: &mut Level, coarse: &Level) {
        let n = fine.a.rows();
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

    /// out = M^-1 v, one cycle from zero. v and out are lent to the fine
    /// level as its b and x (the cycle reads b and overwrites all of x), so
    /// nothing is copied.
    pub(super) fn precondition(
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
}
