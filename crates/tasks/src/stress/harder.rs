//! Section: harder scenes (studies/scenes/stress/*.toml).

use super::*;

pub(super) fn section_harder(
    md: &mut String,
    csv: &mut Csv,
    runs: &[&Done],
    plan: &Plan,
    figs: &Path,
) -> Result<Vec<(String, String)>, Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 5. Harder scenes\n");
    let _ = writeln!(
        md,
        "Scene files in `studies/scenes/stress/`; each runs with the cubic kernel at the stated \
         spacing. The fine column (dr = {} m, 4x finer than the paper's finest 0.003 m) \
         runs to t = {} s (its scene's end time replaced: issue 10's target is 0.1 s), the other \
         scenes to their scene's end time{}. The fine column runs alone, after the other cases, so that the memory it adds to \
         the process (peak resident set, sampled every step, minus the resident set before \
         it) is its own; it runs again each time for that. The other scenes are case folders \
         of `reports/cases/`, read back when they exist (two run at once, so what one adds to \
         the process is not its own): their memory is n/a.\n",
        plan.fine().map_or(f64::NAN, |c| c.spacing_m),
        f(plan.fine().and_then(|c| c.end_s).unwrap_or(f64::NAN), 3),
        plan.harder_cap
            .map_or(String::new(), |c| format!(" capped at {c} s (quick mode)")),
    );
    let _ = writeln!(
        md,
        "| scene file | dr (m) | particles (fluid / total) | end time (s) | outcome | steps | wall (s) | ms per step | memory added (MB) | removed | wall reflections | PPE unconverged | max energy growth (%) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut out = Vec::new();
    let mut lines = Vec::new();
    for (k, d) in runs.iter().enumerate() {
        let file = d
            .job
            .file
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let end = d.job.settings.end_time_s.unwrap_or(f64::NAN);
        let oc = outcome(d);
        match d.ok() {
            Some(o) => {
                let growth = max_growth(&energy(d));
                let _ = writeln!(
                    md,
                    "| `{file}` | {} | {} / {} | {end} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    d.dr(),
                    o.summary.particles.fluid,
                    o.summary.particles.total,
                    oc.replace('|', "/"),
                    o.summary.steps,
                    f(d.wall_s, 1),
                    f(d.wall_s / o.summary.steps.max(1) as f64 * 1e3, 1),
                    d.rss_added_mb.map_or("n/a".into(), |m| f(m, 0)),
                    o.summary.particles_left_tank,
                    o.summary.wall_reflections,
                    o.summary.ppe_unconverged_steps,
                    f(growth * 100.0, 2),
                );
                csv.put_all(
                    "harder",
                    &d.job.label,
                    [
                        ("fluid_particles", o.summary.particles.fluid as f64),
                        ("t_reached_s", o.summary.t_reached_s),
                        ("wall_s", d.wall_s),
                        ("memory_added_mb", d.rss_added_mb.unwrap_or(f64::NAN)),
                        ("fault", f64::from(o.fault.is_some() as u8)),
                        ("max_energy_growth_pct", growth * 100.0),
                    ],
                );
                lines.push(Line::new(d.job.label.clone(), d.series("front_x_m"), k));
            }
            None => {
                let _ = writeln!(
                    md,
                    "| `{file}` | {} | | {end} | {} | | | | | | | | |",
                    d.dr(),
                    oc.replace('|', "/")
                );
            }
        }
        out.push((d.job.label.clone(), oc));
    }
    let _ = writeln!(md);
    for (name, oc) in &out {
        let _ = writeln!(md, "- `{name}`: {oc}.");
    }
    line_panels(
        &figs.join("harder_fronts.png"),
        &[Panel {
            title: "surge front, harder scenes".into(),
            x_desc: "t (s)".into(),
            y_desc: "front x (m)".into(),
            lines,
            ..Panel::fitted()
        }],
        (700, 420),
    )?;
    let _ = writeln!(md, "\n![harder scenes](figures/harder_fronts.png)\n");
    Ok(out)
}
