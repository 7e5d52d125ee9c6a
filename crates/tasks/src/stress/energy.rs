//! Section: the energy budget of the dam break.

use super::*;

pub(super) fn energy_table(md: &mut String, csv: &mut Csv, case: &str, d: &Done) -> f64 {
    let e = energy(d);
    let growth = max_growth(&e);
    let Some(first) = e.first() else {
        let _ = writeln!(md, "| {case} | {} | | | | | |", outcome(d));
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    let last = e.last().copied().unwrap_or(*first);
    let removed = last.3;
    let final_total = last.1 + last.2 + last.3;
    let o = d.ok().expect("energy implies a run");
    let _ = writeln!(
        md,
        "| {case} | {} | {} | **{}** | {} | {} | {} ({} particles, {} kg/m) |",
        outcome(d),
        f(e0, 2),
        e3(growth * 100.0),
        f(max_rise(&e) * 100.0, 2),
        f((1.0 - final_total / e0) * 100.0, 1),
        f(removed, 3),
        o.summary.particles_left_tank,
        f(o.summary.mass_left_tank_kg_per_m, 3),
    );
    csv.put("energy", case, "initial_energy_j_per_m", e0);
    csv.put("energy", case, "max_growth_pct", growth * 100.0);
    csv.put(
        "energy",
        case,
        "dissipated_at_end_pct",
        (1.0 - final_total / e0) * 100.0,
    );
    csv.put("energy", case, "removed_energy_j_per_m", removed);
    csv.put("energy", case, "max_local_rise_pct", max_rise(&e) * 100.0);
    growth * 100.0
}

pub(super) fn section_energy(
    md: &mut String,
    csv: &mut Csv,
    closed: &Done,
    open: &Done,
    figs: &Path,
) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 3. Energy budget of the dam break\n");
    let _ = writeln!(
        md,
        "Experiment 1 at dr = {} m, default numerics (CFL 0.2), with the `energy = true` \
         probes: kinetic energy 1/2 m |u|^2 and potential energy m g y (above the bottom face) of \
         the fluid, per metre of span, every 5 ms. Water that overtops the 0.3 m walls is removed \
         by the solver; its energy is counted from snapshots every 5 ms (each removed particle \
         with its kinetic + potential energy at the last snapshot it was seen in, at most 5 ms \
         before its removal). The closed tank (walls raised to 0.6 m, nothing leaves) needs no \
         such estimate. Physically the total can only fall (viscosity, impacts); **tolerance: \
         the total must never exceed the initial by more than {} %**.\n",
        closed.dr(),
        ENERGY_TOL * 100.0
    );
    let _ = writeln!(
        md,
        "| case | outcome | initial E0 (J/m) | **max growth of E over E0 (%)** | largest local rise of E (% of E0) | dissipated at the end (%) | energy of removed water (J/m) |\n|---|---|---|---|---|---|---|"
    );
    let g_closed = energy_table(md, csv, "closed tank (walls 0.6 m)", closed);
    let g_open = energy_table(md, csv, "paper tank (walls 0.3 m), long run", open);
    let _ = writeln!(
        md,
        "\n**Energy budget: the total mechanical energy grows at most {} % above its initial \
         value in the closed tank ({} % in the paper's tank with removed water counted); \
         tolerance {} %: {}.** A negative number means it never rose above E0 after the start.\n",
        e3(g_closed),
        e3(g_open),
        ENERGY_TOL * 100.0,
        if g_closed <= ENERGY_TOL * 100.0 && g_open <= ENERGY_TOL * 100.0 {
            "met"
        } else {
            "**exceeded**"
        }
    );
    let panel = |d: &Done, title: &str| {
        let e = energy(d);
        let e0 = e.first().map_or(1.0, |p| p.1 + p.2 + p.3);
        // An energy over time, over E0.
        let rel =
            |g: fn(&(f64, f64, f64, f64)) -> f64| e.iter().map(|p| (p.0, g(p) / e0)).collect();
        Panel {
            title: title.into(),
            x_desc: "t (s)".into(),
            y_desc: "energy / E0".into(),
            lines: vec![
                Line::new("kinetic", rel(|p| p.1), 0),
                Line::new("potential", rel(|p| p.2), 1),
                Line::new("removed water", rel(|p| p.3), 3),
                Line::new("total", rel(|p| p.1 + p.2 + p.3), 2),
            ],
            y_range: Some((0.0, 1.1)),
            ..Panel::fitted()
        }
    };
    line_panels(
        &figs.join("energy_budget.png"),
        &[
            panel(closed, "closed tank (walls 0.6 m)"),
            panel(open, "paper tank (walls 0.3 m)"),
        ],
        (620, 420),
    )?;
    let _ = writeln!(md, "![energy budget](figures/energy_budget.png)\n");
    Ok((g_closed, g_open))
}
