//! Section: still water (hydrostatic tank) for 10 s.

use super::*;

/// The still-water measures of a run of the hydrostatic tank (the
/// `bottom_centre` sensor, snapshots with disorder): the definitions of the
/// stress report's section 1, shared with `cargo xtask stabilisation`.
#[derive(Clone, Debug)]
pub(crate) struct StillWater {
    /// rho0 g H (Pa) and sqrt(g H) (m/s), H the water depth.
    pub(crate) p_ref: f64,
    pub(crate) sqrt_gh: f64,
    /// Time reached (s).
    pub(crate) end: f64,
    /// Bottom pressure error over time, % of rho0 g H.
    pub(crate) err: Vec<(f64, f64)>,
    /// Largest |error| of a single sample at t >= settle (%).
    pub(crate) max_err: f64,
    /// Mean error over the first settled window and over the last window (%),
    /// and their difference (percentage points).
    pub(crate) early: f64,
    pub(crate) late: f64,
    pub(crate) drift: f64,
    /// Least-squares slope of the settled error (%/s) and its std (%).
    pub(crate) trend: f64,
    pub(crate) noise: f64,
    /// Mean error of every consecutive window after settling, and the
    /// largest |mean|.
    pub(crate) windows: Vec<f64>,
    pub(crate) worst_window: f64,
    /// Largest speed (m/s) over the whole run and after settling; largest
    /// RMS speed likewise.
    pub(crate) vmax: f64,
    pub(crate) vmax_settled: f64,
    pub(crate) vrms: f64,
    pub(crate) vrms_settled: f64,
    /// The snapshot of the fastest particle after settling, the first and the last.
    pub(crate) worst: SnapStats,
    pub(crate) first: SnapStats,
    pub(crate) last: SnapStats,
    /// No fault, every window within HYDRO_ERR_TOL_PCT, RMS speed within
    /// HYDRO_SPEED_TOL sqrt(gH), disorder within HYDRO_NN_STD_TOL.
    pub(crate) bounded: bool,
}

/// The still-water measures after `settle` s, with windows of `win` s;
/// None if the run was refused.
pub(crate) fn still_water(d: &Done, settle: f64, win: f64) -> Option<StillWater> {
    let o = d.ok()?;
    let s = d.scene();
    let depth = s.column.height_m;
    let rho0 = s.fluid.density_kg_m3;
    let g = s.fluid.gravity_m_s2;
    let p_ref = rho0 * g * depth;
    let end = o.summary.t_reached_s;
    let err: Vec<(f64, f64)> = d
        .series("pressure_bottom_centre_pa")
        .into_iter()
        .map(|(t, p)| (t, 100.0 * (p - p_ref) / p_ref))
        .collect();
    let settled: Vec<(f64, f64)> = err.iter().copied().filter(|p| p.0 >= settle).collect();
    // NaN, not 0, for a run that stopped before any settled sample or window.
    let max_of = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NAN, f64::max);
    let max_err = max_of(&mut settled.iter().map(|p| p.1.abs()));
    let early = mean_in(&err, settle, settle + win);
    let late = mean_in(&err, end - win, end);
    // The last window must start after the first settled one does.
    let drift = if end - win >= settle {
        late - early
    } else {
        f64::NAN
    };
    let trend = slope(&settled);
    let noise = std_of(&settled.iter().map(|p| p.1).collect::<Vec<_>>());
    let sqrt_gh = (g * depth).sqrt();
    let st = &d.stats;
    let vmax = st.iter().map(|s| s.max_speed).fold(0.0, f64::max);
    let vmax_settled = max_of(&mut st.iter().filter(|s| s.t_s >= settle).map(|s| s.max_speed));
    let vrms = st.iter().map(|s| s.rms_speed).fold(0.0, f64::max);
    let worst = st
        .iter()
        .filter(|s| s.t_s >= settle)
        .max_by(|a, b| a.max_speed.total_cmp(&b.max_speed))
        .cloned()
        .unwrap_or_default();
    let last = st.last().cloned().unwrap_or_default();
    let first = st.first().cloned().unwrap_or_default();
    let mut windows = Vec::new();
    let mut a = settle;
    while a + win <= end + 1e-9 {
        windows.push(mean_in(&err, a, a + win));
        a += win;
    }
    let worst_window = max_of(&mut windows.iter().map(|v| v.abs()));
    let vrms_settled = max_of(&mut st.iter().filter(|s| s.t_s >= settle).map(|s| s.rms_speed));
    let bounded = o.fault.is_none()
        && worst_window <= HYDRO_ERR_TOL_PCT
        && vrms_settled <= HYDRO_SPEED_TOL * sqrt_gh
        && last.nn_std <= HYDRO_NN_STD_TOL;
    Some(StillWater {
        p_ref,
        sqrt_gh,
        end,
        err,
        max_err,
        early,
        late,
        drift,
        trend,
        noise,
        windows,
        worst_window,
        vmax,
        vmax_settled,
        vrms,
        vrms_settled,
        worst,
        first,
        last,
        bounded,
    })
}

pub(super) fn section_hydro(
    md: &mut String,
    csv: &mut Csv,
    d: &Done,
    plan: &Plan,
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 1. Still water\n");
    let Some(o) = d.ok() else {
        let _ = writeln!(md, "The still-water case did not run: {}\n", outcome(d));
        return Ok(());
    };
    let s = d.scene();
    let depth = s.column.height_m;
    let win = plan.still_window();
    let settle = plan.hydro_settle;
    let w = still_water(d, settle, win).expect("a run implies measures");
    let (p_ref, end) = (w.p_ref, w.end);
    let _ = writeln!(
        md,
        "`hydrostatic_tank.toml` (water {depth} m deep in a {} x {} m closed tank, \
         `tank.outflow = \"error\"`) at dr = {} m ({} fluid particles) for {} s of \
         physical time ({} steps, {} s wall). Bottom pressure: the `bottom_centre` sensor \
         (Shepard average at the bottom face, x = 0.1 m) against rho0 g H = {} Pa. \
         Spurious velocity and particle disorder from snapshots every {} s; disorder is the \
         distance from each fluid particle to its nearest fluid neighbour over dr.\n",
        s.tank.length_m,
        s.tank.height_m,
        d.dr(),
        o.summary.particles.fluid,
        f(end, 2),
        o.summary.steps,
        f(d.wall_s, 0),
        f(p_ref, 1),
        plan.still.snapshot_interval_s.unwrap_or(f64::NAN),
    );
    let rows = still_water_rows(d, &w, settle, win);
    measure_table(md, csv, "still_water", "hydrostatic_tank", rows);
    let _ = writeln!(
        md,
        "\nThe error at the start is the SPH pressure of a column whose top particles are \
         free-surface particles (p = 0) half a spacing below the nominal surface, plus the \
         Shepard average at the bottom face; the drift, not the offset, is the stability measure.\n"
    );
    still_water_figure(d, &w.err, figs)?;
    let _ = writeln!(md, "![still water](figures/still_water.png)\n");
    Ok(())
}

/// The still-water table's rows.
fn still_water_rows(d: &Done, w: &StillWater, settle: f64, win: f64) -> Vec<MeasureRow> {
    let (end, early, late, drift) = (w.end, w.early, w.late, w.drift);
    let mut rows = vec![
        ("outcome", outcome(d), "", f64::NAN),
        (
            "bottom pressure error, mean over the first settled window",
            format!("{} % (t = {settle} .. {} s)", f(early, 2), settle + win),
            "hydro_err_early_pct",
            early,
        ),
        (
            "bottom pressure error, mean over the last window",
            format!(
                "{} % (t = {} .. {} s)",
                f(late, 2),
                f(end - win, 1),
                f(end, 1)
            ),
            "hydro_err_late_pct",
            late,
        ),
        (
            "**drift** of the bottom pressure error (last - first window)",
            format!("**{} percentage points** of rho0 g H", f(drift, 2)),
            "hydro_drift_pct",
            drift,
        ),
        (
            "trend (least-squares slope after settling)",
            format!("{} %/s", f(w.trend, 3)),
            "hydro_trend_pct_per_s",
            w.trend,
        ),
        (
            "largest |window mean of the error| after settling",
            format!(
                "{} % over {} windows of {win} s (bound: {HYDRO_ERR_TOL_PCT} %)",
                f(w.worst_window, 2),
                w.windows.len()
            ),
            "hydro_worst_window_err_pct",
            w.worst_window,
        ),
        (
            "largest |error| of a single sample after settling",
            format!("{} % (isolated pressure spikes)", f(w.max_err, 2)),
            "hydro_max_err_pct",
            w.max_err,
        ),
        (
            "std of the error after settling (pressure noise)",
            format!("{} %", f(w.noise, 3)),
            "hydro_err_std_pct",
            w.noise,
        ),
    ];
    rows.extend(motion_rows(d, w, settle, win));
    rows
}

/// The still-water table's rows on motion, disorder, energy, level and the
/// run itself.
fn motion_rows(d: &Done, w: &StillWater, settle: f64, win: f64) -> Vec<MeasureRow> {
    let o = d.ok().expect("a run implies measures");
    let (sqrt_gh, vmax_settled, vrms_settled) = (w.sqrt_gh, w.vmax_settled, w.vrms_settled);
    let (worst, first, last) = (&w.worst, &w.first, &w.last);
    let pe = d.series("potential_energy_j_per_m");
    let ke = d.series("kinetic_energy_j_per_m");
    let pe0 = pe.first().map_or(f64::NAN, |p| p.1);
    let pe_drift = pe.last().map_or(f64::NAN, |p| (p.1 - pe0) / pe0 * 100.0);
    let ke_max = ke.iter().map(|p| p.1).fold(0.0, f64::max);
    let level = d.series("gauge_x0.100_height_m");
    let level_drift = mean_in(&level, w.end - win, w.end) - mean_in(&level, settle, settle + win);
    let mut rows = vec![
        (
            "largest spurious speed (whole run / after settling)",
            format!(
                "{} / {} m/s = {} sqrt(gH) after settling; \
                 fastest at t = {} s at ({}, {}) m",
                e3(w.vmax),
                e3(vmax_settled),
                e3(vmax_settled / sqrt_gh),
                f(worst.t_s, 2),
                f(worst.fastest_at.0, 4),
                f(worst.fastest_at.1, 4),
            ),
            "hydro_vmax_settled_m_s",
            vmax_settled,
        ),
        (
            "largest RMS spurious speed (whole run / after settling)",
            format!(
                "{} / {} m/s = {} sqrt(gH) after settling (bound: {HYDRO_SPEED_TOL})",
                e3(w.vrms),
                e3(vrms_settled),
                e3(vrms_settled / sqrt_gh)
            ),
            "hydro_vrms_settled_m_s",
            vrms_settled,
        ),
        (
            "largest kinetic energy",
            format!("{} J/m ({} of the potential)", e3(ke_max), e3(ke_max / pe0)),
            "hydro_ke_max_j_per_m",
            ke_max,
        ),
        (
            "nearest-neighbour distance / dr, start -> end (mean)",
            format!("{} -> {}", f(first.nn_mean, 3), f(last.nn_mean, 3)),
            "hydro_nn_mean_end",
            last.nn_mean,
        ),
        (
            "nearest-neighbour spread (std / dr), start -> end",
            format!(
                "{} -> {} (bound: {HYDRO_NN_STD_TOL})",
                f(first.nn_std, 3),
                f(last.nn_std, 3)
            ),
            "hydro_nn_std_end",
            last.nn_std,
        ),
        (
            "closest pair / dr at the end",
            f(last.nn_min, 3),
            "hydro_nn_min_end",
            last.nn_min,
        ),
        (
            "potential energy drift over the run",
            format!("{} % (settling of the lattice)", f(pe_drift, 3)),
            "hydro_pe_drift_pct",
            pe_drift,
        ),
        (
            "water level at x = 0.1 m, drift (last - first window)",
            format!("{} m = {} dr", e3(level_drift), f(level_drift / d.dr(), 2)),
            "hydro_level_drift_m",
            level_drift,
        ),
    ];
    let keys = ["hydro_wall_reflections", "hydro_ppe_unconverged"];
    rows.extend(wall_ppe_rows(o, "PPE steps unconverged", keys));
    rows.push((
        "**bounded** (all bounds above met, no fault)",
        yes(w.bounded).into(),
        "hydro_bounded",
        f64::from(w.bounded as u8),
    ));
    rows
}

/// Bottom pressure error, spurious velocity and particle disorder in time.
fn still_water_figure(
    d: &Done,
    err: &[(f64, f64)],
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    // A snapshot statistic over time.
    let over_t = |g: fn(&SnapStats) -> f64| d.stats.iter().map(|s| (s.t_s, g(s))).collect();
    let p1 = Panel {
        title: "bottom pressure error".into(),
        x_desc: "t (s)".into(),
        y_desc: "(p - rho0 g H) / rho0 g H (%)".into(),
        lines: vec![Line::new("bottom_centre", err.to_vec(), 0)],
        ..Panel::fitted()
    };
    let p2 = Panel {
        title: "spurious velocity".into(),
        x_desc: "t (s)".into(),
        y_desc: "speed (m/s)".into(),
        lines: vec![
            Line::new("max |u|", over_t(|s| s.max_speed), 1),
            Line::new("RMS |u|", over_t(|s| s.rms_speed), 2),
        ],
        ..Panel::fitted()
    };
    let p3 = Panel {
        title: "particle disorder".into(),
        x_desc: "t (s)".into(),
        y_desc: "nearest neighbour / dr".into(),
        lines: vec![
            Line::new("mean", over_t(|s| s.nn_mean), 0),
            Line::new("std", over_t(|s| s.nn_std), 3),
            Line::new("min", over_t(|s| s.nn_min), 4),
        ],
        y_range: Some((0.0, 1.3)),
        ..Panel::fitted()
    };
    line_panels(&figs.join("still_water.png"), &[p1, p2, p3], (520, 380))?;
    Ok(())
}
