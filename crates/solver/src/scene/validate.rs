//! Checks of a scene's values: `Scene::validate` (the scene alone, one
//! function per section, every problem collected in order) and
//! `Scene::validate_spacing` (what needs the particle spacing).

use super::{GateKind, InitialVelocity, Scene, Surface};

/// One problem in a scene: the dotted path of the field and what is allowed.
#[derive(Clone, Debug, PartialEq)]
pub struct SceneError {
    pub field: String,
    pub message: String,
}

impl std::fmt::Display for SceneError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "field `{}`: {}", self.field, self.message)
    }
}

/// A finite positive value.
fn pos(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

impl Scene {
    /// Physical checks of the scene itself (no spacing needed).
    pub fn validate(&self) -> Result<(), Vec<SceneError>> {
        let mut errs = Vec::new();
        let mut need = |ok: bool, field: &str, msg: String| {
            if !ok {
                errs.push(SceneError {
                    field: field.to_string(),
                    message: msg,
                });
            }
        };
        self.check_run(&mut need);
        self.check_tank(&mut need);
        self.check_column(&mut need);
        self.check_periodic_box(&mut need);
        self.check_gate(&mut need);
        self.check_obstacles(&mut need);
        self.check_fluid(&mut need);
        self.check_probes(&mut need);
        self.check_snapshots(&mut need);
        self.check_numerics(&mut need);
        if errs.is_empty() {
            Ok(())
        } else {
            Err(errs)
        }
    }

    /// The scene's name and end time.
    fn check_run(&self, need: &mut impl FnMut(bool, &str, String)) {
        need(
            !self.name.trim().is_empty(),
            "name",
            "must be a non-empty string".into(),
        );
        need(
            pos(self.end_time_s) && self.end_time_s <= 100.0,
            "end_time_s",
            format!("is {}; allowed: 0 < end_time_s <= 100", self.end_time_s),
        );
    }

    /// The tank's size.
    fn check_tank(&self, need: &mut impl FnMut(bool, &str, String)) {
        let t = &self.tank;
        need(
            pos(t.length_m) && t.length_m <= 100.0,
            "tank.length_m",
            format!("is {}; allowed: 0 < length_m <= 100", t.length_m),
        );
        need(
            pos(t.height_m) && t.height_m <= 100.0,
            "tank.height_m",
            format!("is {}; allowed: 0 < height_m <= 100", t.height_m),
        );
    }

    /// The water column: its size and place, its surface and initial velocity.
    fn check_column(&self, need: &mut impl FnMut(bool, &str, String)) {
        let t = &self.tank;
        let c = &self.column;
        need(
            pos(c.width_m),
            "column.width_m",
            format!("is {}; allowed: > 0", c.width_m),
        );
        need(
            pos(c.height_m),
            "column.height_m",
            format!("is {}; allowed: > 0", c.height_m),
        );
        need(
            c.x0_m.is_finite() && c.x0_m >= 0.0 && c.x0_m + c.width_m <= t.length_m + 1e-12,
            "column.x0_m",
            format!(
                "column spans x = {} .. {} m; allowed: inside the tank, 0 .. {} m",
                c.x0_m,
                c.x0_m + c.width_m,
                t.length_m
            ),
        );
        need(
            c.height_m <= t.height_m + 1e-12,
            "column.height_m",
            format!(
                "is {} m; allowed: at most the tank height {} m",
                c.height_m, t.height_m
            ),
        );
        if let Some(Surface::Cosine {
            amplitude_m,
            wavelength_m,
        }) = &c.surface
        {
            need(
                amplitude_m.is_finite() && *amplitude_m >= 0.0 && *amplitude_m < c.height_m,
                "column.surface.amplitude_m",
                format!(
                    "is {amplitude_m}; allowed: 0 <= amplitude_m < column.height_m = {}",
                    c.height_m
                ),
            );
            need(
                pos(*wavelength_m),
                "column.surface.wavelength_m",
                format!("is {wavelength_m}; allowed: > 0"),
            );
            need(
                c.height_m + amplitude_m <= t.height_m + 1e-12,
                "column.surface.amplitude_m",
                format!(
                    "the crest, {} m, is above the tank height {} m",
                    c.height_m + amplitude_m,
                    t.height_m
                ),
            );
        }
        if let Some(InitialVelocity::TaylorGreen {
            speed_m_s,
            wavelength_m,
        }) = &c.velocity
        {
            need(
                speed_m_s.is_finite() && speed_m_s.abs() <= 100.0,
                "column.velocity.speed_m_s",
                format!("is {speed_m_s}; allowed: |speed_m_s| <= 100"),
            );
            need(
                pos(*wavelength_m),
                "column.velocity.wavelength_m",
                format!("is {wavelength_m}; allowed: > 0"),
            );
        }
    }

    /// A periodic box: filled by the column, no gate, no obstacles.
    fn check_periodic_box(&self, need: &mut impl FnMut(bool, &str, String)) {
        let (t, c) = (&self.tank, &self.column);
        if t.periodic {
            let fills = c.x0_m == 0.0
                && (c.width_m - t.length_m).abs() < 1e-12
                && (c.height_m - t.height_m).abs() < 1e-12
                && matches!(c.surface, None | Some(Surface::Flat));
            need(
                fills,
                "tank.periodic",
                "a periodic box must be filled by a flat column: column.x0_m = 0, \
                 column.width_m = tank.length_m, column.height_m = tank.height_m"
                    .into(),
            );
            need(
                self.gate.kind == GateKind::None && self.obstacles.is_empty(),
                "tank.periodic",
                "a periodic box has no gate and no obstacles".into(),
            );
        }
    }

    /// The gate: a speed for a lifted one only, a positive plate height.
    fn check_gate(&self, need: &mut impl FnMut(bool, &str, String)) {
        let (t, c) = (&self.tank, &self.column);
        match self.gate.kind {
            GateKind::Lifted => {
                let s = self.gate.speed_m_s.unwrap_or(f64::NAN);
                need(
                    pos(s) && s <= 100.0,
                    "gate.speed_m_s",
                    format!(
                        "is {:?}; a lifted gate needs 0 < speed_m_s <= 100",
                        self.gate.speed_m_s
                    ),
                );
                need(
                    c.x0_m + c.width_m < t.length_m,
                    "gate.kind",
                    "a lifted gate stands at the column's right face, which must be inside the tank"
                        .into(),
                );
            }
            GateKind::None | GateKind::Instant => need(
                self.gate.speed_m_s.is_none(),
                "gate.speed_m_s",
                "only a gate of kind \"lifted\" has a speed".into(),
            ),
        }
        if let Some(hg) = self.gate.height_m {
            need(pos(hg), "gate.height_m", format!("is {hg}; allowed: > 0"));
        }
    }

    /// Each obstacle: positive size, inside the tank, clear of the column.
    fn check_obstacles(&self, need: &mut impl FnMut(bool, &str, String)) {
        let (t, c) = (&self.tank, &self.column);
        for (k, o) in self.obstacles.iter().enumerate() {
            let f = |n: &str| format!("obstacles[{k}].{n}");
            need(
                pos(o.width_m),
                &f("width_m"),
                format!("is {}; allowed: > 0", o.width_m),
            );
            need(
                pos(o.height_m),
                &f("height_m"),
                format!("is {}; allowed: > 0", o.height_m),
            );
            need(
                o.x0_m >= 0.0 && o.x0_m + o.width_m <= t.length_m && o.y0_m >= 0.0,
                &f("x0_m"),
                format!(
                    "obstacle spans x = {} .. {} m, y from {} m; allowed: inside the tank",
                    o.x0_m,
                    o.x0_m + o.width_m,
                    o.y0_m
                ),
            );
            let overlap = o.x0_m < c.x0_m + c.width_m
                && o.x0_m + o.width_m > c.x0_m
                && o.y0_m < c.height_m
                && o.y0_m + o.height_m > 0.0;
            need(
                !overlap,
                &f("x0_m"),
                "obstacle overlaps the water column; allowed: disjoint bodies".into(),
            );
        }
    }

    /// The fluid's constants.
    fn check_fluid(&self, need: &mut impl FnMut(bool, &str, String)) {
        let f = &self.fluid;
        need(
            pos(f.density_kg_m3),
            "fluid.density_kg_m3",
            format!("is {}; allowed: > 0", f.density_kg_m3),
        );
        need(
            f.kinematic_viscosity_m2_s.is_finite() && f.kinematic_viscosity_m2_s >= 0.0,
            "fluid.kinematic_viscosity_m2_s",
            format!("is {}; allowed: >= 0", f.kinematic_viscosity_m2_s),
        );
        need(
            f.gravity_m_s2.is_finite() && f.gravity_m_s2 >= 0.0,
            "fluid.gravity_m_s2",
            format!("is {}; allowed: >= 0 (pointing down)", f.gravity_m_s2),
        );
    }

    /// The sample interval, the gauges and the pressure sensors.
    fn check_probes(&self, need: &mut impl FnMut(bool, &str, String)) {
        let t = &self.tank;
        let p = &self.probes;
        need(
            pos(p.sample_interval_s) && p.sample_interval_s <= self.end_time_s.max(0.0),
            "probes.sample_interval_s",
            format!(
                "is {}; allowed: 0 < sample_interval_s <= end_time_s",
                p.sample_interval_s
            ),
        );
        for (k, x) in p.gauges_x_m.iter().enumerate() {
            need(
                x.is_finite() && *x >= 0.0 && *x <= t.length_m,
                &format!("probes.gauges_x_m[{k}]"),
                format!("is {x} m; allowed: inside the tank, 0 .. {} m", t.length_m),
            );
        }
        let mut seen = std::collections::HashSet::new();
        for (k, s) in p.pressure.iter().enumerate() {
            need(
                s.x_m >= 0.0 && s.x_m <= t.length_m && s.y_m >= 0.0 && s.y_m <= t.height_m,
                &format!("probes.pressure[{k}]"),
                format!(
                    "sensor at ({}, {}) m; allowed: inside the tank, 0 .. {} by 0 .. {} m",
                    s.x_m, s.y_m, t.length_m, t.height_m
                ),
            );
            need(
                !s.name.is_empty()
                    && s.name
                        .chars()
                        .all(|ch| ch.is_ascii_alphanumeric() || ch == '_' || ch == '.'),
                &format!("probes.pressure[{k}].name"),
                format!("is '{}'; allowed: letters, digits, '_' and '.'", s.name),
            );
            need(
                seen.insert(s.name.clone()),
                &format!("probes.pressure[{k}].name"),
                format!("'{}' is used twice; names must be unique", s.name),
            );
        }
    }

    /// The snapshot times.
    fn check_snapshots(&self, need: &mut impl FnMut(bool, &str, String)) {
        for (k, ts) in self.snapshots.times_s.iter().enumerate() {
            need(
                ts.is_finite() && *ts >= 0.0 && *ts <= self.end_time_s,
                &format!("snapshots.times_s[{k}]"),
                format!("is {ts}; allowed: 0 .. end_time_s = {}", self.end_time_s),
            );
        }
    }

    /// The numerical settings.
    fn check_numerics(&self, need: &mut impl FnMut(bool, &str, String)) {
        let n = &self.numerics;
        need(
            n.h_over_dr.is_finite() && n.h_over_dr >= 0.8 && n.h_over_dr <= 2.5,
            "numerics.h_over_dr",
            format!("is {}; allowed: 0.8 ..= 2.5", n.h_over_dr),
        );
        need(
            n.free_surface_beta > 0.5 && n.free_surface_beta < 1.0,
            "numerics.free_surface_beta",
            format!("is {}; allowed: 0.5 < beta < 1", n.free_surface_beta),
        );
        need(
            n.cfl_number() > 0.0 && n.cfl_number() <= 1.0,
            "numerics.cfl",
            format!("is {}; allowed: 0 < cfl <= 1", n.cfl_number()),
        );
        need(
            n.neighbour_skin().is_finite() && n.neighbour_skin() > 0.0 && n.neighbour_skin() <= 5.0,
            "numerics.neighbour_skin_h",
            format!("is {}; allowed: 0 < skin <= 5 (in h)", n.neighbour_skin()),
        );
        need(
            n.viscous_number > 0.0 && n.viscous_number <= 1.0,
            "numerics.viscous_number",
            format!("is {}; allowed: 0 < viscous_number <= 1", n.viscous_number),
        );
        need(
            n.force_number > 0.0 && n.force_number <= 1.0,
            "numerics.force_number",
            format!("is {}; allowed: 0 < force_number <= 1", n.force_number),
        );
        if let Some(c) = n.gravity_wave_number {
            need(
                (0.0..=1.0).contains(&c),
                "numerics.gravity_wave_number",
                format!("is {c}; allowed: 0 <= gravity_wave_number <= 1 (0: no such bound)"),
            );
        }
        need(
            pos(n.dt_max_s) && pos(n.dt_min_s) && n.dt_min_s < n.dt_max_s,
            "numerics.dt_min_s",
            format!(
                "dt_min_s = {}, dt_max_s = {}; allowed: 0 < dt_min_s < dt_max_s",
                n.dt_min_s, n.dt_max_s
            ),
        );
        need(
            n.ppe_tolerance > 0.0 && n.ppe_tolerance < 1.0,
            "numerics.ppe_tolerance",
            format!("is {}; allowed: 0 < ppe_tolerance < 1", n.ppe_tolerance),
        );
        need(
            n.ppe_max_iterations >= 1,
            "numerics.ppe_max_iterations",
            "allowed: >= 1".into(),
        );
        need(
            n.ppe_amg_reuse_steps >= 1,
            "numerics.ppe_amg_reuse_steps",
            "allowed: >= 1 (1: a new AMG hierarchy every step)".into(),
        );
        need(
            n.ppe_ssor_omega > 0.0 && n.ppe_ssor_omega < 2.0,
            "numerics.ppe_ssor_omega",
            format!("is {}; allowed: 0 < ppe_ssor_omega < 2", n.ppe_ssor_omega),
        );
        need(
            n.time_shift_s.is_finite() && n.time_shift_s.abs() < self.end_time_s.max(0.0) + 1.0,
            "numerics.time_shift_s",
            format!(
                "is {}; allowed: |shift| below end_time_s + 1 s",
                n.time_shift_s
            ),
        );
        need(
            n.free_surface_divergence > 0.5 && n.free_surface_divergence < 2.0,
            "numerics.free_surface_divergence",
            format!(
                "is {}; allowed: 0.5 < threshold < 2 (2 inside a full support)",
                n.free_surface_divergence
            ),
        );
        need(
            n.ppe_relaxation >= 0.0 && n.ppe_relaxation <= 1.0,
            "numerics.ppe_relaxation",
            format!("is {}; allowed: 0 ..= 1", n.ppe_relaxation),
        );
        if let Some(a) = n.shifting_coefficient {
            need(
                (0.0..=10.0).contains(&a),
                "numerics.shifting_coefficient",
                format!("is {a}; allowed: 0 ..= 10"),
            );
        }
        if let Some(a) = n.shifting_surface_coefficient {
            need(
                (0.0..=1.0).contains(&a),
                "numerics.shifting_surface_coefficient",
                format!("is {a}; allowed: 0 ..= 1"),
            );
        }
        if let Some(cap) = n.shifting_max_dr {
            need(
                cap > 0.0 && cap <= 0.5,
                "numerics.shifting_max_dr",
                format!("is {cap}; allowed: 0 < cap <= 0.5 spacings"),
            );
        }
        need(
            n.periodic_pressure_level_pa.is_finite()
                && (n.periodic_pressure_level_pa == 0.0 || self.tank.periodic),
            "numerics.periodic_pressure_level_pa",
            format!(
                "is {}; allowed: a finite pressure, and only with tank.periodic = true",
                n.periodic_pressure_level_pa
            ),
        );
    }

    /// Checks that need the particle spacing.
    pub fn validate_spacing(&self, spacing_m: f64) -> Result<(), SceneError> {
        let bad = |message: String| SceneError {
            field: "spacing".into(),
            message,
        };
        if !(spacing_m.is_finite() && spacing_m > 0.0) {
            return Err(bad(format!(
                "is {spacing_m}; allowed: a positive length in m"
            )));
        }
        let c = &self.column;
        let min_side = c.width_m.min(c.height_m);
        if spacing_m > min_side / 4.0 {
            return Err(bad(format!(
                "{spacing_m} m is too coarse for a {} x {} m column; allowed: at most {:.6} m \
                 (4 particles across its smaller side)",
                c.width_m,
                c.height_m,
                min_side / 4.0
            )));
        }
        if self.tank.periodic {
            for (what, side) in [
                ("length_m", self.tank.length_m),
                ("height_m", self.tank.height_m),
            ] {
                let n = side / spacing_m;
                if (n - n.round()).abs() > 1e-6 * n.max(1.0) || n.round() < 8.0 {
                    return Err(bad(format!(
                        "{spacing_m} m does not divide the periodic box's {what} = {side} m into a \
                         whole number (at least 8) of spacings"
                    )));
                }
            }
        }
        let cells = (self.tank.length_m / spacing_m) * (self.tank.height_m / spacing_m);
        if cells > 2.0e7 {
            return Err(bad(format!(
                "{spacing_m} m gives {cells:.3e} lattice sites in the tank; allowed: at most 2e7 \
                 (choose a spacing of at least {:.2e} m)",
                (self.tank.length_m * self.tank.height_m / 2.0e7).sqrt()
            )));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use crate::scene::tests::base;

    #[test]
    fn bad_values_name_their_field() {
        let mut s = base();
        s.end_time_s = -1.0;
        s.numerics.cfl = Some(1.5);
        s.probes.gauges_x_m = vec![0.9];
        s.numerics.ppe_amg_reuse_steps = 0;
        let errs = s.validate().unwrap_err();
        let fields: Vec<_> = errs.iter().map(|e| e.field.as_str()).collect();
        assert!(fields.contains(&"end_time_s"));
        assert!(fields.contains(&"numerics.cfl"));
        assert!(fields.contains(&"numerics.ppe_amg_reuse_steps"));
        assert!(fields.contains(&"probes.gauges_x_m[0]"));
    }

    #[test]
    fn spacing_checks() {
        let s = base();
        assert!(s.validate_spacing(0.003).is_ok());
        assert!(s.validate_spacing(0.0).is_err());
        assert!(s.validate_spacing(-0.01).is_err());
        assert!(s
            .validate_spacing(0.05)
            .unwrap_err()
            .message
            .contains("too coarse"));
        assert!(s
            .validate_spacing(1e-6)
            .unwrap_err()
            .message
            .contains("lattice sites"));
    }
}
