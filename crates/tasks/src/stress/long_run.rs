//! Section: the long run (exp. 1 to 5 s) and the fine column.

use super::*;

pub(super) fn section_long(
    md: &mut String,
    csv: &mut Csv,
    d: &Done,
    figs: &Path,
) -> Result<Option<bool>, Box<dyn std::error::Error>> {
    let _ = writeln!(
        md,
        "## 4. Long run: experiment 1 until the sloshing settles\n"
    );
    let Some(o) = d.ok() else {
        let _ = writeln!(md, "Did not run: {}\n", outcome(d));
        return Ok(None);
    };
    let s = d.scene();
    let dr = d.dr();
    let end = o.summary.t_reached_s;
    let e = energy(d);
    let e0 = e.first().map_or(f64::NAN, |p| p.1 + p.2 + p.3);
    let ke_end = e.last().map_or(f64::NAN, |p| p.1);
    let ke_late_max = e
        .iter()
        .filter(|p| p.0 >= end - 0.5)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    let tops = d
        .last
        .as_ref()
        .map(|sn| surface_tops(sn, s.tank.length_m, dr))
        .unwrap_or_default();
    let ys: Vec<f64> = tops.iter().map(|p| p.1).collect();
    let top_range = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - ys.iter().copied().fold(f64::INFINITY, f64::min);
    let top_std = std_of(&ys);
    let top_mean = ys.iter().sum::<f64>() / ys.len().max(1) as f64;
    // Water left in the tank, spread flat: its depth.
    let fluid_left = d.stats.last().map_or(0, |st| st.fluid);
    let depth = fluid_left as f64 * dr * dr / s.tank.length_m;
    let p_bottom = mean_in(&d.series("pressure_bottom_mid_pa"), end - 0.5, end);
    let p_ref = s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * depth;
    let settled =
        o.fault.is_none() && ke_end / e0 <= SETTLED_KE_TOL && top_range <= SETTLED_FLAT_DR * dr;
    let _ = writeln!(
        md,
        "`koshizuka_oka_1996.toml` at dr = {dr} m to t = {} s ({} steps, {} s wall), a bottom \
         pressure sensor added at mid-tank. **Close to hydrostatic** means: kinetic energy at \
         the end below {} % of the initial energy E0, and the free surface flat to within \
         {SETTLED_FLAT_DR} dr (max - min of the highest fluid particle in 2 dr wide columns, \
         4 dr away from the walls).\n",
        f(end, 2),
        o.summary.steps,
        f(d.wall_s, 0),
        SETTLED_KE_TOL * 100.0
    );
    let mut rows: Vec<MeasureRow> = vec![
        ("outcome", outcome(d), "", f64::NAN),
        (
            "kinetic energy at the end / E0",
            format!(
                "{} (largest over the last 0.5 s: {})",
                e3(ke_end / e0),
                e3(ke_late_max / e0)
            ),
            "long_ke_fraction_end",
            ke_end / e0,
        ),
        (
            "free surface: range (max - min) of the top heights",
            format!("{} m = {} dr", e3(top_range), f(top_range / dr, 2)),
            "long_surface_range_m",
            top_range,
        ),
        (
            "free surface: std of the top heights",
            format!("{} m = {} dr", e3(top_std), f(top_std / dr, 2)),
            "long_surface_std_m",
            top_std,
        ),
        (
            "mean top height vs the depth of the water left, spread flat",
            format!("{} m vs {} m", f(top_mean, 4), f(depth, 4)),
            "long_depth_m",
            depth,
        ),
        (
            "bottom pressure at mid-tank (mean over the last 0.5 s) vs rho0 g depth",
            format!(
                "{} Pa vs {} Pa ({} %)",
                f(p_bottom, 1),
                f(p_ref, 1),
                f((p_bottom - p_ref) / p_ref * 100.0, 1)
            ),
            "long_bottom_pressure_error_pct",
            (p_bottom - p_ref) / p_ref * 100.0,
        ),
        (
            "water removed over the walls",
            format!(
                "{} particles ({} kg/m)",
                o.summary.particles_left_tank,
                f(o.summary.mass_left_tank_kg_per_m, 3)
            ),
            "long_particles_left",
            o.summary.particles_left_tank as f64,
        ),
    ];
    let keys = ["long_wall_reflections", "long_ppe_unconverged"];
    rows.extend(wall_ppe_rows(o, "PPE unconverged steps", keys));
    rows.push((
        "**close to hydrostatic**",
        yes(settled).into(),
        "long_settled",
        f64::from(settled as u8),
    ));
    measure_table(md, csv, "long_run", "koshizuka_oka_1996", rows);
    long_run_figure(&e, e0, &tops, depth, end, s.tank.length_m, figs)?;
    let _ = writeln!(md, "\n![long run](figures/long_run.png)\n");
    Ok(Some(settled))
}

/// The kinetic energy in time and the free surface at the end.
fn long_run_figure(
    e: &[(f64, f64, f64, f64)],
    e0: f64,
    tops: &[(f64, f64)],
    depth: f64,
    end: f64,
    length: f64,
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let ke_line = Line::new(
        "kinetic / E0",
        e.iter()
            .map(|p| (p.0, (p.1 / e0).max(1e-6).log10()))
            .collect(),
        0,
    );
    line_panels(
        &figs.join("long_run.png"),
        &[
            Panel {
                title: "kinetic energy (log10 of KE / E0)".into(),
                x_desc: "t (s)".into(),
                y_desc: "log10(KE / E0)".into(),
                lines: vec![ke_line],
                ..Panel::fitted()
            },
            Panel {
                title: format!("free surface at t = {} s", f(end, 2)),
                x_desc: "x (m)".into(),
                y_desc: "top of the water (m)".into(),
                lines: vec![
                    Line::new("highest fluid particle", tops.to_vec(), 0).dots(),
                    Line::new(
                        "flat level of the water left",
                        vec![(0.0, depth), (length, depth)],
                        1,
                    ),
                ],
                y_range: Some((0.0, (2.0 * depth).max(0.01))),
                ..Panel::fitted()
            },
        ],
        (620, 420),
    )?;
    Ok(())
}
