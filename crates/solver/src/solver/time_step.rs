//! The time-step rule: CFL, viscous, force and gravity-wave bounds.

use super::Simulation;
use crate::kernel::Kernel;
use crate::output::DtBound;
use crate::particles::ParticleKind;

impl<K: Kernel> Simulation<K> {
    /// The time step for the next step: CFL, viscous and force bounds.
    pub fn time_step(&self) -> f64 {
        self.time_step_and_bound().0
    }

    /// The time step of the rule and the bound that set it (the smallest;
    /// on a tie the first of dt_max, CFL, viscous, force).
    pub fn time_step_and_bound(&self) -> (f64, DtBound) {
        let ps = &self.particles;
        let mut umax2: f64 = self.gate_speed * self.gate_speed;
        for i in 0..ps.len() {
            if ps.kind[i] == ParticleKind::Fluid {
                umax2 = umax2.max(ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i]);
            }
        }
        let n = &self.scene.numerics;
        let h = self.c.h;
        let (mut dt, mut bound) = (n.dt_max_s, DtBound::DtMax);
        let mut bound_by = |candidate: f64, b: DtBound| {
            if candidate < dt {
                (dt, bound) = (candidate, b);
            }
        };
        if umax2 > 0.0 {
            bound_by(n.cfl_number() * h / umax2.sqrt(), DtBound::Cfl);
        }
        if self.c.nu > 0.0 {
            bound_by(n.viscous_number * h * h / self.c.nu, DtBound::Viscous);
        }
        let a = self.max_accel.max(self.c.g);
        if a > 0.0 {
            bound_by(n.force_number * (h / a).sqrt(), DtBound::Force);
        }
        if let Some(c) = n.gravity_wave_bound() {
            let wave = (self.c.g * self.scene.column.height_m).sqrt();
            bound_by(c * self.c.dr / wave, DtBound::GravityWave);
        }
        (dt, bound)
    }

    pub(super) fn fastest_fluid_particle(&self) -> (Option<usize>, f64) {
        let ps = &self.particles;
        let mut best = (None, 0.0);
        for i in 0..ps.len() {
            if ps.kind[i] == ParticleKind::Fluid {
                let u = ps.vx[i].hypot(ps.vy[i]);
                if u > best.1 {
                    best = (Some(i), u);
                }
            }
        }
        best
    }
}
