//! A scene: tank, water column, gate, obstacles, probes, fluid constants and
//! numerical settings, as plain data. Scene files (TOML) are read by the
//! `isph-io` crate; the solver only sees this struct.
//!
//! The numerical settings (`Numerics`, its enums and defaults) are in
//! `numerics`, the checks of a scene's values (`Scene::validate`,
//! `SceneError`) in `validate`; both are re-exported here.

use serde::{Deserialize, Serialize};

mod numerics;
mod validate;

pub use crate::probes::gauge_name;
pub use numerics::{
    AmgReuse, FreeSurfaceGradient, FreeSurfaceKind, FreeSurfacePressure, Numerics,
    PpePreconditioner, PpeSourceKind, PressureGradientKind, Sampling, SchemePreset, ShiftingKind,
    WallSourceKind, PAPER_CFL, STABILISED_CFL, STABILISED_GRAVITY_WAVE,
};
pub use validate::SceneError;

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Scene {
    /// Short identifier used in reports and file names.
    pub name: String,
    #[serde(default)]
    pub description: String,
    /// Physical end time of a run (s).
    pub end_time_s: f64,
    pub tank: Tank,
    pub column: Column,
    #[serde(default)]
    pub gate: Gate,
    #[serde(default)]
    pub obstacles: Vec<Obstacle>,
    #[serde(default)]
    pub fluid: Fluid,
    #[serde(default)]
    pub probes: Probes,
    #[serde(default)]
    pub snapshots: Snapshots,
    #[serde(default)]
    pub numerics: Numerics,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Tank {
    /// Inner length (m): the left wall face at x = 0, the right at x = length.
    pub length_m: f64,
    /// Wall height (m), measured from the bottom face y = 0.
    pub height_m: f64,
    /// What happens to water that leaves the tank over its walls.
    #[serde(default)]
    pub outflow: Outflow,
    /// Periodic in x and y: no walls, the box `length_m` x `height_m` is
    /// one period each way (neighbours across the seams; no free surface;
    /// the pressure level is fixed by a zero mean). The column must fill
    /// the box, and the box must hold a whole number of spacings each way.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub periodic: bool,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum Outflow {
    /// Remove the particle and count it (and its mass) in the summary.
    #[default]
    Remove,
    /// Stop the run with an error naming the particle.
    Error,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Column {
    pub width_m: f64,
    pub height_m: f64,
    /// Left edge of the column (m); 0 puts it against the left wall.
    #[serde(default)]
    pub x0_m: f64,
    /// Shape of the column's top (default flat at `height_m`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface: Option<Surface>,
    /// Initial velocity (and pressure) field (default: at rest, p = 0).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub velocity: Option<InitialVelocity>,
}

/// The top of the water column: flat at `height_m`, or
/// y = height_m + amplitude_m cos(2 pi (x - x0_m) / wavelength_m). A
/// lattice column holds the sites whose centre is below the profile, so
/// its top is the profile to within half a spacing.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Surface {
    Flat,
    Cosine { amplitude_m: f64, wavelength_m: f64 },
}

impl Surface {
    /// Height of the top at x (m), for a column of mean height `height`
    /// whose left edge is `x0`.
    pub fn top(&self, height: f64, x0: f64, x: f64) -> f64 {
        match self {
            Surface::Flat => height,
            Surface::Cosine {
                amplitude_m,
                wavelength_m,
            } => {
                height + amplitude_m * (2.0 * std::f64::consts::PI * (x - x0) / wavelength_m).cos()
            }
        }
    }
}

/// Initial velocity field of the fluid.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum InitialVelocity {
    /// At rest.
    Rest,
    /// The Taylor-Green vortex at t = 0, k = 2 pi / wavelength_m:
    /// u = -U cos(k x) sin(k y), v = U sin(k x) cos(k y),
    /// p = -rho U^2 / 4 (cos(2 k x) + cos(2 k y)).
    TaylorGreen { speed_m_s: f64, wavelength_m: f64 },
}

impl InitialVelocity {
    /// (u, v, p) at (x, y) and time t of the exact solution (decaying with
    /// the kinematic viscosity nu; at rest: zeros).
    pub fn exact(&self, x: f64, y: f64, t: f64, nu: f64, rho: f64) -> (f64, f64, f64) {
        match self {
            InitialVelocity::Rest => (0.0, 0.0, 0.0),
            InitialVelocity::TaylorGreen {
                speed_m_s,
                wavelength_m,
            } => {
                let k = 2.0 * std::f64::consts::PI / wavelength_m;
                let f = (-2.0 * nu * k * k * t).exp();
                let u = -speed_m_s * (k * x).cos() * (k * y).sin() * f;
                let v = speed_m_s * (k * x).sin() * (k * y).cos() * f;
                let p = -rho * speed_m_s * speed_m_s / 4.0
                    * ((2.0 * k * x).cos() + (2.0 * k * y).cos())
                    * f
                    * f;
                (u, v, p)
            }
        }
    }
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Gate {
    pub kind: GateKind,
    /// Lift speed (m/s), for `kind = "lifted"`.
    #[serde(default)]
    pub speed_m_s: Option<f64>,
    /// Height of the gate plate (m); default: the column height plus 4 spacings.
    #[serde(default)]
    pub height_m: Option<f64>,
}

#[derive(Clone, Copy, Debug, Default, Serialize, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum GateKind {
    /// No gate at all.
    #[default]
    None,
    /// The gate vanishes at t = 0 (experiment 1).
    Instant,
    /// A plate of gate particles at the column's right face lifted at a
    /// constant speed (experiment 2).
    Lifted,
}

/// A solid rectangle of wall particles standing on the bottom or anywhere in
/// the tank.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    pub x0_m: f64,
    pub y0_m: f64,
    pub width_m: f64,
    pub height_m: f64,
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Fluid {
    #[serde(default = "default_rho0")]
    pub density_kg_m3: f64,
    #[serde(default = "default_nu")]
    pub kinematic_viscosity_m2_s: f64,
    #[serde(default = "default_g")]
    pub gravity_m_s2: f64,
}

fn default_rho0() -> f64 {
    1000.0
}
fn default_nu() -> f64 {
    1e-6
}
fn default_g() -> f64 {
    9.81
}

impl Default for Fluid {
    fn default() -> Self {
        Fluid {
            density_kg_m3: default_rho0(),
            kinematic_viscosity_m2_s: default_nu(),
            gravity_m_s2: default_g(),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Probes {
    /// Interval between samples of every probe (s).
    #[serde(default = "default_sample_interval")]
    pub sample_interval_s: f64,
    /// Surge front: leading edge of the connected water body (`front_x_m`).
    #[serde(default = "yes")]
    pub front: bool,
    /// Residual water height at the left wall (`left_wall_height_m`).
    #[serde(default = "yes")]
    pub left_wall_height: bool,
    /// Mechanical energy of the fluid per metre of span (J/m):
    /// `kinetic_energy_j_per_m`, `potential_energy_j_per_m` (above y = 0).
    #[serde(default)]
    pub energy: bool,
    /// Water height at these x positions (`gauge_x0.300_height_m`).
    #[serde(default)]
    pub gauges_x_m: Vec<f64>,
    /// Pressure sensors (`pressure_<name>_pa`).
    #[serde(default)]
    pub pressure: Vec<PressureSensor>,
}

fn default_sample_interval() -> f64 {
    0.005
}
fn yes() -> bool {
    true
}

impl Default for Probes {
    fn default() -> Self {
        Probes {
            sample_interval_s: default_sample_interval(),
            front: true,
            left_wall_height: true,
            energy: false,
            gauges_x_m: Vec::new(),
            pressure: Vec::new(),
        }
    }
}

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureSensor {
    pub name: String,
    pub x_m: f64,
    pub y_m: f64,
}

#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Snapshots {
    /// Physical times at which the particle state is written (s).
    #[serde(default)]
    pub times_s: Vec<f64>,
}

impl Scene {
    /// Every probe column of the time series, in order: the one list that
    /// names the columns and computes the values.
    pub fn probe_list(&self) -> Vec<crate::probes::Probe> {
        use crate::probes::Probe;
        let p = &self.probes;
        let mut v = Vec::new();
        if p.front {
            v.push(Probe::Front);
        }
        v.extend(p.gauges_x_m.iter().map(|&x_m| Probe::Gauge { x_m }));
        if p.left_wall_height {
            v.push(Probe::LeftWallHeight);
        }
        v.extend(p.pressure.iter().map(|s| Probe::Pressure {
            name: s.name.clone(),
            x_m: s.x_m,
            y_m: s.y_m,
        }));
        if p.energy {
            v.push(Probe::KineticEnergy);
            v.push(Probe::PotentialEnergy);
        }
        v
    }

    /// Name of every probe column in the time series, in order.
    pub fn probe_names(&self) -> Vec<String> {
        self.probe_list().iter().map(|p| p.name()).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    pub(super) fn base() -> Scene {
        toml::from_str(
            r#"
            name = "t"
            end_time_s = 1.0
            [tank]
            length_m = 0.584
            height_m = 0.3
            [column]
            width_m = 0.146
            height_m = 0.292
            [probes]
            gauges_x_m = [0.3]
            "#,
        )
        .unwrap()
    }

    #[test]
    fn defaults_are_the_papers() {
        let s = base();
        assert_eq!(s.fluid.density_kg_m3, 1000.0);
        assert_eq!(s.fluid.kinematic_viscosity_m2_s, 1e-6);
        assert_eq!(s.numerics.h_over_dr, 1.2);
        assert_eq!(s.numerics.free_surface_beta, 0.98);
        assert!(s.validate().is_ok());
        assert_eq!(
            s.probe_names(),
            ["front_x_m", "gauge_x0.300_height_m", "left_wall_height_m"]
        );
    }
}
