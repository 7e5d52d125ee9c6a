//! A run: the entry point `run`, the step loop (time step, landing on
//! sample and snapshot times or interpolating between steps), the probes
//! and the summary.

use super::Simulation;
use crate::kernel::{CubicSpline, Kernel, KernelKind, QuarticSpline, QuinticSpline, WendlandC2};
use crate::output::*;
use crate::particles::ParticleKind;
use crate::probes::{self, Probe};
use crate::scene::{Sampling, Scene, SceneError};

/// Run one case to its end time (or until a fault, recorded in the output).
/// Errors are problems of the input, found before any step is taken.
pub fn run(
    scene: &Scene,
    settings: &RunSettings,
    observer: &mut dyn Observer,
) -> Result<RunOutput, Vec<SceneError>> {
    scene.validate()?;
    scene
        .validate_spacing(settings.spacing_m)
        .map_err(|e| vec![e])?;
    if let Some(t) = settings.end_time_s {
        if !(t.is_finite() && t > 0.0 && t <= 100.0) {
            return Err(vec![SceneError {
                field: "end_time".into(),
                message: format!("is {t}; allowed: 0 < end time <= 100 s"),
            }]);
        }
    }
    Ok(match settings.kernel {
        KernelKind::Cubic => Simulation::<CubicSpline>::new(scene, settings).run(observer),
        KernelKind::Beta => Simulation::<QuarticSpline>::new(scene, settings).run(observer),
        KernelKind::Quintic => Simulation::<QuinticSpline>::new(scene, settings).run(observer),
        KernelKind::Wendland => Simulation::<WendlandC2>::new(scene, settings).run(observer),
    })
}

impl<K: Kernel> Simulation<K> {
    fn sample(&mut self) -> Sample {
        let ps = &self.particles;
        let body = probes::main_body(
            &ps.kind,
            &ps.x,
            &ps.y,
            &self.nb.candidates,
            self.c.dr,
            self.c.period,
        );
        // Kinetic and potential energy come from one pass, made only if asked.
        let mut energy: Option<(f64, f64)> = None;
        let mut energies = || {
            *energy.get_or_insert_with(|| {
                let (mut kinetic, mut potential) = (0.0, 0.0);
                for i in 0..ps.len() {
                    if ps.kind[i] == ParticleKind::Fluid {
                        kinetic += 0.5 * ps.mass[i] * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i]);
                        potential += ps.mass[i] * self.c.g * ps.y[i];
                    }
                }
                (kinetic, potential)
            })
        };
        let values = self
            .probe_list
            .iter()
            .map(|probe| match probe {
                Probe::Front => probes::front(&ps.x, &body, self.c.dr),
                Probe::Gauge { x_m } => probes::height_at(&ps.x, &ps.y, &body, *x_m, self.c.dr),
                Probe::LeftWallHeight => probes::height_at(&ps.x, &ps.y, &body, 0.0, self.c.dr),
                Probe::Pressure { x_m, y_m, .. } => probes::pressure_at(
                    self.kernel_kind,
                    self.c.h,
                    &ps.kind,
                    &ps.x,
                    &ps.y,
                    &ps.mass,
                    &ps.rho,
                    &ps.p,
                    *x_m,
                    *y_m,
                ),
                Probe::KineticEnergy => energies().0,
                Probe::PotentialEnergy => energies().1,
            })
            .collect();
        Sample {
            t_s: self.t + self.scene.numerics.time_shift_s,
            values,
        }
    }

    pub fn snapshot(&self) -> Snapshot {
        let ps = &self.particles;
        Snapshot {
            t_s: self.t,
            id: ps.id.clone(),
            kind: ps.kind.clone(),
            x: ps.x.clone(),
            y: ps.y.clone(),
            vx: ps.vx.clone(),
            vy: ps.vy.clone(),
            pressure: ps.p.clone(),
            density: ps.rho.clone(),
            free_surface: ps.free_surface.clone(),
        }
    }

    fn counts(&self) -> ParticleCounts {
        let ps = &self.particles;
        ParticleCounts {
            fluid: ps.count(ParticleKind::Fluid),
            wall: ps.count(ParticleKind::Wall),
            dummy: ps.count(ParticleKind::Dummy),
            gate: ps.count(ParticleKind::Gate),
            total: ps.len(),
        }
    }

    /// Step to the end time, sampling probes and writing snapshots on the way.
    pub fn run(mut self, observer: &mut dyn Observer) -> RunOutput {
        let initial_counts = self.counts();
        let interval = self.scene.probes.sample_interval_s;
        let end = self.end_time;
        let n_samples = (end / interval + 1e-9).floor() as usize;
        let mut snap_times: Vec<f64> = self
            .scene
            .snapshots
            .times_s
            .iter()
            .copied()
            .filter(|t| *t <= end)
            .collect();
        snap_times.sort_by(f64::total_cmp);
        let mut next_sample = 0usize;
        let mut next_snap = 0usize;
        let mut samples = Vec::new();
        let mut steps = Vec::new();
        let mut fault = None;
        // The lists the probes need exist from the first sort on.
        self.sort_and_search();
        loop {
            let eps = 1e-9 * interval;
            while next_sample <= n_samples && (next_sample as f64 * interval) <= self.t + eps {
                let mut s = self.sample();
                // The sample's own time (a landing step ends on it exactly).
                s.t_s = next_sample as f64 * interval + self.scene.numerics.time_shift_s;
                observer.on_sample(&s);
                samples.push(s);
                next_sample += 1;
            }
            while next_snap < snap_times.len() && snap_times[next_snap] <= self.t + eps {
                observer.on_snapshot(&self.snapshot());
                next_snap += 1;
            }
            if self.t >= end - eps {
                break;
            }
            let (dt_rule, mut bound) = self.time_step_and_bound();
            if dt_rule < self.scene.numerics.dt_min_s {
                fault = Some(self.dt_collapse_fault(dt_rule));
                break;
            }
            // Land exactly on the end time and, when landing, on the next
            // sample and snapshot time.
            let land = self.scheme.sampling == Sampling::Land;
            let mut target = end;
            if land && next_sample <= n_samples {
                target = target.min(next_sample as f64 * interval);
            }
            if land && next_snap < snap_times.len() {
                target = target.min(snap_times[next_snap]);
            }
            let remaining = target - self.t;
            let mut dt = dt_rule;
            let mut landing = false;
            if remaining <= dt * (1.0 + 1e-9) {
                // Cut short to land (not when the rule's dt lands by itself).
                if remaining < dt * (1.0 - 1e-9) {
                    bound = DtBound::Landing;
                }
                dt = remaining;
                landing = true;
            } else if remaining < 2.0 * dt {
                dt = 0.5 * remaining;
                bound = DtBound::Landing;
            }
            // Sample times strictly inside this step are interpolated
            // between the probes at its two ends.
            let t_before = self.t;
            let inside = |k: usize| k <= n_samples && (k as f64 * interval) < t_before + dt - eps;
            let before = (!land && inside(next_sample)).then(|| self.sample());
            match self.step(dt) {
                Ok(mut rec) => {
                    rec.dt_bound = bound;
                    if landing {
                        self.t = target;
                    }
                    observer.on_step(&rec, end);
                    steps.push(rec);
                    if let Some(before) = before {
                        let after = self.sample();
                        while next_sample <= n_samples
                            && (next_sample as f64 * interval) < self.t - eps
                        {
                            let w =
                                (next_sample as f64 * interval - t_before) / (self.t - t_before);
                            let mut s = before.towards(&after, w);
                            // the time the landing run would have written
                            s.t_s =
                                next_sample as f64 * interval + self.scene.numerics.time_shift_s;
                            observer.on_sample(&s);
                            samples.push(s);
                            next_sample += 1;
                        }
                    }
                }
                Err(f) => {
                    fault = Some(f);
                    break;
                }
            }
        }
        self.finish(initial_counts, end, samples, steps, fault)
    }

    /// The fault of a time step below `numerics.dt_min_s`, naming the
    /// fastest fluid particle.
    fn dt_collapse_fault(&self, dt_rule: f64) -> RunFault {
        let (fastest, speed) = self.fastest_fluid_particle();
        self.fault(
            fastest.map(|i| self.particles.id[i]),
            format!(
                "time step collapsed to {dt_rule:.3e} s, below the floor numerics.dt_min_s = {:.3e} s \
                 (fastest particle: {speed:.3e} m/s at ({:.4}, {:.4}) m)",
                self.scene.numerics.dt_min_s,
                fastest.map_or(f64::NAN, |i| self.particles.x[i]),
                fastest.map_or(f64::NAN, |i| self.particles.y[i]),
            ),
        )
    }

    /// The run's output: the summary, samples, step log and fault.
    fn finish(
        self,
        initial_counts: ParticleCounts,
        end: f64,
        samples: Vec<Sample>,
        steps: Vec<StepRecord>,
        fault: Option<RunFault>,
    ) -> RunOutput {
        let summary = Summary {
            scene: self.scene.name.clone(),
            kernel: self.kernel_kind,
            spacing_m: self.c.dr,
            h_m: self.c.h,
            end_time_s: end,
            t_reached_s: self.t,
            particles: initial_counts,
            steps: self.steps,
            dt_s: Stat::of(steps.iter().map(|s| s.dt_s)),
            steps_by_dt_bound: StepsByBound::of(&steps),
            ppe_iterations: Stat::of(steps.iter().map(|s| s.ppe_iterations as f64)),
            ppe_worst_residual: steps.iter().map(|s| s.ppe_residual).fold(0.0, f64::max),
            ppe_unconverged_steps: steps.iter().filter(|s| !s.ppe_converged).count(),
            particles_left_tank: self.tally.left_tank,
            mass_left_tank_kg_per_m: self.tally.mass_left,
            gate_dropped_at_s: self.tally.gate_dropped_at,
            wall_reflections: self.tally.wall_reflections,
            max_wall_penetration_m: self.tally.max_wall_penetration,
            wall_time: self.times,
            scheme: self.scheme,
            kernel_correction_fallbacks: self.tally.kernel_correction_fallbacks,
            shift_largest_m: self.tally.shift_largest,
            shift_capped: self.tally.shift_capped,
            ppe_amg_setups: self.tally.amg_setups,
            ppe_amg_reuses: self.tally.amg_reuses,
            threads: self.team.threads(),
            solver_version: crate::SOLVER_VERSION.to_string(),
        };
        RunOutput {
            probe_names: self.probe_list.iter().map(Probe::name).collect(),
            samples,
            steps,
            summary,
            fault,
        }
    }
}
