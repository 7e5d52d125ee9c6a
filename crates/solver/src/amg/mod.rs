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

mod aggregation;
mod bicgstab;
mod coarsest;
mod csr;
mod cycle;
mod galerkin;
mod hierarchy;

use coarsest::CoarseSolve;
use csr::Csr;

const UNSET: u32 = u32::MAX;

/// From this many unknowns `ppe_preconditioner = "auto"` takes AMG instead
/// of SSOR: where whole runs of experiment 1 on 2 threads cost the same
/// with either (reports/bench/scaling.md: SSOR faster at dr = 0.003 m, 4,700
/// unknowns, equal at 0.002 m, 11,000, AMG 1.45x faster at 0.0015 m).
pub const AUTO_AMG_UNKNOWNS: usize = 10_000;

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

    /// Rows of the fine level of the current hierarchy (0 before any set-up).
    pub fn rows(&self) -> usize {
        self.levels.first().map_or(0, |l| l.a.rows())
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
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linear_solver::SolveReport;
    use crate::team::Team;
    use sprs::{CsMat, TriMat};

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
            crate::test_support::assert_each_ppe_solve_converged(
                &out.steps,
                scene.numerics.ppe_tolerance,
                Some(20),
                &format!("{reuse:?}"),
            );
        }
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
