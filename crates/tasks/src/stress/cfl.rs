//! Section: the CFL sweep, with its stated stability definition.

use super::*;

pub(super) struct CflRow {
    pub(super) cfl: f64,
    pub(super) ok: bool,
    pub(super) finite: bool,
    pub(super) escape_ok: bool,
    pub(super) energy_ok: bool,
    pub(super) front_ok: bool,
    pub(super) ppe_ok: bool,
    pub(super) growth: f64,
    pub(super) front_dev: f64,
    pub(super) left: usize,
}

pub(super) fn section_cfl(
    md: &mut String,
    csv: &mut Csv,
    runs: &[&Done],
    plan: &Plan,
    figs: &Path,
) -> Result<(Option<f64>, Option<f64>), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 2. Time-step (CFL) sweep\n");
    if runs.is_empty() {
        return Ok((None, None));
    }
    // Criteria that need no reference: finished cleanly, energy, PPE.
    let own = |d: &Done| -> (bool, bool, bool, f64) {
        let (finite, steps, unconv) = match d.ok() {
            Some(o) => (
                o.fault.is_none() && all_finite(o),
                o.summary.steps,
                o.summary.ppe_unconverged_steps,
            ),
            None => (false, 0, 0),
        };
        let growth = max_growth(&energy(d));
        let ppe_ok = steps > 0 && (unconv as f64) <= (1.0 - PPE_CONVERGED_MIN) * steps as f64;
        (finite, growth <= ENERGY_TOL, ppe_ok, growth)
    };
    // The reference: the smallest CFL that passes those on its own.
    let reference = runs
        .iter()
        .find(|d| {
            let (a, b, c, _) = own(d);
            a && b && c
        })
        .copied()
        .unwrap_or(runs[0]);
    let ref_cfl = reference.job.param.as_ref().map_or(f64::NAN, |p| p.1);
    let dr = reference.dr();
    let end = reference.job.settings.end_time_s.unwrap_or(1.0);
    let ref_front = reference.series("front_x_m");
    let ref_left = reference.ok().map_or(0, |o| o.summary.particles_left_tank);
    let length = reference
        .job
        .scene
        .as_ref()
        .map(|s| s.tank.length_m)
        .unwrap_or(0.584);
    let _ = writeln!(
        md,
        "Experiment 1 (`koshizuka_oka_1996.toml`) at dr = {dr} m to t = {end} s, with \
         `numerics.dt_max_s = 0.01` so that the CFL bound dt = CFL h / |u|max is the one that \
         binds once the surge moves (the force bound 0.25 sqrt(h/g) = {} ms binds at the start), \
         and `numerics.dt_min_s = {}` so that a runaway ends as a time-step-collapse \
         fault. CFL numbers swept: {}.\n\n\
         **Stable** means all of:\n\
         1. the run reaches the end time with no fault (no NaN/Inf, no particle through a wall, \
            no time-step collapse) and every probe value finite;\n\
         2. energy bounded: total mechanical energy (kinetic + potential + that of the removed water) \
            never above (1 + {ENERGY_TOL}) times its initial value;\n\
         3. the PPE met its tolerance on at least {} % of the steps;\n\
         4. no escape beyond what is counted: water removed over the 0.3 m walls (counted, \
            `tank.outflow = \"remove\"`) at most the reference run's count plus {} % of the fluid \
            particles (fewer is not an escape: the overtopping count scatters from run to run);\n\
         5. front within a band: |front - reference front| <= {FRONT_BAND_DR} dr = {} m at every \
            sample before the reference front reaches the right wall.\n\n\
         The **reference** (the converged result of 4-5) is the smallest CFL of the sweep that meets \
         1-3 on its own: here **CFL {ref_cfl}**{}.\n",
        f(0.25 * (1.2 * dr / 9.81f64).sqrt() * 1e3, 1),
        plan.cfl_dt_floor,
        runs.iter()
            .map(|d| d.job.param.as_ref().map_or("?".into(), |p| p.1.to_string()))
            .collect::<Vec<_>>()
            .join(", "),
        PPE_CONVERGED_MIN * 100.0,
        ESCAPE_TOL * 100.0,
        f(FRONT_BAND_DR * dr, 3),
        if Some(reference.job.label.as_str()) == runs.first().map(|d| d.job.label.as_str()) {
            " (the smallest one)"
        } else {
            "; every smaller CFL fails 1-3 itself (see the table)"
        },
    );
    let mut table = Table::new(
        "CFL | outcome | steps | mean dt (ms) | wall (s) | removed particles | max energy growth (%) \
         | max front deviation (dr) | PPE unconverged | finite | escape | energy | front | PPE \
         | **stable**"
            .split(" | "),
    );
    let mut rows = Vec::new();
    for d in runs {
        let cfl = d.job.param.as_ref().map_or(f64::NAN, |p| p.1);
        let fluid = d.ok().map_or(1, |o| o.summary.particles.fluid) as f64;
        let (left, steps, mean_dt, unconv) = match d.ok() {
            Some(o) => (
                o.summary.particles_left_tank,
                o.summary.steps,
                o.summary.dt_s.mean,
                o.summary.ppe_unconverged_steps,
            ),
            None => (0, 0, f64::NAN, 0),
        };
        let (finite, energy_ok, ppe_ok, growth) = own(d);
        let front_dev = front_deviation(&d.series("front_x_m"), &ref_front, length, dr);
        let escape_ok = !escapes(left, ref_left, fluid);
        let front_ok = front_dev <= FRONT_BAND_DR * dr;
        let ok = finite && escape_ok && energy_ok && front_ok && ppe_ok;
        table.row([
            cfl.to_string(),
            outcome(d).replace('|', "/"),
            steps.to_string(),
            f(mean_dt * 1e3, 3),
            f(d.wall_s, 0),
            left.to_string(),
            f(growth * 100.0, 2),
            f(front_dev / dr, 2),
            unconv.to_string(),
            yes(finite).into(),
            yes(escape_ok).into(),
            yes(energy_ok).into(),
            yes(front_ok).into(),
            yes(ppe_ok).into(),
            (if ok { "**yes**" } else { "**no**" }).into(),
        ]);
        let case = format!("cfl_{cfl}");
        csv.put("cfl", &case, "stable", f64::from(ok as u8));
        csv.put("cfl", &case, "steps", steps as f64);
        csv.put("cfl", &case, "mean_dt_s", mean_dt);
        csv.put("cfl", &case, "max_energy_growth_pct", growth * 100.0);
        csv.put("cfl", &case, "max_front_deviation_m", front_dev);
        csv.put("cfl", &case, "particles_left_tank", left as f64);
        csv.put("cfl", &case, "ppe_unconverged_steps", unconv as f64);
        rows.push(CflRow {
            cfl,
            ok,
            finite,
            escape_ok,
            energy_ok,
            front_ok,
            ppe_ok,
            growth,
            front_dev,
            left,
        });
    }
    table.write_to(md);
    let largest = largest_stable(md, csv, &rows, ref_cfl, dr);
    cfl_figure(md, runs, figs)?;
    let smallest = rows.iter().find(|r| r.ok).map(|r| r.cfl);
    Ok((largest, smallest))
}

/// The largest CFL of the contiguous stable range from the reference up,
/// with what fails above it and what fails below.
fn largest_stable(
    md: &mut String,
    csv: &mut Csv,
    rows: &[CflRow],
    ref_cfl: f64,
    dr: f64,
) -> Option<f64> {
    let mut largest = None;
    for r in rows.iter().filter(|r| r.cfl >= ref_cfl) {
        if r.ok {
            largest = Some(r.cfl);
        } else {
            break;
        }
    }
    let below: Vec<String> = rows
        .iter()
        .filter(|r| r.cfl < ref_cfl)
        .map(|r| r.cfl.to_string())
        .collect();
    let isolated: Vec<String> = rows
        .iter()
        .filter(|r| r.cfl >= ref_cfl)
        .skip_while(|r| r.ok)
        .filter(|r| r.ok)
        .map(|r| r.cfl.to_string())
        .collect();
    let first_bad = rows.iter().filter(|r| r.cfl >= ref_cfl).find(|r| !r.ok);
    let why = first_bad.map(|r| {
        let mut w = Vec::new();
        if !r.finite {
            w.push("it did not finish cleanly".to_string());
        }
        if !r.escape_ok {
            w.push(format!("{} particles removed", r.left));
        }
        if !r.energy_ok {
            w.push(format!("energy grew {} %", f(r.growth * 100.0, 2)));
        }
        if !r.front_ok {
            w.push(format!("front off by {} dr", f(r.front_dev / dr, 2)));
        }
        if !r.ppe_ok {
            w.push("PPE unconverged on more than 1 % of steps".into());
        }
        format!("CFL {} fails: {}", r.cfl, w.join(", "))
    });
    let _ = writeln!(
        md,
        "\n**Largest stable CFL: {}** (it and every CFL of the sweep from the reference {ref_cfl} up to it stable). {}{}{}\n",
        largest.map_or("none".into(), |c| c.to_string()),
        if below.is_empty() {
            String::new()
        } else {
            format!(
                "**Too small a time step is unstable too**: CFL {} fail(s) on their own (the PPE source (rho0 - rho*)/(rho0 dt^2) \
                 grows as dt shrinks, amplifying density errors). ",
                below.join(", ")
            )
        },
        why.map(|w| format!("{w}. ")).unwrap_or_else(|| "Every CFL of the sweep is stable. ".into()),
        if isolated.is_empty() {
            String::new()
        } else {
            format!(
                "Stable again above that: {} (not counted, the stable range must be contiguous).",
                isolated.join(", ")
            )
        }
    );
    csv.put(
        "cfl",
        "sweep",
        "largest_stable_cfl",
        largest.unwrap_or(f64::NAN),
    );
    largest
}

/// The fronts and the energy of every CFL of the sweep.
fn cfl_figure(
    md: &mut String,
    runs: &[&Done],
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let mut front_lines = Vec::new();
    let mut energy_lines = Vec::new();
    for (k, d) in runs.iter().enumerate() {
        let cfl = d.job.param.as_ref().map_or(f64::NAN, |p| p.1);
        front_lines.push(Line::new(format!("CFL {cfl}"), d.series("front_x_m"), k));
        let e = energy(d);
        if let Some(first) = e.first() {
            let e0 = first.1 + first.2 + first.3;
            energy_lines.push(Line::new(
                format!("CFL {cfl}"),
                e.iter()
                    .map(|(t, a, b, c)| (*t, (a + b + c) / e0))
                    .collect(),
                k,
            ));
        }
    }
    line_panels(
        &figs.join("cfl_sweep.png"),
        &[
            Panel {
                title: "surge front".into(),
                x_desc: "t (s)".into(),
                y_desc: "front x (m)".into(),
                lines: front_lines,
                ..Panel::fitted()
            },
            Panel {
                title: "total mechanical energy / initial (runaways off the top)".into(),
                x_desc: "t (s)".into(),
                y_desc: "E / E0".into(),
                lines: energy_lines,
                y_range: Some((0.5, 1.1)),
                ..Panel::fitted()
            },
        ],
        (620, 420),
    )?;
    let _ = writeln!(md, "![CFL sweep](figures/cfl_sweep.png)\n");
    Ok(())
}

/// Criterion 4: more water removed over the walls than the reference run
/// by more than `ESCAPE_TOL` of the fluid particles. One-sided: less water
/// over the walls is not water escaping.
fn escapes(left: usize, reference_left: usize, fluid: f64) -> bool {
    left as f64 - reference_left as f64 > ESCAPE_TOL * fluid
}

#[cfg(test)]
mod escape_tests {
    use super::*;

    #[test]
    fn only_more_water_over_the_walls_than_the_reference_is_an_escape() {
        // 1200 fluid particles: the band is 12 particles above the reference.
        assert!(!escapes(7, 20, 1200.0), "fewer removed is no escape");
        assert!(!escapes(32, 20, 1200.0), "12 more is inside the band");
        assert!(escapes(33, 20, 1200.0), "13 more is an escape");
    }
}
