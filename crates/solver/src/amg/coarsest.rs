//! The coarsest level's direct solve: dense LU, or the pseudo-inverse of a
//! singular level (pure Neumann), or smoothing when both fail.

use super::AmgBiCgStab;
use crate::team::Team;
use nalgebra::DMatrix;

/// The coarsest level counts as singular when its LU has a pivot of at most
/// this times its largest |entry| (pure Neumann: ~1e-16; the regular
/// coarsest levels of the dam-break, tank and standing-wave scenes at the
/// spacings tried: above 1e-2), and its pseudo-inverse drops the singular
/// values of at most this times the largest.
const SINGULAR: f64 = 1e-10;

/// How the cycle solves the coarsest level.
#[derive(Default)]
pub(super) enum CoarseSolve {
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

impl AmgBiCgStab {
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
    pub(super) fn factor_coarsest(&mut self) {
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

    /// x = A^-1 b on the coarsest level, by `self.coarse`.
    pub(super) fn solve_coarsest(&mut self, team: &Team, scratch: &mut [f64]) {
        let last = self.levels.len() - 1;
        let level = &mut self.levels[last];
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
    }
}
