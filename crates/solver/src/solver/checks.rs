//! The checks after each step: faults, water leaving the tank, the gate.

use super::Simulation;
use crate::kernel::Kernel;
use crate::output::RunFault;
use crate::particles::ParticleKind;
use crate::scene::Outflow;

impl<K: Kernel> Simulation<K> {
    pub(super) fn fault(&self, particle: Option<u32>, cause: String) -> RunFault {
        RunFault {
            step: self.steps,
            t_s: self.t,
            particle,
            cause,
        }
    }

    /// NaN/Inf, a runaway kinetic energy, wall crossings and water leaving
    /// the tank, every step; then the gate, once clear.
    pub(super) fn check_and_remove(&mut self) -> Result<(), RunFault> {
        let ps = &self.particles;
        let dr = self.c.dr;
        let outer = (self.dummy_rows as f64 + 0.5) * dr;
        let mut leaving = Vec::new();
        let mut kinetic = 0.0;
        for i in 0..ps.len() {
            let vals = [ps.x[i], ps.y[i], ps.vx[i], ps.vy[i], ps.p[i], ps.rho[i]];
            if vals.iter().any(|v| !v.is_finite()) {
                let names = ["x", "y", "vx", "vy", "pressure", "density"];
                let which = names
                    .iter()
                    .zip(vals)
                    .filter(|(_, v)| !v.is_finite())
                    .map(|(n, _)| *n)
                    .collect::<Vec<_>>()
                    .join(", ");
                return Err(self.fault(
                    Some(ps.id[i]),
                    format!("non-finite {which} on a {} particle", ps.kind[i].name()),
                ));
            }
            if ps.kind[i] != ParticleKind::Fluid {
                continue;
            }
            kinetic += 0.5 * ps.mass[i] * (ps.vx[i] * ps.vx[i] + ps.vy[i] * ps.vy[i]);
            if self.c.period.is_some() {
                continue;
            }
            let (x, y) = (ps.x[i], ps.y[i]);
            let outside = x < -outer || x > self.c.tank_length + outer || y < -outer;
            if outside {
                leaving.push(i);
                continue;
            }
            // Past a side wall row near its top: water overtopping the wall,
            // which leaves the tank. Lower down, or through the bottom row:
            // a particle that crossed a wall, a fault.
            // A particle that has passed the whole wall row (its outer edge,
            // one spacing behind the face) has crossed the wall.
            let beyond_side = x < -dr || x > self.c.tank_length + dr;
            if beyond_side && y >= self.c.wall_height - 2.0 * dr {
                leaving.push(i);
                continue;
            }
            if beyond_side || y < -dr {
                return Err(self.fault(
                    Some(ps.id[i]),
                    format!(
                        "fluid particle crossed the wall row at ({x:.5}, {y:.5}) m \
                         (tank 0 .. {:.4} m, bottom at 0)",
                        self.c.tank_length
                    ),
                ));
            }
        }
        if kinetic > self.energy_ceiling {
            let (fastest, speed) = self.fastest_fluid_particle();
            return Err(self.fault(
                fastest.map(|i| ps.id[i]),
                format!(
                    "runaway: the fluid's kinetic energy {kinetic:.3e} J/m is more than {} times \
                     its energy at the start ({:.3e} J/m; fastest particle {speed:.3e} m/s)",
                    super::RUNAWAY_ENERGY_FACTOR,
                    self.energy_ceiling / super::RUNAWAY_ENERGY_FACTOR
                ),
            ));
        }
        if !leaving.is_empty() {
            if self.scene.tank.outflow == Outflow::Error {
                let i = leaving[0];
                return Err(self.fault(
                    Some(ps.id[i]),
                    format!(
                        "water left the tank at ({:.5}, {:.5}) m and the scene's tank.outflow is \"error\"",
                        ps.x[i], ps.y[i]
                    ),
                ));
            }
            let mut drop = vec![false; ps.len()];
            for &i in &leaving {
                drop[i] = true;
                self.tally.mass_left += ps.mass[i];
            }
            self.tally.left_tank += leaving.len();
            self.particles.retain(&drop);
            // Index-based lists are stale now; rebuilt at the next step.
            self.sort_and_search();
        }
        if self.gate_present && self.scene.numerics.drop_clear_gate {
            self.drop_gate_if_clear();
        }
        Ok(())
    }

    /// Drop the gate (and its dummies) once no fluid particle is within the
    /// kernel support of any gate particle.
    fn drop_gate_if_clear(&mut self) {
        let ps = &self.particles;
        let reach2 = (K::SUPPORT * self.c.h).powi(2);
        let gates: Vec<usize> = (0..ps.len())
            .filter(|&i| ps.kind[i] == ParticleKind::Gate)
            .collect();
        let touching = gates.iter().any(|&g| {
            self.nb.candidates[g].iter().any(|&j| {
                let j = j as usize;
                ps.kind[j] == ParticleKind::Fluid
                    && (ps.x[g] - ps.x[j]).powi(2) + (ps.y[g] - ps.y[j]).powi(2) < reach2
            })
        });
        if touching {
            return;
        }
        let drop: Vec<bool> = (0..ps.len())
            .map(|i| {
                ps.kind[i] == ParticleKind::Gate
                    || (ps.kind[i] == ParticleKind::Dummy
                        && ps.kind[ps.mirror[i] as usize] == ParticleKind::Gate)
            })
            .collect();
        self.particles.retain(&drop);
        self.gate_present = false;
        self.tally.gate_dropped_at = Some(self.t);
        self.sort_and_search();
    }
}
