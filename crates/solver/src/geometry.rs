//! Builds the initial particle set of a scene on a square lattice of spacing
//! dr: the water column, the tank walls (one row of wall particles and rows
//! of dummies behind, paper Fig. 3), obstacles and the gate.
//!
//! Wall faces sit half a spacing from the wall row, so the fluid lattice
//! ((i + 1/2) dr, (j + 1/2) dr) fills the tank exactly: the left wall face is
//! x = 0, the bottom face y = 0, the right face x = nx dr.

use crate::kernel::Kernel;
use crate::particles::{ParticleKind, Particles};
use crate::scene::{GateKind, Scene, Surface};

/// The particle set and the lattice facts the solver needs.
pub struct Layout {
    pub particles: Particles,
    pub spacing: f64,
    /// Inner tank length on the lattice (m): round(length / dr) dr.
    pub tank_length: f64,
    pub wall_height: f64,
    /// Gate plate x face and lift speed, for a lifted gate.
    pub gate_speed: f64,
    /// Rows of dummies behind each wall row.
    pub dummy_rows: usize,
}

/// Dummy rows so that a wall particle sees a full kernel support below it:
/// two (the paper's), three for kernels reaching farther than 3 dr.
pub fn dummy_rows(support_over_dr: f64) -> usize {
    let needed = (support_over_dr - 1e-9).floor() as usize;
    needed.max(2)
}

/// Particle mass from the lattice, eq. 9: m = rho0 / sum_j W(r_i - r_j),
/// evaluated on the unbounded lattice so that every particle gets the same
/// mass. Evaluated over each particle's actual neighbours it would give
/// free-surface particles rho = rho0 and defeat the free-surface test
/// (eq. 17), and it would make the PPE matrix needlessly unsymmetric.
pub fn lattice_mass<K: Kernel>(rho0: f64, dr: f64, h: f64) -> f64 {
    let reach = (K::SUPPORT * h / dr).ceil() as i64 + 1;
    let mut sum = 0.0;
    for a in -reach..=reach {
        for b in -reach..=reach {
            let r = ((a * a + b * b) as f64).sqrt() * dr;
            sum += K::w(r, h);
        }
    }
    rho0 / sum
}

/// The diagonal of the PPE row (paper eq. 7, rows times -1) of a particle
/// inside a full square lattice of spacing `dr` at rest (rho = rho0, the
/// lattice mass): sum_j 8 m / (2 rho0)^2 (-r_ij . grad W_ij) / (r^2 + eta2).
/// An air-ghost free-surface row keeps the share of it that no particle
/// fills (`pressure_poisson`).
pub fn lattice_laplacian_diagonal<K: Kernel>(rho0: f64, dr: f64, h: f64, eta2: f64) -> f64 {
    let m = lattice_mass::<K>(rho0, dr, h);
    let reach = (K::SUPPORT * h / dr).ceil() as i64 + 1;
    let mut sum = 0.0;
    for a in -reach..=reach {
        for b in -reach..=reach {
            let r2 = ((a * a + b * b) as f64) * dr * dr;
            if (a, b) == (0, 0) || r2 >= (K::SUPPORT * h).powi(2) {
                continue;
            }
            let (_, f) = K::w_and_gradient_factor(r2.sqrt(), 1.0 / h, K::alpha(h));
            sum += -8.0 * m * (r2 * f / (r2 + eta2)) / (4.0 * rho0 * rho0);
        }
    }
    sum
}

/// The lift of the symmetric pressure gradient (paper eq. 15) on the p = 0
/// top row of a flat, hydrostatic, semi-infinite square lattice, over rho0 g:
/// sum_j m p_j / rho_j^2 dW/dy with p_j = rho0 g (y_0 - y_j) and the
/// summation densities of the truncated lattice. A full support would give
/// about 1; the half-empty one about B_yy = 0.5 (0.498 for the cubic spline at
/// h = 1.2 dr): the top row of still water sinks at the remaining fraction of g.
pub fn flat_surface_lift<K: Kernel>(dr: f64, h: f64) -> f64 {
    let m = lattice_mass::<K>(1.0, dr, h);
    let reach = (K::SUPPORT * h / dr).ceil() as i64 + 1;
    // Summation density of the row `depth` rows below the top (rho0 = 1).
    let density = |depth: i64| -> f64 {
        let mut sum = 0.0;
        for a in -reach..=reach {
            for b in -reach..=reach {
                if depth + b >= 0 {
                    let r = ((a * a + b * b) as f64).sqrt() * dr;
                    sum += m * K::w(r, h);
                }
            }
        }
        sum
    };
    let mut lift = 0.0;
    for a in -reach..=reach {
        for depth in 1..=reach {
            let r = ((a * a + depth * depth) as f64).sqrt() * dr;
            if r >= K::SUPPORT * h {
                continue;
            }
            // dW/dy at the top particle for a neighbour `depth` rows below:
            // (y_i - y_j) / r dW/dr, y_i - y_j = depth dr; p_j = depth dr (g = 1).
            let rho_j = density(depth);
            let dw_dy = depth as f64 * dr / r * K::dw_dr(r, h);
            lift -= m * (depth as f64 * dr) / (rho_j * rho_j) * dw_dy;
        }
    }
    lift
}

/// Lattice points within `support_over_dr` spacings of a point, itself excluded.
pub fn lattice_neighbours(support_over_dr: f64) -> usize {
    let reach = support_over_dr.ceil() as i64;
    let mut n = 0;
    for a in -reach..=reach {
        for b in -reach..=reach {
            if (a, b) != (0, 0) && (((a * a + b * b) as f64).sqrt() < support_over_dr) {
                n += 1;
            }
        }
    }
    n
}

pub fn build<K: Kernel>(scene: &Scene, dr: f64, h: f64) -> Layout {
    let mut ps = Particles::default();
    let nx_tank = (scene.tank.length_m / dr).round() as i64;
    let ny_wall = (scene.tank.height_m / dr).round() as i64;
    let tank_length = nx_tank as f64 * dr;
    let rows = dummy_rows(K::SUPPORT * h / dr);
    let c = &scene.column;
    let ix0 = (c.x0_m / dr).round() as i64;
    let ncx = ((c.width_m / dr).round() as i64).min(nx_tank - ix0);
    let ncy = (c.height_m / dr).round() as i64;
    let at = |i: i64| (i as f64 + 0.5) * dr;

    // Water column.
    match &c.surface {
        None | Some(Surface::Flat) => {
            for j in 0..ncy {
                for i in ix0..ix0 + ncx {
                    ps.push(ParticleKind::Fluid, at(i), at(j), u32::MAX);
                }
            }
        }
        Some(surface) => {
            // The lattice sites whose centre is below the profile: a column
            // of round(top / dr) particles (its top within dr / 2 of the
            // profile's).
            let rows: Vec<i64> = (ix0..ix0 + ncx)
                .map(|i| column_rows(surface, c.height_m, c.x0_m, at(i), dr))
                .collect();
            let top_row = rows.iter().copied().max().unwrap_or(0);
            for j in 0..top_row {
                for (k, i) in (ix0..ix0 + ncx).enumerate() {
                    if j < rows[k] {
                        ps.push(ParticleKind::Fluid, at(i), at(j), u32::MAX);
                    }
                }
            }
        }
    }
    if scene.tank.periodic {
        return finish::<K>(
            scene,
            ps,
            dr,
            h,
            nx_tank as f64 * dr,
            ny_wall as f64 * dr,
            0.0,
            0,
        );
    }

    // Tank: lattice columns i in -1-rows ..= nx_tank+rows, rows j from -1-rows
    // up to the wall top. Index -1 (and nx_tank) is the wall row.
    let mut wall_index = std::collections::HashMap::new();
    let imin = -1 - rows as i64;
    let imax = nx_tank + rows as i64;
    let jmin = -1 - rows as i64;
    let mut dummies = Vec::new();
    for j in jmin..ny_wall {
        for i in imin..=imax {
            let inside = i >= 0 && i < nx_tank && j >= 0;
            if inside {
                continue;
            }
            let on_wall_row =
                (i == -1 || i == nx_tank) && j >= -1 || (j == -1 && i >= -1 && i <= nx_tank);
            if on_wall_row {
                wall_index.insert((i, j), ps.len() as u32);
                ps.push(ParticleKind::Wall, at(i), at(j), u32::MAX);
            } else {
                // Mirror: the wall particle on this dummy's wall normal
                // (clamping onto the wall row; corner dummies map to the corner).
                let mi = i.clamp(-1, nx_tank);
                let mj = j.max(-1);
                dummies.push((i, j, (mi, mj)));
            }
        }
    }
    for (i, j, m) in dummies {
        let mirror = wall_index[&m];
        ps.push(ParticleKind::Dummy, at(i), at(j), mirror);
    }

    // Obstacles: a perimeter row of wall particles, the inside filled with
    // dummies mirroring the nearest perimeter particle.
    for o in &scene.obstacles {
        let i0 = (o.x0_m / dr).round() as i64;
        let i1 = ((o.x0_m + o.width_m) / dr).round() as i64;
        let j0 = (o.y0_m / dr).round() as i64;
        let j1 = ((o.y0_m + o.height_m) / dr).round() as i64;
        let mut index = std::collections::HashMap::new();
        let mut inner = Vec::new();
        for j in j0..j1.max(j0 + 1) {
            for i in i0..i1.max(i0 + 1) {
                let perimeter = i == i0 || i == i1 - 1 || j == j0 || j == j1 - 1;
                if perimeter {
                    index.insert((i, j), ps.len() as u32);
                    ps.push(ParticleKind::Wall, at(i), at(j), u32::MAX);
                } else {
                    let (di, dj) = [(i - i0, 0), (i1 - 1 - i, 1), (j - j0, 2), (j1 - 1 - j, 3)]
                        .into_iter()
                        .min_by_key(|(d, _)| *d)
                        .unwrap();
                    let m = match dj {
                        0 => (i - di, j),
                        1 => (i + di, j),
                        2 => (i, j - di),
                        _ => (i, j + di),
                    };
                    inner.push((i, j, m));
                }
            }
        }
        for (i, j, m) in inner {
            ps.push(ParticleKind::Dummy, at(i), at(j), index[&m]);
        }
    }

    // Gate plate at the column's right face: a row of gate particles solved in
    // the PPE, dummies behind it.
    let mut gate_speed = 0.0;
    if scene.gate.kind == GateKind::Lifted {
        gate_speed = scene.gate.speed_m_s.unwrap_or(0.0);
        let gate_top = scene.gate.height_m.unwrap_or(c.height_m + 4.0 * dr);
        let ny_gate = (gate_top / dr).round() as i64;
        let ig = ix0 + ncx;
        let mut first = Vec::new();
        for j in 0..ny_gate {
            first.push(ps.len() as u32);
            ps.push(ParticleKind::Gate, at(ig), at(j), u32::MAX);
        }
        for k in 1..=rows as i64 {
            for j in 0..ny_gate {
                ps.push(ParticleKind::Dummy, at(ig + k), at(j), first[j as usize]);
            }
        }
    }

    finish::<K>(
        scene,
        ps,
        dr,
        h,
        tank_length,
        ny_wall as f64 * dr,
        gate_speed,
        rows,
    )
}

/// Particles of a lattice column at x under a surface profile: the sites
/// (j + 1/2) dr below the top, i.e. round(top / dr) of them.
pub fn column_rows(surface: &Surface, height: f64, x0: f64, x: f64, dr: f64) -> i64 {
    let top = surface.top(height, x0, x);
    // (j + 1/2) dr < top  <=>  j < top / dr - 1/2.
    ((top / dr - 0.5).ceil() as i64).max(0)
}

/// Mirrors, mass, density and the initial velocity and pressure field.
#[allow(clippy::too_many_arguments)]
fn finish<K: Kernel>(
    scene: &Scene,
    mut ps: Particles,
    dr: f64,
    h: f64,
    tank_length: f64,
    wall_height: f64,
    gate_speed: f64,
    rows: usize,
) -> Layout {
    for i in 0..ps.len() {
        if ps.mirror[i] == u32::MAX {
            ps.mirror[i] = i as u32;
        }
    }
    let mass = lattice_mass::<K>(scene.fluid.density_kg_m3, dr, h);
    ps.mass.iter_mut().for_each(|m| *m = mass);
    ps.rho
        .iter_mut()
        .for_each(|r| *r = scene.fluid.density_kg_m3);
    if let Some(field) = &scene.column.velocity {
        let (nu, rho0) = (
            scene.fluid.kinematic_viscosity_m2_s,
            scene.fluid.density_kg_m3,
        );
        for i in 0..ps.len() {
            if ps.kind[i] == ParticleKind::Fluid {
                let (u, v, p) = field.exact(ps.x[i], ps.y[i], 0.0, nu, rho0);
                ps.vx[i] = u;
                ps.vy[i] = v;
                ps.p[i] = p;
            }
        }
    }
    Layout {
        particles: ps,
        spacing: dr,
        tank_length,
        wall_height,
        gate_speed,
        dummy_rows: rows,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The lift on a p = 0 top row is about half of g (B_yy of a half-empty
    /// support): 0.498 for the cubic spline at h = 1.2 dr (an independent
    /// sum over a 30 x 16 lattice gives the same), and it does not depend
    /// on the spacing.
    #[test]
    fn a_p0_top_row_is_lifted_by_about_half_of_g() {
        use crate::kernel::{CubicSpline, WendlandC2};
        let a = flat_surface_lift::<CubicSpline>(0.01, 0.012);
        assert!((a - 0.498).abs() < 0.002, "{a}");
        let b = flat_surface_lift::<CubicSpline>(0.002, 0.0024);
        assert!((a - b).abs() < 1e-9, "{a} vs {b}");
        let w = flat_surface_lift::<WendlandC2>(0.01, 0.012);
        assert!(w > 0.4 && w < 0.6, "{w}");
    }

    use crate::kernel::{CubicSpline, QuinticSpline};

    fn scene(toml_text: &str) -> Scene {
        toml::from_str(toml_text).unwrap()
    }

    const EXP1: &str = r#"
        name = "e1"
        end_time_s = 1.0
        [tank]
        length_m = 0.584
        height_m = 0.3
        [column]
        width_m = 0.146
        height_m = 0.292
        [gate]
        kind = "instant"
    "#;

    #[test]
    fn particle_counts_are_close_to_the_papers() {
        // Paper, experiment 1 (all kinds): 5953, 3531, 1834, 1165.
        let s = scene(EXP1);
        for (dr, paper) in [
            (0.003, 5953.0),
            (0.004, 3531.0),
            (0.006, 1834.0),
            (0.008, 1165.0),
        ] {
            let n = build::<CubicSpline>(&s, dr, 1.2 * dr).particles.len() as f64;
            assert!(
                (n - paper).abs() / paper < 0.05,
                "dr = {dr}: {n} vs paper {paper}"
            );
        }
    }

    #[test]
    fn every_dummy_mirrors_the_nearest_wall_particle_on_its_normal() {
        let s = scene(EXP1);
        let dr = 0.008;
        let lay = build::<CubicSpline>(&s, dr, 1.2 * dr);
        let ps = &lay.particles;
        let mut corners = 0;
        for i in 0..ps.len() {
            let m = ps.mirror[i] as usize;
            match ps.kind[i] {
                ParticleKind::Dummy => {
                    assert_eq!(ps.kind[m], ParticleKind::Wall);
                    let (dx, dy) = (ps.x[i] - ps.x[m], ps.y[i] - ps.y[m]);
                    // Along a wall normal: exactly one offset is zero, except
                    // in the corner blocks, which map to the corner particle.
                    if dx.abs() > 1e-12 && dy.abs() > 1e-12 {
                        corners += 1;
                        assert!(ps.x[m] < 0.0 || ps.x[m] > lay.tank_length);
                        assert!(ps.y[m] < 0.0, "corner dummy maps to a corner");
                    }
                    assert!(dx.abs() <= 2.0 * dr + 1e-12 && dy.abs() <= 2.0 * dr + 1e-12);
                }
                _ => assert_eq!(m, i),
            }
        }
        // Two corners, each a 2 x 2 block of dummies off both normals.
        assert_eq!(corners, 8);
    }

    #[test]
    fn lattice_mass_gives_rho0_inside_and_quintic_gets_three_dummy_rows() {
        let dr = 0.004;
        let h = 1.2 * dr;
        let m = lattice_mass::<CubicSpline>(1000.0, dr, h);
        // A uniform lattice has about dr^2 per particle.
        assert!((m / (1000.0 * dr * dr) - 1.0).abs() < 0.02, "m = {m}");
        assert_eq!(dummy_rows(CubicSpline::SUPPORT * 1.2), 2);
        assert_eq!(dummy_rows(QuinticSpline::SUPPORT * 1.2), 3);
    }

    /// A cosine-topped column: every lattice column holds the sites whose
    /// centre is below a + d cos(k x), so its top is the profile to within
    /// half a spacing; the flat column is unchanged.
    #[test]
    fn cosine_surface_column_has_the_profile_heights() {
        let text = |surface: &str| {
            format!(
                r#"
                name = "w"
                end_time_s = 1.0
                [tank]
                length_m = 0.2
                height_m = 0.15
                [column]
                width_m = 0.2
                height_m = 0.1
                {surface}
                "#
            )
        };
        let s = scene(&text(
            "[column.surface]\nkind = \"cosine\"\namplitude_m = 0.005\nwavelength_m = 0.4",
        ));
        assert!(s.validate().is_ok());
        for dr in [0.01, 0.005, 0.0025, 0.00125] {
            let lay = build::<CubicSpline>(&s, dr, 1.2 * dr);
            let ps = &lay.particles;
            let nx = (0.2 / dr).round() as usize;
            let mut top = vec![f64::MIN; nx];
            let mut count = vec![0usize; nx];
            for i in 0..ps.len() {
                if ps.kind[i] == ParticleKind::Fluid {
                    let c = (ps.x[i] / dr).floor() as usize;
                    top[c] = top[c].max(ps.y[i]);
                    count[c] += 1;
                }
            }
            let mut volume = 0.0;
            for c in 0..nx {
                let x = (c as f64 + 0.5) * dr;
                let profile = 0.1 + 0.005 * (2.0 * std::f64::consts::PI * x / 0.4).cos();
                // Contiguous from the bottom, the top site below the profile
                // and the next one above it.
                assert!((top[c] - (count[c] as f64 - 0.5) * dr).abs() < 1e-12);
                assert!(
                    top[c] < profile && top[c] + dr >= profile,
                    "dr {dr}, column {c}"
                );
                assert!((count[c] as f64 * dr - profile).abs() <= 0.5 * dr + 1e-12);
                volume += count[c] as f64 * dr * dr;
            }
            // The cosine integrates to zero over the tank: the volume is the
            // flat column's to within half a spacing of depth.
            assert!(
                (volume / 0.02 - 1.0).abs() < 0.5 * dr / 0.1,
                "dr {dr}: {volume}"
            );
        }
        // `kind = "flat"` builds exactly what no surface builds.
        let flat = scene(&text("[column.surface]\nkind = \"flat\""));
        let none = scene(&text(""));
        let (a, b) = (
            build::<CubicSpline>(&flat, 0.005, 0.006).particles,
            build::<CubicSpline>(&none, 0.005, 0.006).particles,
        );
        assert_eq!(a.x, b.x);
        assert_eq!(a.y, b.y);
    }

    /// A periodic box holds the fluid lattice only (no walls), and the
    /// Taylor-Green field it starts from is divergence-free: exactly (central
    /// differences of the formula) and as the SPH sum sees it on the
    /// lattice, across the seams too.
    #[test]
    fn taylor_green_box_is_walls_free_and_divergence_free() {
        use crate::neighbours::{pairs_and_density, CellGrid, Period};
        let s = scene(
            r#"
            name = "tg"
            end_time_s = 1.0
            [tank]
            length_m = 1.0
            height_m = 1.0
            periodic = true
            [column]
            width_m = 1.0
            height_m = 1.0
            [column.velocity]
            kind = "taylor_green"
            speed_m_s = 1.0
            wavelength_m = 1.0
            [fluid]
            kinematic_viscosity_m2_s = 0.01
            gravity_m_s2 = 0.0
            "#,
        );
        assert!(s.validate().is_ok());
        assert!(s.validate_spacing(1.0 / 32.0).is_ok());
        assert!(
            s.validate_spacing(0.03).is_err(),
            "not a whole number of spacings"
        );
        let field = s.column.velocity.clone().unwrap();
        // The formula: central differences of u and v.
        let eps = 1e-5;
        for (x, y) in [(0.1, 0.2), (0.37, 0.81), (0.5, 0.5), (0.93, 0.02)] {
            let du = field.exact(x + eps, y, 0.3, 0.01, 1000.0).0
                - field.exact(x - eps, y, 0.3, 0.01, 1000.0).0;
            let dv = field.exact(x, y + eps, 0.3, 0.01, 1000.0).1
                - field.exact(x, y - eps, 0.3, 0.01, 1000.0).1;
            assert!(((du + dv) / (2.0 * eps)).abs() < 1e-8);
        }
        let n = 32;
        let dr = 1.0 / n as f64;
        let h = 1.2 * dr;
        let mut ps = build::<CubicSpline>(&s, dr, h).particles;
        assert_eq!(ps.len(), n * n);
        assert!(ps.kind.iter().all(|k| *k == ParticleKind::Fluid));
        // Kinetic energy of the lattice: rho U^2 L^2 / 4 (the mean of
        // sin^2 cos^2 is 1/4, over both components).
        let ke: f64 = (0..ps.len())
            .map(|i| 0.5 * ps.mass[i] * (ps.vx[i].powi(2) + ps.vy[i].powi(2)))
            .sum();
        assert!((ke / 250.0 - 1.0).abs() < 0.02, "KE {ke}");
        // SPH divergence sum_j V_j (u_j - u_i) . grad W_ij against the
        // velocity gradient's scale k U.
        let period = Period { lx: 1.0, ly: 1.0 };
        let team = crate::team::Team::new(2);
        let (mut grid, mut order, mut cand) = (CellGrid::default(), Vec::new(), Vec::new());
        let radius = 2.0 * h * 1.01;
        grid.sort_periodic(&team, &ps.x, &ps.y, radius, period, &mut order);
        ps.permute(&order, &mut Default::default());
        grid.search_periodic(&team, &ps.x, &ps.y, radius, period, |_| true, &mut cand);
        let (mut pairs, mut rho) = (Vec::new(), vec![0.0; ps.len()]);
        pairs_and_density::<CubicSpline>(
            &team,
            &ps.x,
            &ps.y,
            h,
            0.01 * h * h,
            &ps.mass,
            &cand,
            Some(period),
            &mut pairs,
            &mut rho,
        );
        let k = 2.0 * std::f64::consts::PI;
        let (mut worst_div, mut worst_dudx) = (0.0f64, 0.0f64);
        for i in 0..ps.len() {
            // Every particle sees a full support: the lattice density.
            assert!((rho[i] / 1000.0 - 1.0).abs() < 1e-9, "rho {}", rho[i]);
            let (mut div, mut dudx) = (0.0, 0.0);
            for pr in &pairs[i] {
                let j = pr.j as usize;
                let v = ps.mass[j] / rho[j];
                dudx += v * (ps.vx[j] - ps.vx[i]) * pr.gx;
                div += v * ((ps.vx[j] - ps.vx[i]) * pr.gx + (ps.vy[j] - ps.vy[i]) * pr.gy);
            }
            worst_div = worst_div.max(div.abs());
            worst_dudx = worst_dudx.max(dudx.abs());
        }
        assert!(worst_dudx > 0.8 * k, "du/dx peaks at {worst_dudx}");
        assert!(worst_div < 1e-9 * k, "SPH div u up to {worst_div}");
    }

    #[test]
    fn lifted_gate_has_gate_particles_at_the_column_face() {
        let s = scene(
            r#"
            name = "e2"
            end_time_s = 1.0
            [tank]
            length_m = 0.42
            height_m = 0.44
            [column]
            width_m = 0.114
            height_m = 0.114
            [gate]
            kind = "lifted"
            speed_m_s = 0.86
            "#,
        );
        let dr = 0.006;
        let lay = build::<CubicSpline>(&s, dr, 1.2 * dr);
        let ps = &lay.particles;
        let gates: Vec<usize> = (0..ps.len())
            .filter(|&i| ps.kind[i] == ParticleKind::Gate)
            .collect();
        assert!(!gates.is_empty());
        let fluid_right = (0..ps.len())
            .filter(|&i| ps.kind[i] == ParticleKind::Fluid)
            .map(|i| ps.x[i])
            .fold(f64::MIN, f64::max);
        for &g in &gates {
            assert!((ps.x[g] - fluid_right - dr).abs() < 1e-12);
        }
        assert_eq!(lay.gate_speed, 0.86);
    }
}
