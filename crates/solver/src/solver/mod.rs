//! The two-step projection scheme (paper Fig. 2, eq. 11-16) as a list of
//! named stages (`Simulation::step`), each a function of `scheme::*`
//! chosen once per run (`Scheme::of` the scene's `[numerics]`):
//!
//! 1. neighbours: cell sort and candidates (with a skin, so that one search
//!    serves while no particle has moved half the skin since);
//! 2. density at r^n (eq. 10); shifting (optional, on r^n = the last step's
//!    r^{n+1}: after the corrector); predictor with gravity and laminar
//!    viscosity (eq. 8, 11-12): u* = u^n + (g + nu lap u) dt, r* = r^n + u* dt;
//! 3. density rho* at r* (eq. 10), free surface, kernel correction
//!    (optional), PPE source;
//! 4. PPE assembly (eq. 7, 14) over fluid, wall and gate particles and solve;
//! 5. corrector (eq. 6, 13, 15-16): u^{n+1} = u* - dt (grad p / rho*),
//!    r^{n+1} = r^n + (u^n + u^{n+1}) dt / 2; checks, outflow and the gate.
//!
//! Here: the state, `new`, `step` and the stages around the PPE (neighbour
//! search, shifting, predictor, free surface, kernel correction,
//! corrector). Elsewhere: `pressure` (PPE source, assembly and solve),
//! `time_step` (the time-step rule), `checks` (faults, outflow, the gate)
//! and `run_loop` (`run` and the step loop with sampling and snapshots).

mod checks;
mod pressure;
mod run_loop;
mod time_step;

pub use run_loop::run;

use crate::amg::AmgBiCgStab;
use crate::geometry;
#[cfg(test)]
use crate::kernel::CubicSpline;
use crate::kernel::{Kernel, KernelKind};
use crate::linear_solver::{BiCgStab, SsorBiCgStab};
use crate::neighbours::{pairs_and_density, CellGrid, Pair, Period};
use crate::output::*;
use crate::particles::{ParticleKind, Particles, PermuteScratch};
use crate::pressure_poisson::PressurePoisson;
use crate::probes::Probe;
#[cfg(test)]
use crate::scene::Sampling;
use crate::scene::{FreeSurfaceGradient, Scene};
use crate::scheme::shifting::ShiftScratch;
use crate::scheme::{
    boundary, density, free_surface, kernel_correction, pressure_gradient, shifting, viscosity,
    Constants, PpeSource, Scheme, Shifting,
};
use crate::team::Team;
use nalgebra::Matrix2;
use std::time::Instant;

/// What the solve stage hands to the step record.
struct SolveReport {
    iterations: usize,
    relative_residual: f64,
    converged: bool,
    unknowns: usize,
}

/// Neighbour search state: the cell grid, the candidate lists (with a
/// skin) and the pairs at the current positions.
#[derive(Default)]
struct Neighbourhood {
    grid: CellGrid,
    order: Vec<u32>,
    scratch: PermuteScratch,
    candidates: Vec<Vec<u32>>,
    pairs: Vec<Vec<Pair>>,
    /// Positions at the last search.
    x_search: Vec<f64>,
    y_search: Vec<f64>,
}

/// The PPE's buffers and Krylov solvers.
#[derive(Default)]
struct PressureSolve {
    ppe: PressurePoisson,
    krylov: BiCgStab,
    ssor: SsorBiCgStab,
    ilu: crate::ilu::IluBiCgStab,
    amg: AmgBiCgStab,
    /// Each PPE row's particle id (the AMG's keys), and the steps the last
    /// AMG hierarchy has served (`numerics.ppe_amg_reuse`).
    amg_keys: Vec<u32>,
    amg_age: usize,
    /// Per-particle source of the step (`scheme::ppe_source`).
    source: Vec<f64>,
    /// The split source's density term: per particle, per row, and the
    /// solution (per row) and pressure (per particle) of its solve.
    density_source: Vec<f64>,
    density_rhs: Vec<f64>,
    density_solution: Vec<f64>,
    density_pressure: Vec<f64>,
}

/// Per-step work arrays of the optional stages.
#[derive(Default)]
struct SchemeWork {
    div_r: Vec<f64>,
    /// Renormalisation matrices (empty when the correction is off).
    l: Vec<Matrix2<f64>>,
    /// w_i of the corrected Laplacian (`scheme::ppe_laplacian`).
    laplacian_correction: Vec<(f64, f64)>,
    surface_velocity: Vec<(u32, [f64; 4])>,
    shift: ShiftScratch,
    /// The split source's density-correction displacement (x, y).
    displacement: (Vec<f64>, Vec<f64>),
}

/// What happened on the way, for the summary.
#[derive(Default)]
struct Tallies {
    left_tank: usize,
    mass_left: f64,
    gate_dropped_at: Option<f64>,
    wall_reflections: usize,
    max_wall_penetration: f64,
    kernel_correction_fallbacks: usize,
    shift_largest: f64,
    shift_capped: usize,
    amg_setups: usize,
    amg_reuses: usize,
}

/// Solver state of one run, monomorphised per kernel.
pub struct Simulation<K: Kernel> {
    pub particles: Particles,
    scene: Scene,
    /// The time series' columns (`Scene::probe_list`), in order.
    probe_list: Vec<Probe>,
    kernel_kind: KernelKind,
    scheme: Scheme,
    c: Constants,
    skin: f64,
    dummy_rows: usize,
    gate_speed: f64,
    gate_present: bool,
    end_time: f64,
    /// Neighbours of a particle inside a full lattice.
    lattice_neighbours: usize,
    /// The PPE diagonal of a particle inside a full lattice (air-ghost
    /// free surface).
    air_diagonal: f64,
    /// The symmetric gradient's lift on a flat p = 0 top row, over g
    /// (`FreeSurfaceGradient::LiftScaled`).
    flat_surface_lift: f64,
    pub t: f64,
    pub steps: usize,
    nb: Neighbourhood,
    pp: PressureSolve,
    work: SchemeWork,
    /// The threads of this run's parallel loops (rayon's current count).
    team: Team,
    max_accel: f64,
    /// A run faults once the fluid's kinetic energy exceeds this
    /// (`runaway_energy_ceiling`); infinite when the scene holds no energy.
    energy_ceiling: f64,
    times: PhaseTimes,
    tally: Tallies,
    /// When set, every step keeps a copy of its PPE system in
    /// `last_system` (matrix, right-hand side, warm-start guess), for
    /// solver comparisons.
    pub keep_system: bool,
    pub last_system: Option<(sprs::CsMat<f64>, Vec<f64>, Vec<f64>)>,
    _kernel: std::marker::PhantomData<K>,
}

/// How far the fluid's kinetic energy may grow before a run is a runaway:
/// twice the energy the scene starts with (kinetic, plus potential above
/// the lowest fluid particle or the tank floor). A closed tank with no inflow
/// cannot gain energy (a gate's work is far below the column's potential
/// energy), so a run past this bound is a numerical blow-up, stopped before
/// its speeds reach 1e5 m/s and its time step collapses.
pub(crate) const RUNAWAY_ENERGY_FACTOR: f64 = 2.0;

/// `RUNAWAY_ENERGY_FACTOR` times the fluid's energy at the start (J per
/// metre of depth); infinite for fluid at rest with no gravity.
fn runaway_energy_ceiling(ps: &Particles, g: f64) -> f64 {
    let fluid = (0..ps.len()).filter(|&i| ps.kind[i] == ParticleKind::Fluid);
    let floor = fluid.clone().map(|i| ps.y[i]).fold(0.0_f64, f64::min);
    let energy: f64 = fluid
        .map(|i| {
            let speed2 = ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i];
            ps.mass[i] * (0.5 * speed2 + g * (ps.y[i] - floor))
        })
        .sum();
    if energy > 0.0 {
        RUNAWAY_ENERGY_FACTOR * energy
    } else {
        f64::INFINITY
    }
}

impl<K: Kernel> Simulation<K> {
    pub fn new(scene: &Scene, settings: &RunSettings) -> Self {
        let dr = settings.spacing_m;
        let h = scene.numerics.h_over_dr * dr;
        let layout = geometry::build::<K>(scene, dr, h);
        let gate_present = layout.particles.kind.contains(&ParticleKind::Gate);
        // Checked before each use of the lists, with a new search where a
        // particle has moved more than half of it (`Numerics::neighbour_skin`).
        let skin = scene.numerics.neighbour_skin() * h;
        // The regulariser of the Laplacian and viscous sums, eta = 0.1 h (docs/method.md, eq. 7).
        let eta2 = (0.1 * h) * (0.1 * h);
        let energy_ceiling = runaway_energy_ceiling(&layout.particles, scene.fluid.gravity_m_s2);
        Simulation {
            particles: layout.particles,
            probe_list: scene.probe_list(),
            kernel_kind: settings.kernel,
            scheme: Scheme::of(&scene.numerics),
            c: Constants {
                dr,
                h,
                rho0: scene.fluid.density_kg_m3,
                nu: scene.fluid.kinematic_viscosity_m2_s,
                g: scene.fluid.gravity_m_s2,
                eta2,
                tank_length: layout.tank_length,
                wall_height: layout.wall_height,
                period: scene.tank.periodic.then_some(Period {
                    lx: layout.tank_length,
                    ly: layout.wall_height,
                }),
            },
            skin,
            dummy_rows: layout.dummy_rows,
            gate_speed: layout.gate_speed,
            gate_present,
            end_time: settings.end_time_s.unwrap_or(scene.end_time_s),
            lattice_neighbours: geometry::lattice_neighbours(K::SUPPORT * h / dr),
            air_diagonal: geometry::lattice_laplacian_diagonal::<K>(
                scene.fluid.density_kg_m3,
                dr,
                h,
                eta2,
            ),
            flat_surface_lift: geometry::flat_surface_lift::<K>(dr, h),
            t: 0.0,
            steps: 0,
            nb: Neighbourhood::default(),
            pp: PressureSolve::default(),
            work: SchemeWork::default(),
            team: Team::new(rayon::current_num_threads()),
            max_accel: scene.fluid.gravity_m_s2,
            energy_ceiling,
            times: PhaseTimes::default(),
            tally: Tallies::default(),
            keep_system: false,
            last_system: None,
            scene: scene.clone(),
            _kernel: std::marker::PhantomData,
        }
    }

    fn search_radius(&self) -> f64 {
        K::SUPPORT * self.c.h + self.skin
    }

    /// Run one stage, adding its wall time to the stage's account.
    #[inline(always)]
    fn timed<R>(&mut self, stage: Stage, f: impl FnOnce(&mut Self) -> R) -> R {
        let t0 = Instant::now();
        let r = f(self);
        self.times.add(stage, t0.elapsed().as_secs_f64());
        r
    }

    /// One projection step of length dt: the stages in order.
    pub fn step(&mut self, dt: f64) -> Result<StepRecord, RunFault> {
        let t_start = Instant::now();
        // At r^n (the last step's r^{n+1}).
        self.timed(Stage::Neighbours, Self::search_if_stale);
        self.timed(Stage::Density, Self::pairs_and_density);
        if self.scheme.shifting != Shifting::None && self.steps > 0 {
            self.timed(Stage::Shifting, |s| s.shift(dt));
        }
        self.timed(Stage::Predictor, |s| s.predictor(dt));
        // At r*.
        self.timed(Stage::Neighbours, Self::search_if_stale);
        self.timed(Stage::Density, Self::pairs_and_density);
        self.timed(Stage::FreeSurface, Self::mark_free_surface);
        if self.scheme.kernel_correction {
            self.timed(Stage::KernelCorrection, Self::renormalise);
        }
        self.timed(Stage::PpeSource, |s| s.ppe_source(dt));
        let a = self.timed(Stage::Assembly, Self::assemble);
        let report = self.timed(Stage::Solve, |s| s.solve(a))?;
        self.timed(Stage::Corrector, |s| s.corrector(dt));
        self.steps += 1;
        self.t += dt;
        self.timed(Stage::Checks, Self::check_and_remove)?;
        self.times.total_s += t_start.elapsed().as_secs_f64();
        Ok(StepRecord {
            step: self.steps,
            t_s: self.t,
            dt_s: dt,
            ppe_iterations: report.iterations,
            ppe_residual: report.relative_residual,
            ppe_converged: report.converged,
            ppe_unknowns: report.unknowns,
            free_surface_particles: self
                .particles
                .free_surface
                .iter()
                .zip(&self.particles.kind)
                .filter(|(f, k)| **f && **k == ParticleKind::Fluid)
                .count(),
            // Set by the loop, which knows whether dt was cut to land.
            dt_bound: DtBound::DtMax,
        })
    }

    /// Cell sort of every array, then candidate neighbours.
    fn sort_and_search(&mut self) {
        if let Some(period) = self.c.period {
            self.sort_and_search_periodic(period);
            return;
        }
        let radius = self.search_radius();
        let ps = &mut self.particles;
        let nb = &mut self.nb;
        nb.grid
            .sort(&self.team, &ps.x, &ps.y, radius, &mut nb.order);
        ps.permute(&nb.order, &mut nb.scratch);
        // A dummy needs no neighbours of its own: it copies its wall
        // particle's density and pressure and never moves with the fluid.
        let kind = &ps.kind;
        nb.grid.search(
            &self.team,
            &ps.x,
            &ps.y,
            radius,
            |i| kind[i] != ParticleKind::Dummy,
            &mut nb.candidates,
        );
        nb.x_search.clone_from(&ps.x);
        nb.y_search.clone_from(&ps.y);
    }

    /// The periodic box's sort and search: positions (and the step's start
    /// positions with them) are first brought back into the box.
    fn sort_and_search_periodic(&mut self, period: Period) {
        let radius = self.search_radius();
        let ps = &mut self.particles;
        for i in 0..ps.len() {
            let sx = period.lx * (ps.x[i] / period.lx).floor();
            let sy = period.ly * (ps.y[i] / period.ly).floor();
            if sx != 0.0 {
                ps.x[i] -= sx;
                ps.x_prev[i] -= sx;
            }
            if sy != 0.0 {
                ps.y[i] -= sy;
                ps.y_prev[i] -= sy;
            }
        }
        let nb = &mut self.nb;
        nb.grid
            .sort_periodic(&self.team, &ps.x, &ps.y, radius, period, &mut nb.order);
        ps.permute(&nb.order, &mut nb.scratch);
        nb.grid.search_periodic(
            &self.team,
            &ps.x,
            &ps.y,
            radius,
            period,
            |_| true,
            &mut nb.candidates,
        );
        nb.x_search.clone_from(&ps.x);
        nb.y_search.clone_from(&ps.y);
    }

    /// The lists of the last search serve while they hold (the particles
    /// keep that search's cell order meanwhile).
    fn search_if_stale(&mut self) {
        if !self.candidates_valid() {
            self.sort_and_search();
        }
    }

    /// Pairs at the current positions and summation density, eq. 10.
    fn pairs_and_density(&mut self) {
        let ps = &mut self.particles;
        pairs_and_density::<K>(
            &self.team,
            &ps.x,
            &ps.y,
            self.c.h,
            self.c.eta2,
            &ps.mass,
            &self.nb.candidates,
            self.c.period,
            &mut self.nb.pairs,
            &mut ps.rho,
        );
        density::copy_to_dummies(ps);
    }

    /// Particle shifting on the pairs at r^{n+1} of the last step.
    fn shift(&mut self, dt: f64) {
        let Shifting::Fickian {
            coefficient,
            velocity_scaled,
            surface_coefficient,
            max_dr,
            velocity_correction,
        } = self.scheme.shifting
        else {
            return;
        };
        if self.scheme.kernel_correction && velocity_correction {
            self.renormalise();
        } else {
            self.work.l.clear();
        }
        let tally = shifting::shift::<K>(
            &self.team,
            &self.c,
            if let (true, Some(surface)) = (velocity_scaled, surface_coefficient) {
                shifting::Diffusion::VelocityInside {
                    a: coefficient,
                    dt,
                    surface,
                }
            } else if velocity_scaled {
                shifting::Diffusion::Velocity { a: coefficient, dt }
            } else {
                shifting::Diffusion::Constant { a: coefficient }
            },
            max_dr,
            velocity_correction,
            &mut self.particles,
            &self.nb.pairs,
            &self.work.l,
            &mut self.work.shift,
        );
        self.tally.shift_largest = self.tally.shift_largest.max(tally.largest_m);
        self.tally.shift_capped += tally.capped;
    }

    /// Predictor, eq. 8 and 11-12. Walls and dummies are at rest; the gate
    /// moves at its lift speed.
    fn predictor(&mut self, dt: f64) {
        let ps = &mut self.particles;
        ps.x_prev.copy_from_slice(&ps.x);
        ps.y_prev.copy_from_slice(&ps.y);
        ps.vx_prev.copy_from_slice(&ps.vx);
        ps.vy_prev.copy_from_slice(&ps.vy);
        viscosity::predict_velocity(
            &self.team,
            &self.c,
            dt,
            &ps.kind,
            &ps.mass,
            &ps.rho,
            &ps.vx_prev,
            &ps.vy_prev,
            &self.nb.pairs,
            &mut ps.vx,
            &mut ps.vy,
        );
        let gate_speed = self.gate_speed;
        let mirror = &ps.mirror;
        for i in 0..ps.len() {
            match ps.kind[i] {
                ParticleKind::Fluid => {
                    ps.x[i] += ps.vx[i] * dt;
                    ps.y[i] += ps.vy[i] * dt;
                }
                ParticleKind::Gate => {
                    ps.vy[i] = gate_speed;
                    ps.y[i] += gate_speed * dt;
                }
                ParticleKind::Dummy if ps.kind[mirror[i] as usize] == ParticleKind::Gate => {
                    ps.vy[i] = gate_speed;
                    ps.y[i] += gate_speed * dt;
                }
                _ => {}
            }
        }
    }

    /// The candidate lists hold every pair within the kernel support while
    /// no particle has moved half the skin since the search: a pair outside
    /// the search radius then is still outside the support.
    fn candidates_valid(&self) -> bool {
        let ps = &self.particles;
        let nb = &self.nb;
        if nb.x_search.len() != ps.len() {
            return false; // no search yet
        }
        let mut d2: f64 = 0.0;
        for i in 0..ps.len() {
            let (dx, dy) = (ps.x[i] - nb.x_search[i], ps.y[i] - nb.y_search[i]);
            d2 = d2.max(dx * dx + dy * dy);
        }
        2.0 * d2.sqrt() <= self.skin
    }

    fn mark_free_surface(&mut self) {
        free_surface::mark(
            &self.team,
            self.scheme.free_surface,
            self.c.rho0,
            self.lattice_neighbours,
            &self.nb.pairs,
            self.c.period,
            &mut self.particles,
            &mut self.work.div_r,
        );
    }

    fn renormalise(&mut self) {
        self.tally.kernel_correction_fallbacks += kernel_correction::renormalise(
            &self.team,
            &self.particles,
            &self.nb.pairs,
            self.c.period,
            &mut self.work.l,
        );
    }

    /// The corrector's pressure gradient on the velocities (u -= dt grad p
    /// / rho, the scheme's form and surface rule).
    fn pressure_acceleration(&mut self, dt: f64) {
        pressure_gradient::correct_velocity(
            &self.team,
            self.scheme.pressure_gradient,
            self.scheme.air_ghost(),
            dt,
            &mut self.particles,
            &self.nb.pairs,
            if self.scheme.kernel_correction {
                &self.work.l
            } else {
                &[]
            },
            match self.scheme.free_surface_gradient {
                FreeSurfaceGradient::AsInterior => pressure_gradient::SurfaceGradient::AsInterior,
                FreeSurfaceGradient::LiftScaled => pressure_gradient::SurfaceGradient::LiftScaled {
                    lift: self.flat_surface_lift,
                },
            },
            &mut self.work.surface_velocity,
        );
    }

    /// The split source's density correction (Hu & Adams 2007): the
    /// displacement -dt^2 grad p_rho / rho, by the corrector's own gradient
    /// (the same form, surface rule and kernel correction) applied to the
    /// density pressure; the velocities are left as they were.
    fn density_displacement(&mut self, dt: f64) {
        let ps = &mut self.particles;
        let d = &mut self.work.displacement;
        d.0.clone_from(&ps.vx);
        d.1.clone_from(&ps.vy);
        std::mem::swap(&mut ps.p, &mut self.pp.density_pressure);
        self.pressure_acceleration(dt);
        let ps = &mut self.particles;
        std::mem::swap(&mut ps.p, &mut self.pp.density_pressure);
        let d = &mut self.work.displacement;
        for i in 0..ps.len() {
            // The gradient's change of velocity times dt, then u restored.
            let (ux, uy) = (d.0[i], d.1[i]);
            d.0[i] = (ps.vx[i] - ux) * dt;
            d.1[i] = (ps.vy[i] - uy) * dt;
            ps.vx[i] = ux;
            ps.vy[i] = uy;
        }
    }

    /// Corrector, eq. 6, 13, 15-16.
    fn corrector(&mut self, dt: f64) {
        let split = matches!(self.scheme.ppe_source, PpeSource::Split { .. });
        if split {
            self.density_displacement(dt);
        }
        self.pressure_acceleration(dt);
        // The pressure acceleration is implicit in the projection; only body
        // and viscous forces enter the force bound (feeding the pressure
        // term back would shrink dt, which raises the density-invariant
        // source ~ 1/dt^2, which raises the pressure: a runaway).
        let ps = &mut self.particles;
        let reflect = self.scene.numerics.wall_reflection && self.c.period.is_none();
        let (length, top) = (self.c.tank_length, self.c.wall_height);
        for i in 0..ps.len() {
            if ps.kind[i] == ParticleKind::Fluid {
                ps.x[i] = ps.x_prev[i] + 0.5 * (ps.vx_prev[i] + ps.vx[i]) * dt;
                ps.y[i] = ps.y_prev[i] + 0.5 * (ps.vy_prev[i] + ps.vy[i]) * dt;
                if split {
                    ps.x[i] += self.work.displacement.0[i];
                    ps.y[i] += self.work.displacement.1[i];
                }
                if reflect {
                    if let Some(d) = boundary::reflect_off_tank(ps, i, length, top) {
                        self.tally.wall_reflections += 1;
                        self.tally.max_wall_penetration = self.tally.max_wall_penetration.max(d);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    use crate::scene::SchemePreset;

    /// Experiment 1 (the paper's scene) at dr = 0.008 m, cubic spline.
    pub(super) fn experiment1_at_0_008() -> (Scene, RunSettings, Simulation<CubicSpline>) {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/koshizuka_oka_1996.toml"
        );
        let scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let settings = RunSettings {
            spacing_m: 0.008,
            kernel: KernelKind::Cubic,
            end_time_s: None,
        };
        let sim = Simulation::<CubicSpline>::new(&scene, &settings);
        (scene, settings, sim)
    }

    /// The corrected PPE Laplacian in a periodic box (Taylor-Green, L/dr
    /// 25, stabilised): without `pin_first_unknown` the first step's solve
    /// diverged (residual 3e29 with SSOR); now every step converges with
    /// each preconditioner (SSOR and Jacobi take more iterations than with
    /// eq. 7, AMG as many).
    #[test]
    fn the_corrected_laplacian_converges_on_the_periodic_ppe() {
        use crate::scene::PpePreconditioner;
        use crate::scheme::ppe_laplacian::PpeLaplacian;
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/taylor_green.toml"
        );
        let text = std::fs::read_to_string(path).unwrap();
        let settings = RunSettings {
            spacing_m: 0.04,
            kernel: KernelKind::Cubic,
            end_time_s: Some(0.1),
        };
        for pc in [
            PpePreconditioner::Ssor,
            PpePreconditioner::Jacobi,
            PpePreconditioner::Amg,
        ] {
            let mean_iterations = |laplacian: PpeLaplacian| {
                let mut scene: Scene = toml::from_str(&text).unwrap();
                scene.numerics.scheme = SchemePreset::Stabilised;
                scene.numerics.ppe_preconditioner = Some(pc);
                scene.numerics.ppe_laplacian = Some(laplacian);
                let out = crate::run(&scene, &settings, &mut crate::output::Quiet).unwrap();
                assert!(out.fault.is_none(), "{pc:?} {laplacian:?}: {:?}", out.fault);
                assert_eq!(out.steps.len(), 10, "{pc:?} {laplacian:?}");
                crate::test_support::assert_each_ppe_solve_converged(
                    &out.steps,
                    scene.numerics.ppe_tolerance,
                    None,
                    &format!("{pc:?} {laplacian:?}"),
                );
                out.steps
                    .iter()
                    .map(|st| st.ppe_iterations as f64)
                    .sum::<f64>()
                    / 10.0
            };
            let (eq7, corrected) = (
                mean_iterations(PpeLaplacian::ShaoLo),
                mean_iterations(PpeLaplacian::Corrected),
            );
            // Measured: 15.3 / 36.2 / 4.8 against 10.1 / 16.1 / 5.0.
            assert!(corrected <= 3.0 * eq7, "{pc:?}: {corrected} against {eq7}");
        }
    }

    /// The split source (Hu & Adams 2007) moves particles to correct the
    /// density and leaves the velocity to the divergence-free projection:
    /// after one step of the Taylor-Green box (L/dr 25) its velocities are
    /// the divergence-free source's bit for bit and its positions are not;
    /// after 150 steps its density drift is well below that source's.
    #[test]
    fn the_split_source_corrects_the_density_by_positions_only() {
        use crate::scheme::PpeSource;
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/taylor_green.toml"
        );
        let mut scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        scene.numerics.scheme = SchemePreset::Stabilised;
        let settings = RunSettings {
            spacing_m: 0.04,
            kernel: KernelKind::Cubic,
            end_time_s: None,
        };
        const STEPS: usize = 150;
        let mut runs = Vec::new();
        for source in [
            crate::scene::PpeSourceKind::DivergenceFree,
            crate::scene::PpeSourceKind::Split,
        ] {
            scene.numerics.ppe_source = Some(source);
            scene.numerics.ppe_relaxation = 0.2;
            let mut sim = Simulation::<CubicSpline>::new(&scene, &settings);
            let dt = sim.time_step();
            let first = sim.step(dt).unwrap();
            let after_one = (sim.particles.vx.clone(), sim.particles.x.clone());
            let mut iterations = first.ppe_iterations;
            for _ in 1..STEPS {
                let dt = sim.time_step();
                iterations += sim.step(dt).unwrap().ppe_iterations;
            }
            // The density's drift between 0.2 m cells (the particle-scale
            // scatter of a summation density is no density error).
            let rho0 = scene.fluid.density_kg_m3;
            let ps = &sim.particles;
            let mut cells = [(0.0, 0usize); 25];
            for i in 0..ps.len() {
                let cx = ((ps.x[i].rem_euclid(1.0) / 0.2) as usize).min(4);
                let cy = ((ps.y[i].rem_euclid(1.0) / 0.2) as usize).min(4);
                cells[5 * cy + cx].0 += ps.rho[i];
                cells[5 * cy + cx].1 += 1;
            }
            let rms = (cells
                .iter()
                .map(|(sum, n)| (sum / *n as f64 / rho0 - 1.0).powi(2))
                .sum::<f64>()
                / 25.0)
                .sqrt();
            runs.push((after_one, rms, iterations, sim.scheme.ppe_source));
        }
        let (df, split) = (&runs[0], &runs[1]);
        assert_eq!(split.3, PpeSource::Split { relaxation: 0.2 });
        assert_eq!(df.0 .0, split.0 .0, "the velocities after one step");
        assert_ne!(df.0 .1, split.0 .1, "the positions after one step");
        assert!(
            split.1 < 0.5 * df.1,
            "RMS density error of the cells after {STEPS} steps: split {:.3e}, divergence-free {:.3e}",
            split.1,
            df.1
        );
        // Two solves a step.
        assert!(split.2 > df.2 + STEPS, "{} against {}", split.2, df.2);
    }

    /// Each bound of the time-step rule is named when it is the smallest,
    /// and the value is that bound's formula (docs/method.md, "Fluid and time step").
    #[test]
    fn the_time_step_names_the_bound_that_set_it() {
        let (scene, settings, mut sim) = experiment1_at_0_008();
        let (h, n) = (sim.c.h, scene.numerics.clone());
        // At rest: 0.25 sqrt(h / g) = 7.8 ms and h^2 / 8 nu = 9 s exceed dt_max.
        assert_eq!(sim.time_step_and_bound(), (n.dt_max_s, DtBound::DtMax));
        let fluid = (0..sim.particles.len())
            .find(|&i| sim.particles.kind[i] == ParticleKind::Fluid)
            .unwrap();
        sim.particles.vx[fluid] = 10.0;
        let (dt, b) = sim.time_step_and_bound();
        assert_eq!(b, DtBound::Cfl);
        assert!((dt - n.cfl_number() * h / 10.0).abs() < 1e-15);
        sim.max_accel = 1e5;
        let (dt, b) = sim.time_step_and_bound();
        assert_eq!(b, DtBound::Force);
        assert!((dt - n.force_number * (h / 1e5).sqrt()).abs() < 1e-15);
        sim.c.nu = 1.0;
        let (dt, b) = sim.time_step_and_bound();
        assert_eq!(b, DtBound::Viscous);
        assert!((dt - n.viscous_number * h * h).abs() < 1e-15);
        // The paper preset has no gravity-wave bound; the stabilised one
        // bounds dt by 0.5 dr / sqrt(g H) (2.4 ms here, H = 0.292 m, below
        // the force bound's 7.8 ms; dt_max raised above both).
        assert_eq!(n.gravity_wave_bound(), None);
        sim.c.nu = scene.fluid.kinematic_viscosity_m2_s;
        sim.max_accel = sim.c.g;
        sim.particles.vx[fluid] = 0.0;
        sim.scene.numerics.scheme = SchemePreset::Stabilised;
        sim.scene.numerics.dt_max_s = 0.01;
        let (dt, b) = sim.time_step_and_bound();
        assert_eq!(b, DtBound::GravityWave);
        let wave = (scene.fluid.gravity_m_s2 * scene.column.height_m).sqrt();
        assert!((dt - 0.5 * sim.c.dr / wave).abs() < 1e-15, "{dt}");
        // 0 turns it off: the force bound is next.
        sim.scene.numerics.gravity_wave_number = Some(0.0);
        assert_eq!(sim.time_step_and_bound().1, DtBound::Force);
        // A run's step log names a bound for every step, and lands on its
        // sample times by shortened steps.
        let short = RunSettings {
            end_time_s: Some(0.02),
            ..settings
        };
        let out = run(&scene, &short, &mut Quiet).unwrap();
        let by = StepsByBound::of(&out.steps);
        assert_eq!(out.summary.steps_by_dt_bound, by);
        assert_eq!(by.total(), out.steps.len());
        assert!(by.dt_max > 0 && by.landing > 0, "{by:?}");
    }

    /// Interpolated sampling shortens no step but the last, writes every
    /// sample time the landing run writes, and each value lies between the
    /// probes of the two steps around it: the front of a dam break (which
    /// moves a few mm between samples) agrees with the landing run's to a
    /// small part of a spacing.
    #[test]
    fn interpolated_samples_need_no_landing_steps() {
        let (mut scene, settings, _) = experiment1_at_0_008();
        // Not a multiple of the steps' dt_max (1 ms): a landing run cuts
        // about every fourth step short.
        scene.probes.sample_interval_s = 0.0037;
        let short = RunSettings {
            end_time_s: Some(0.1),
            ..settings
        };
        let landed = run(&scene, &short, &mut Quiet).unwrap();
        scene.numerics.sampling = Some(Sampling::Interpolate);
        let interpolated = run(&scene, &short, &mut Quiet).unwrap();
        assert!(landed.summary.steps_by_dt_bound.landing > 5);
        // Only the approach to the end time (its last two steps) lands.
        let last_only = interpolated.steps[..interpolated.steps.len() - 2]
            .iter()
            .all(|s| s.dt_bound != DtBound::Landing);
        assert!(last_only, "{:?}", interpolated.summary.steps_by_dt_bound);
        assert!(interpolated.steps.len() < landed.steps.len());
        assert_eq!(landed.samples.len(), 28);
        assert_eq!(interpolated.samples.len(), landed.samples.len());
        let front = landed
            .probe_names
            .iter()
            .position(|n| n == "front_x_m")
            .unwrap();
        let dr = 0.008;
        let mut worst: f64 = 0.0;
        for (a, b) in landed.samples.iter().zip(&interpolated.samples) {
            assert_eq!(a.t_s, b.t_s);
            worst = worst.max((a.values[front] - b.values[front]).abs());
        }
        assert!(worst < 0.25 * dr, "largest front difference {worst} m");
    }

    #[test]
    fn a_sample_between_two_steps_is_linear_in_time() {
        let a = Sample {
            t_s: 1.0,
            values: vec![0.0, 2.0, f64::NAN],
        };
        let b = Sample {
            t_s: 2.0,
            values: vec![1.0, -2.0, 3.0],
        };
        let m = a.towards(&b, 0.25);
        assert_eq!(m.t_s, 1.25);
        assert_eq!(m.values[..2], [0.25, 1.0]);
        assert!(m.values[2].is_nan());
        assert_eq!(a.towards(&b, 1.0).values[..2], b.values[..2]);
    }

    /// Candidate lists reused across steps still hold every pair within the
    /// kernel support, checked against brute force after every step of a
    /// dam break (where the fastest particle moves a CFL's worth a step).
    #[test]
    fn reused_candidate_lists_hold_every_pair_within_the_support() {
        let (_, _, sim) = experiment1_at_0_008();
        reused_lists_hold_every_pair(sim, 30);
        // The stabilised preset's narrow skin: fewer steps reuse a search,
        // and those that do still hold every pair.
        let (mut scene, settings, _) = experiment1_at_0_008();
        scene.numerics.neighbour_skin_h = Some(0.2);
        reused_lists_hold_every_pair(Simulation::<CubicSpline>::new(&scene, &settings), 10);
    }

    /// The pairs and densities at the start are the same (by particle id)
    /// whatever the skin: the skin changes the candidates, not the pairs.
    #[test]
    fn the_skin_changes_the_candidates_not_the_pairs() {
        let by_id = |skin: f64| {
            let (mut scene, settings, _) = experiment1_at_0_008();
            scene.numerics.neighbour_skin_h = Some(skin);
            let mut sim = Simulation::<CubicSpline>::new(&scene, &settings);
            sim.sort_and_search();
            sim.pairs_and_density();
            let ps = &sim.particles;
            let candidates: usize = sim.nb.candidates.iter().map(Vec::len).sum();
            let mut pairs: Vec<(u32, u32)> = Vec::new();
            let mut rho: Vec<(u32, f64)> = Vec::new();
            for i in 0..ps.len() {
                rho.push((ps.id[i], ps.rho[i]));
                for pr in &sim.nb.pairs[i] {
                    pairs.push((ps.id[i], ps.id[pr.j as usize]));
                }
            }
            pairs.sort_unstable();
            rho.sort_by_key(|r| r.0);
            (pairs, rho, candidates)
        };
        let (p_wide, rho_wide, c_wide) = by_id(0.88);
        let (p_narrow, rho_narrow, c_narrow) = by_id(0.2);
        assert_eq!(p_wide, p_narrow);
        assert!(p_wide.len() > 10_000);
        for (a, b) in rho_wide.iter().zip(&rho_narrow) {
            assert_eq!(a.0, b.0);
            assert!(
                (a.1 - b.1).abs() <= 1e-12 * a.1,
                "particle {}: {} vs {}",
                a.0,
                a.1,
                b.1
            );
        }
        assert!(
            c_narrow * 3 < c_wide * 2,
            "candidates {c_narrow} at 0.2 h against {c_wide} at 0.88 h"
        );
    }

    fn reused_lists_hold_every_pair(mut sim: Simulation<CubicSpline>, at_least: usize) {
        sim.sort_and_search();
        let support2 = (CubicSpline::SUPPORT * sim.c.h).powi(2);
        let (mut reused, mut checked) = (0, 0);
        for _ in 0..150 {
            let dt = sim.time_step();
            sim.step(dt).unwrap();
            if !sim.candidates_valid() {
                continue;
            }
            reused += 1;
            let ps = &sim.particles;
            for i in 0..ps.len() {
                if ps.kind[i] == ParticleKind::Dummy {
                    continue;
                }
                for j in 0..ps.len() {
                    let d2 = (ps.x[i] - ps.x[j]).powi(2) + (ps.y[i] - ps.y[j]).powi(2);
                    if j != i && d2 < support2 {
                        checked += 1;
                        assert!(
                            sim.nb.candidates[i].contains(&(j as u32)),
                            "step {}: pair ({i}, {j}) at {:.3} h is not a candidate",
                            sim.steps,
                            d2.sqrt() / sim.c.h
                        );
                    }
                }
            }
        }
        assert!(
            reused >= at_least,
            "lists valid after only {reused} of 150 steps"
        );
        assert!(checked > 100_000, "{checked} pairs checked");
    }
}

#[cfg(test)]
mod gate_tests {
    use super::*;

    /// The clear gate is removed by default and kept with
    /// `numerics.drop_clear_gate = false`; until the removal both runs are
    /// the same computation, bit for bit.
    #[test]
    fn a_clear_gate_is_removed_unless_the_scene_keeps_it() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/cruchaga_2007.toml"
        );
        let mut scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        let settings = RunSettings {
            spacing_m: 0.008,
            kernel: KernelKind::Cubic,
            end_time_s: Some(0.4),
        };
        let dropped = run(&scene, &settings, &mut crate::Quiet).unwrap();
        scene.numerics.drop_clear_gate = false;
        let kept = run(&scene, &settings, &mut crate::Quiet).unwrap();
        let at = dropped
            .summary
            .gate_dropped_at_s
            .expect("the gate clears by 0.4 s");
        assert_eq!(kept.summary.gate_dropped_at_s, None);
        assert!(kept.summary.particles.gate > 0);
        let before: Vec<_> = dropped.samples.iter().filter(|s| s.t_s < at).collect();
        assert!(
            before.len() >= 5,
            "{} samples before the drop at {at} s",
            before.len()
        );
        for (a, b) in before.iter().zip(&kept.samples) {
            assert_eq!(a.t_s.to_bits(), b.t_s.to_bits());
            assert_eq!(a.values, b.values, "t = {} s", a.t_s);
        }
    }

    /// The runaway bound is twice the scene's energy at the start: for a
    /// column at rest, rho g W H^2 (its potential energy rho g W H^2 / 2,
    /// doubled); one fluid particle given a little more than that kinetic
    /// energy faults the next check, naming it, and a little less does not.
    #[test]
    fn a_runaway_kinetic_energy_faults_the_run() {
        let (scene, _, mut sim) = super::tests::experiment1_at_0_008();
        let (w, h) = (scene.column.width_m, scene.column.height_m);
        let expected = scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * w * h * h;
        let ceiling = sim.energy_ceiling;
        assert!(
            (ceiling / expected - 1.0).abs() < 0.02,
            "ceiling {ceiling} J/m, rho g W H^2 = {expected} J/m"
        );
        sim.sort_and_search();
        assert!(sim.check_and_remove().is_ok());
        let i = (0..sim.particles.len())
            .find(|&i| sim.particles.kind[i] == ParticleKind::Fluid)
            .unwrap();
        let mass = sim.particles.mass[i];
        let speed_at = |factor: f64| (2.0 * factor * ceiling / mass).sqrt();
        sim.particles.vx[i] = speed_at(0.99);
        assert!(sim.check_and_remove().is_ok());
        sim.particles.vx[i] = speed_at(1.01);
        let fault = sim.check_and_remove().unwrap_err();
        assert!(fault.cause.starts_with("runaway"), "{}", fault.cause);
        assert_eq!(fault.particle, Some(sim.particles.id[i]));
    }

    /// With no gravity the bound is twice the flow's kinetic energy at the
    /// start (Taylor-Green: rho U^2 L^2 / 4 in a box of side L, doubled).
    #[test]
    fn the_runaway_bound_of_a_flow_without_gravity_is_its_kinetic_energy() {
        let path = concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/taylor_green.toml"
        );
        let scene: Scene = toml::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
        assert_eq!(scene.fluid.gravity_m_s2, 0.0);
        let settings = RunSettings {
            spacing_m: 0.02,
            kernel: KernelKind::Cubic,
            end_time_s: None,
        };
        let sim = Simulation::<CubicSpline>::new(&scene, &settings);
        let ps = &sim.particles;
        let kinetic: f64 = (0..ps.len())
            .filter(|&i| ps.kind[i] == ParticleKind::Fluid)
            .map(|i| 0.5 * ps.mass[i] * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i]))
            .sum();
        let (l, u) = (scene.tank.length_m, 1.0);
        let analytic = scene.fluid.density_kg_m3 * u * u * l * l / 4.0;
        assert!(
            (kinetic / analytic - 1.0).abs() < 0.01,
            "{kinetic} against {analytic}"
        );
        assert!((sim.energy_ceiling / (2.0 * kinetic) - 1.0).abs() < 1e-12);
    }
}
