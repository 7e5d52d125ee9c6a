//! BiCGSTAB (van der Vorst 1992) over an sprs CSR matrix, preconditioned
//! by block SSOR (`SsorBiCgStab`, the default) or Jacobi (`BiCgStab`;
//! `numerics.ppe_preconditioner`). The PPE matrix is not symmetric (dummy particles copy the pressure
//! of another row's unknown), so CG does not apply. Products and dot products
//! run in parallel with a fixed chunking, so that results are bit-identical
//! whatever the thread count.

mod bicgstab;
mod fused;
mod jacobi;
mod ssor;
mod sweeps;
mod vector;

pub use bicgstab::BiCgStab;
pub use ssor::{ssor_block_len, SsorBiCgStab};
pub use vector::{dot, mat_vec};

#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolveReport {
    pub iterations: usize,
    /// ||b - A x|| / ||b|| at exit (0 when b = 0).
    pub relative_residual: f64,
    pub converged: bool,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::team::Team;
    use sprs::{CsMat, TriMat};

    /// 2D Poisson problem -lap u = f on the unit square, 5-point stencil,
    /// u = 0 on the boundary, with an unsymmetric perturbation (a convection
    /// term) like the PPE's dummy couplings. The exact discrete solution is
    /// chosen first and b = A x_exact.
    fn system(n: usize, convection: f64) -> (CsMat<f64>, Vec<f64>) {
        let idx = |i: usize, j: usize| j * n + i;
        let hh = 1.0 / (n + 1) as f64;
        let mut t = TriMat::new((n * n, n * n));
        for j in 0..n {
            for i in 0..n {
                let k = idx(i, j);
                t.add_triplet(k, k, 4.0 / (hh * hh));
                let c = convection / (2.0 * hh);
                if i > 0 {
                    t.add_triplet(k, idx(i - 1, j), -1.0 / (hh * hh) - c);
                }
                if i + 1 < n {
                    t.add_triplet(k, idx(i + 1, j), -1.0 / (hh * hh) + c);
                }
                if j > 0 {
                    t.add_triplet(k, idx(i, j - 1), -1.0 / (hh * hh));
                }
                if j + 1 < n {
                    t.add_triplet(k, idx(i, j + 1), -1.0 / (hh * hh));
                }
            }
        }
        let exact: Vec<f64> = (0..n * n)
            .map(|k| {
                let (i, j) = (k % n, k / n);
                let (x, y) = ((i + 1) as f64 * hh, (j + 1) as f64 * hh);
                (3.0 * x).sin() * y * (1.0 - y) + 0.5
            })
            .collect();
        (t.to_csr(), exact)
    }

    #[test]
    fn recovers_a_known_solution_of_an_unsymmetric_poisson_problem() {
        for convection in [0.0, 5.0] {
            let (a, exact) = system(40, convection);
            let mut b = vec![0.0; exact.len()];
            mat_vec(&a, &exact, &mut b);
            let mut x = vec![0.0; exact.len()];
            let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-10, 2000);
            assert!(rep.converged, "{rep:?}");
            assert!(rep.relative_residual <= 1e-10);
            let err = x
                .iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max);
            assert!(err < 1e-7, "max error {err} (convection {convection})");
        }
    }

    #[test]
    fn warm_start_from_the_solution_takes_no_iteration_and_limits_are_reported() {
        let (a, exact) = system(20, 1.0);
        let mut b = vec![0.0; exact.len()];
        mat_vec(&a, &exact, &mut b);
        let mut x = exact.clone();
        let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-8, 100);
        assert_eq!(rep.iterations, 0);
        assert!(rep.converged);
        let mut x = vec![0.0; exact.len()];
        let rep = BiCgStab::default().solve(&a, &b, &mut x, 1e-14, 3);
        assert!(!rep.converged, "3 iterations cannot reach 1e-14");
        assert_eq!(rep.iterations, 3);
    }

    #[test]
    fn ssor_recovers_a_known_solution_with_one_and_with_several_blocks() {
        // 30 x 30 = 900 unknowns: one block; 64 x 64 = 4096: two blocks.
        for (n, blocks) in [(30usize, 1usize), (64, 2)] {
            assert_eq!((n * n).div_ceil(ssor_block_len(n * n)), blocks);
            for convection in [0.0, 5.0] {
                let (a, exact) = system(n, convection);
                let mut b = vec![0.0; exact.len()];
                mat_vec(&a, &exact, &mut b);
                for omega in [1.0, 1.4] {
                    let mut x = vec![0.0; exact.len()];
                    let rep = SsorBiCgStab::default().solve(
                        &Team::new(2),
                        &a,
                        &b,
                        &mut x,
                        1e-10,
                        2000,
                        omega,
                    );
                    assert!(rep.converged, "{rep:?}");
                    // The reported residual is the true one.
                    let mut ax = vec![0.0; b.len()];
                    mat_vec(&a, &x, &mut ax);
                    let r = ax.iter().zip(&b).map(|(p, q)| (p - q).powi(2)).sum::<f64>();
                    let bn = b.iter().map(|v| v * v).sum::<f64>();
                    assert!((r / bn).sqrt() <= 1e-10);
                    assert!((rep.relative_residual - (r / bn).sqrt()).abs() < 1e-12);
                    let err = x
                        .iter()
                        .zip(&exact)
                        .map(|(a, b)| (a - b).abs())
                        .fold(0.0, f64::max);
                    assert!(err < 1e-7, "max error {err} (n {n}, omega {omega})");
                }
            }
        }
    }

    #[test]
    fn ssor_needs_fewer_iterations_than_jacobi_and_is_thread_count_independent() {
        let (a, exact) = system(64, 1.0);
        let mut b = vec![0.0; exact.len()];
        mat_vec(&a, &exact, &mut b);
        let mut xj = vec![0.0; b.len()];
        let jacobi = BiCgStab::default().solve(&a, &b, &mut xj, 1e-8, 5000);
        let mut runs = Vec::new();
        for threads in [1, 2, 3] {
            let mut x = vec![0.0; b.len()];
            let rep =
                SsorBiCgStab::default().solve(&Team::new(threads), &a, &b, &mut x, 1e-8, 5000, 1.4);
            runs.push((rep.iterations, x));
        }
        assert!(
            2 * runs[0].0 < jacobi.iterations,
            "SSOR {} vs Jacobi {} iterations",
            runs[0].0,
            jacobi.iterations
        );
        for r in &runs[1..] {
            assert_eq!(r.0, runs[0].0);
            assert!(r
                .1
                .iter()
                .zip(&runs[0].1)
                .all(|(p, q)| p.to_bits() == q.to_bits()));
        }
    }
}
