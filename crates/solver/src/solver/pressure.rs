//! The pressure Poisson equation: source, assembly (eq. 7, 14), the
//! Krylov solves and the scatter of the solution to the particles; the
//! periodic box's pinning of the corrected PPE.

use super::{PressureSolve, Simulation, SolveReport};
use crate::kernel::Kernel;
use crate::output::RunFault;
use crate::pressure_poisson::{PpeInput, NOT_UNKNOWN};
use crate::scene::{AmgReuse, PpePreconditioner};
use crate::scheme::{boundary, ppe_laplacian, ppe_source, PpeSource};
use crate::team::Team;

impl PressureSolve {
    /// One Krylov solve of A x = b with the chosen preconditioner (an AMG
    /// hierarchy must be set up for A).
    fn krylov(
        &mut self,
        team: &Team,
        preconditioner: PpePreconditioner,
        a: &sprs::CsMat<f64>,
        rhs: &[f64],
        x: &mut [f64],
        n: &crate::scene::Numerics,
    ) -> crate::linear_solver::SolveReport {
        let (tol, max_iter) = (n.ppe_tolerance, n.ppe_max_iterations);
        match preconditioner {
            PpePreconditioner::Ssor => {
                self.ssor
                    .solve(team, a, rhs, x, tol, max_iter, n.ppe_ssor_omega)
            }
            PpePreconditioner::Ilu0 => self.ilu.solve(a, rhs, x, tol, max_iter),
            PpePreconditioner::Jacobi => self.krylov.solve(a, rhs, x, tol, max_iter),
            PpePreconditioner::Amg | PpePreconditioner::Auto => {
                self.amg.solve(team, rhs, x, tol, max_iter)
            }
        }
    }
}

impl<K: Kernel> Simulation<K> {
    pub(super) fn ppe_source(&mut self, dt: f64) {
        if !self.scheme.kernel_correction {
            self.work.l.clear();
        }
        ppe_source::source(
            &self.team,
            self.scheme.ppe_source,
            self.scheme.wall_source,
            self.c.rho0,
            dt,
            &self.particles,
            &self.nb.pairs,
            &self.work.l,
            &mut self.pp.source,
        );
        if let PpeSource::Split { relaxation } = self.scheme.ppe_source {
            ppe_source::density_source(
                relaxation,
                self.scheme.wall_source,
                self.c.rho0,
                dt,
                &self.particles,
                &mut self.pp.density_source,
            );
        }
        if self.c.period.is_some() {
            // A periodic box's PPE is pure Neumann: A 1 = 0 and A is
            // symmetric (equal masses), so A p = b has a solution only when
            // the sources sum to zero. Remove their mean.
            for source in [&mut self.pp.source, &mut self.pp.density_source] {
                let mean = source.iter().sum::<f64>() / source.len().max(1) as f64;
                source.iter_mut().for_each(|b| *b -= mean);
            }
        }
    }

    pub(super) fn assemble(&mut self) -> sprs::CsMat<f64> {
        self.work.laplacian_correction.clear();
        if !self.scheme.ppe_laplacian.is_shao_lo() {
            ppe_laplacian::correction_vectors(
                &self.team,
                self.scheme.ppe_laplacian,
                &self.particles,
                &self.nb.pairs,
                self.c.period,
                &mut self.work.laplacian_correction,
            );
        }
        let mut a = self.pp.ppe.assemble(
            &self.team,
            &PpeInput {
                kind: &self.particles.kind,
                mass: &self.particles.mass,
                rho: &self.particles.rho,
                mirror: &self.particles.mirror,
                free_surface: &self.particles.free_surface,
                p_old: &self.particles.p,
                pairs: &self.nb.pairs,
                source: &self.pp.source,
                air_diagonal: self.scheme.air_ghost().then_some(self.air_diagonal),
                rho0: self.c.rho0,
                laplacian_correction: &self.work.laplacian_correction,
            },
        );
        // Only a periodic box is pinned: the scan of the corrections is
        // skipped in a tank.
        let pin = self.c.period.is_some()
            && self
                .work
                .laplacian_correction
                .iter()
                .any(|&w| w != (0.0, 0.0));
        if pin {
            pin_first_unknown(&mut a, &mut self.pp.ppe.rhs, &self.pp.ppe.solution);
        }
        a
    }

    /// The PPE solve, then every particle's pressure (free surface 0,
    /// dummies their wall particle's); with the split source a second solve
    /// of the same matrix for the density correction's pressure.
    pub(super) fn solve(&mut self, a: sprs::CsMat<f64>) -> Result<SolveReport, RunFault> {
        let pp = &mut self.pp;
        let warm_start = self.keep_system.then(|| pp.ppe.solution.clone());
        let preconditioner = match self.scheme.ppe_preconditioner {
            PpePreconditioner::Auto if a.rows() >= crate::amg::AUTO_AMG_UNKNOWNS => {
                PpePreconditioner::Amg
            }
            PpePreconditioner::Auto => PpePreconditioner::Ssor,
            chosen => chosen,
        };
        if preconditioner == PpePreconditioner::Amg {
            // A hierarchy serves later steps, its aggregates found by
            // particle id, up to ppe_amg_reuse_steps steps and while at
            // most 1/16 of the rows are particles it did not have.
            let reuse = self.scheme.ppe_amg_reuse;
            let keep = reuse != AmgReuse::None;
            if keep {
                pp.amg_keys.clear();
                let ids = &self.particles.id;
                pp.amg_keys
                    .extend(pp.ppe.particle_of.iter().map(|&i| ids[i as usize]));
            }
            let reusable = keep
                && pp.amg_age < self.scene.numerics.ppe_amg_reuse_steps
                && pp.amg.rows() > 0
                && 16 * pp.amg.new_keys(&pp.amg_keys) <= a.rows();
            if reusable {
                let recompute = reuse == AmgReuse::Aggregates;
                pp.amg.reuse(&a, &pp.amg_keys, recompute);
                pp.amg_age += 1;
                self.tally.amg_reuses += 1;
            } else {
                pp.amg.setup(&a);
                if keep {
                    pp.amg.remember_keys(&pp.amg_keys);
                }
                pp.amg_age = 1;
                self.tally.amg_setups += 1;
            }
        }
        let n = &self.scene.numerics;
        let (rhs, mut x) = (
            std::mem::take(&mut pp.ppe.rhs),
            std::mem::take(&mut pp.ppe.solution),
        );
        let mut report = pp.krylov(&self.team, preconditioner, &a, &rhs, &mut x, n);
        (pp.ppe.rhs, pp.ppe.solution) = (rhs, x);
        if let PpeSource::Split { .. } = self.scheme.ppe_source {
            // The density correction's system: the same rows, its own
            // right-hand side, from zero (its pressure is a new one each
            // step, not the last step's).
            let (mut rhs, mut x) = (
                std::mem::take(&mut pp.density_rhs),
                std::mem::take(&mut pp.density_solution),
            );
            rhs.clear();
            rhs.extend(
                pp.ppe
                    .particle_of
                    .iter()
                    .map(|&i| pp.density_source[i as usize]),
            );
            x.clear();
            x.resize(rhs.len(), 0.0);
            let second = pp.krylov(&self.team, preconditioner, &a, &rhs, &mut x, n);
            report.iterations += second.iterations;
            report.relative_residual = report.relative_residual.max(second.relative_residual);
            report.converged &= second.converged;
            (pp.density_rhs, pp.density_solution) = (rhs, x);
        }
        let unknowns = a.rows();
        if self.keep_system {
            self.last_system = Some((a.clone(), pp.ppe.rhs.clone(), warm_start.unwrap()));
        }
        pp.ppe.recycle(a);
        if !report.relative_residual.is_finite() {
            // Name the particle: the first with a non-finite PPE source or
            // pressure, else the one with the largest |source|.
            let (rhs, x) = (&pp.ppe.rhs, &pp.ppe.solution);
            let row = (0..rhs.len())
                .find(|&r| !rhs[r].is_finite() || !x[r].is_finite())
                .or_else(|| (0..rhs.len()).max_by(|&a, &b| rhs[a].abs().total_cmp(&rhs[b].abs())));
            let particle = row.map(|r| self.particles.id[pp.ppe.particle_of[r] as usize]);
            let what = match row {
                Some(r) if !rhs[r].is_finite() => format!("its PPE source is {}", rhs[r]),
                Some(r) if !x[r].is_finite() => format!("its pressure is {}", x[r]),
                Some(r) => format!("the largest |PPE source|, {:.3e} Pa/m^2", rhs[r]),
                None => "no unknown".into(),
            };
            return Err(self.fault(
                particle,
                format!("the PPE solve diverged (residual is not finite); particle: {what}"),
            ));
        }
        self.scatter_pressure();
        if let PpeSource::Split { .. } = self.scheme.ppe_source {
            self.scatter_density_pressure();
        }
        Ok(SolveReport {
            iterations: report.iterations,
            relative_residual: report.relative_residual,
            converged: report.converged,
            unknowns,
        })
    }

    fn scatter_pressure(&mut self) {
        let ps = &mut self.particles;
        let ppe = &self.pp.ppe;
        for i in 0..ps.len() {
            let u = ppe.unknown_of[i];
            ps.p[i] = if u == NOT_UNKNOWN {
                0.0
            } else {
                ppe.solution[u as usize]
            };
        }
        if self.c.period.is_some() {
            // The level of a pure-Neumann solution is free: fix its mean at
            // `numerics.periodic_pressure_level_pa` (0: the Taylor-Green
            // pressure's), which also keeps the warm start from drifting.
            let mean = ps.p.iter().sum::<f64>() / ps.len().max(1) as f64;
            let shift = mean - self.scene.numerics.periodic_pressure_level_pa;
            ps.p.iter_mut().for_each(|p| *p -= shift);
        }
        if self.scheme.clamp_negative_pressure {
            boundary::clamp_negative_pressure(ps);
        }
        boundary::copy_pressure_to_dummies(ps);
    }

    /// The split source's density-correction pressure on every particle,
    /// as `scatter_pressure` does (mean zero in a periodic box, no clamp).
    fn scatter_density_pressure(&mut self) {
        let ps = &mut self.particles;
        let pp = &mut self.pp;
        std::mem::swap(&mut ps.p, &mut pp.density_pressure);
        ps.p.resize(ps.len(), 0.0);
        for i in 0..ps.len() {
            let u = pp.ppe.unknown_of[i];
            ps.p[i] = if u == NOT_UNKNOWN {
                0.0
            } else {
                pp.density_solution[u as usize]
            };
        }
        if self.c.period.is_some() {
            let mean = ps.p.iter().sum::<f64>() / ps.len().max(1) as f64;
            ps.p.iter_mut().for_each(|p| *p -= mean);
        }
        boundary::copy_pressure_to_dummies(ps);
        std::mem::swap(&mut ps.p, &mut pp.density_pressure);
    }
}

/// Dirichlet p = p_old at the first unknown of a periodic box's corrected
/// PPE (where any row is corrected: eq. 7's rows are left as they are).
/// Eq. 7 in a periodic box is pure Neumann and symmetric (A 1 = 0 and
/// 1^T A = 0), so the mean-free source is in its range; the corrected rows
/// (`scheme::ppe_laplacian`) keep A 1 = 0 but not 1^T A = 0, so the
/// mean-free source is not, and BiCGSTAB diverged (residual 3e29 at the
/// first step of Taylor-Green). Pinned, the system is regular and the other
/// rows hold exactly; pinned at the warm start's value (not 0), the solve
/// need not shift the whole field's level through one row (with p = 0 it
/// took 16 SSOR iterations a step against eq. 7's 10). The level is set
/// after the solve as before (`scatter_pressure`).
fn pin_first_unknown(a: &mut sprs::CsMat<f64>, rhs: &mut [f64], warm_start: &[f64]) {
    let Some(&value) = warm_start.first() else {
        return;
    };
    for (row, mut vec) in a.outer_iterator_mut().enumerate() {
        for (col, v) in vec.iter_mut() {
            if row == 0 && col == 0 {
                rhs[0] = *v * value;
            } else if row == 0 || col == 0 {
                if col == 0 {
                    rhs[row] -= *v * value;
                }
                *v = 0.0;
            }
        }
    }
}
