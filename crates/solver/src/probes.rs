//! Probes evaluated at sample times only.
//!
//! * Surge front: the largest x reached by the main water body, plus half a
//!   spacing (a particle stands for a dr x dr square, so the initial front is
//!   exactly the column's face). The main body is the largest connected set
//!   of fluid particles, two particles being connected when closer than
//!   1.5 dr; droplets and jets that have broken away are not in it.
//! * Water height at a gauge x: the top of the main body over the strip
//!   |x - x_g| <= dr, plus half a spacing; 0 when the strip is dry.
//! * Left-wall height: the same at the first particle column, x_g = 0.
//! * Pressure at a point: Shepard-normalised kernel interpolation over the
//!   fluid, wall and gate particles within the support (the PPE unknowns).
//!   Wall particles are included because a wall sensor sits on the wall
//!   face, half a spacing from both rows: fluid alone would measure half a
//!   spacing of hydrostatic head too little.

use crate::kernel::KernelKind;
use crate::particles::ParticleKind;

/// One column of the time series: what it measures. `Scene::probe_list` lists
/// them once, in column order; the column names (`Scene::probe_names`) and
/// the values of a sample (`Simulation::sample`) are both read off that
/// list, so a new probe cannot put its value under another's name.
#[derive(Clone, Debug, PartialEq)]
pub enum Probe {
    /// The surge front of the main body (m).
    Front,
    /// The water height at a gauge x (m).
    Gauge { x_m: f64 },
    /// The water height at the left wall (m).
    LeftWallHeight,
    /// The pressure at a sensor (Pa).
    Pressure { name: String, x_m: f64, y_m: f64 },
    /// The fluid's kinetic energy per metre of depth (J/m).
    KineticEnergy,
    /// The fluid's potential energy per metre of depth (J/m).
    PotentialEnergy,
}

impl Probe {
    /// The column name in `timeseries.csv`.
    pub fn name(&self) -> String {
        match self {
            Probe::Front => "front_x_m".to_string(),
            Probe::Gauge { x_m } => gauge_name(*x_m),
            Probe::LeftWallHeight => "left_wall_height_m".to_string(),
            Probe::Pressure { name, .. } => format!("pressure_{name}_pa"),
            Probe::KineticEnergy => "kinetic_energy_j_per_m".to_string(),
            Probe::PotentialEnergy => "potential_energy_j_per_m".to_string(),
        }
    }
}

/// Column name of a gauge probe.
pub fn gauge_name(x_m: f64) -> String {
    format!("gauge_x{x_m:.3}_height_m")
}

/// Union-find with path halving.
struct Components {
    parent: Vec<u32>,
    size: Vec<u32>,
}

impl Components {
    fn new(n: usize) -> Self {
        Components {
            parent: (0..n as u32).collect(),
            size: vec![1; n],
        }
    }
    fn find(&mut self, mut a: u32) -> u32 {
        while self.parent[a as usize] != a {
            let g = self.parent[self.parent[a as usize] as usize];
            self.parent[a as usize] = g;
            a = g;
        }
        a
    }
    fn union(&mut self, a: u32, b: u32) {
        let (mut ra, mut rb) = (self.find(a), self.find(b));
        if ra == rb {
            return;
        }
        if self.size[ra as usize] < self.size[rb as usize] {
            std::mem::swap(&mut ra, &mut rb);
        }
        self.parent[rb as usize] = ra;
        self.size[ra as usize] += self.size[rb as usize];
    }
}

/// Flags the fluid particles of the main water body.
pub fn main_body(
    kind: &[ParticleKind],
    x: &[f64],
    y: &[f64],
    candidates: &[Vec<u32>],
    dr: f64,
    period: Option<crate::neighbours::Period>,
) -> Vec<bool> {
    let n = x.len();
    let mut comp = Components::new(n);
    let link2 = (1.5 * dr) * (1.5 * dr);
    for i in 0..n {
        if kind[i] != ParticleKind::Fluid {
            continue;
        }
        for &j in &candidates[i] {
            let j = j as usize;
            if j > i && kind[j] == ParticleKind::Fluid {
                let (dx, dy) = crate::neighbours::separation(period, x[i] - x[j], y[i] - y[j]);
                if dx * dx + dy * dy < link2 {
                    comp.union(i as u32, j as u32);
                }
            }
        }
    }
    // Largest component; ties broken by the smallest root particle id so that
    // the choice is deterministic.
    let mut best: Option<(u32, u32)> = None;
    for i in 0..n {
        if kind[i] == ParticleKind::Fluid {
            let r = comp.find(i as u32);
            let s = comp.size[r as usize];
            if best.is_none_or(|(bs, br)| s > bs || (s == bs && r < br)) {
                best = Some((s, r));
            }
        }
    }
    let mut flags = vec![false; n];
    if let Some((_, root)) = best {
        for (i, f) in flags.iter_mut().enumerate() {
            *f = kind[i] == ParticleKind::Fluid && comp.find(i as u32) == root;
        }
    }
    flags
}

/// Leading edge of the main body (m).
pub fn front(x: &[f64], body: &[bool], dr: f64) -> f64 {
    let mut xmax = f64::NEG_INFINITY;
    for i in 0..x.len() {
        if body[i] {
            xmax = xmax.max(x[i]);
        }
    }
    if xmax.is_finite() {
        xmax + 0.5 * dr
    } else {
        0.0
    }
}

/// Water height of the main body at x_gauge (m).
pub fn height_at(x: &[f64], y: &[f64], body: &[bool], x_gauge: f64, dr: f64) -> f64 {
    let mut top = f64::NEG_INFINITY;
    for i in 0..x.len() {
        if body[i] && (x[i] - x_gauge).abs() <= dr {
            top = top.max(y[i]);
        }
    }
    if top.is_finite() {
        (top + 0.5 * dr).max(0.0)
    } else {
        0.0
    }
}

/// Shepard-interpolated pressure at (px, py) (Pa).
#[allow(clippy::too_many_arguments)]
pub fn pressure_at(
    kernel: KernelKind,
    h: f64,
    kind: &[ParticleKind],
    x: &[f64],
    y: &[f64],
    mass: &[f64],
    rho: &[f64],
    p: &[f64],
    px: f64,
    py: f64,
) -> f64 {
    let support = kernel.support() * h;
    let (mut num, mut den) = (0.0, 0.0);
    for i in 0..x.len() {
        if kind[i] == ParticleKind::Dummy {
            continue;
        }
        let (dx, dy) = (x[i] - px, y[i] - py);
        let r2 = dx * dx + dy * dy;
        if r2 < support * support {
            let v = mass[i] / rho[i] * kernel.w(r2.sqrt(), h);
            num += v * p[i];
            den += v;
        }
    }
    if den > 0.0 {
        num / den
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_detached_droplet_is_not_the_front() {
        let dr = 0.01;
        let mut kind = Vec::new();
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for j in 0..5 {
            for i in 0..10 {
                kind.push(ParticleKind::Fluid);
                x.push((i as f64 + 0.5) * dr);
                y.push((j as f64 + 0.5) * dr);
            }
        }
        // A droplet 3 spacings ahead of the body, a wall particle further.
        kind.push(ParticleKind::Fluid);
        x.push(0.135);
        y.push(0.005);
        kind.push(ParticleKind::Wall);
        x.push(0.3);
        y.push(0.0);
        let n = x.len();
        let candidates: Vec<Vec<u32>> = (0..n)
            .map(|i| (0..n as u32).filter(|&j| j as usize != i).collect())
            .collect();
        let body = main_body(&kind, &x, &y, &candidates, dr, None);
        assert_eq!(body.iter().filter(|b| **b).count(), 50);
        assert!((front(&x, &body, dr) - 0.1).abs() < 1e-12);
        assert!((height_at(&x, &y, &body, 0.05, dr) - 0.05).abs() < 1e-12);
        assert_eq!(height_at(&x, &y, &body, 0.2, dr), 0.0, "dry gauge");
    }

    #[test]
    fn pressure_interpolation_reproduces_a_linear_field() {
        // Shepard interpolation is exact for constants and, on a symmetric
        // lattice around the point, for linear fields.
        let dr = 0.01;
        let h = 1.2 * dr;
        let (mut kind, mut x, mut y, mut p) = (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for j in -6..6 {
            for i in -6..6 {
                let (xi, yi) = ((i as f64 + 0.5) * dr, (j as f64 + 0.5) * dr);
                kind.push(ParticleKind::Fluid);
                x.push(xi);
                y.push(yi);
                p.push(1000.0 + 9810.0 * yi + 50.0 * xi);
            }
        }
        let n = x.len();
        let mass = vec![0.1; n];
        let rho = vec![1000.0; n];
        let v = pressure_at(
            KernelKind::Cubic,
            h,
            &kind,
            &x,
            &y,
            &mass,
            &rho,
            &p,
            0.0,
            0.0,
        );
        assert!((v - 1000.0).abs() < 1e-9, "{v}");
    }
}
