//! Section: PPE tolerance and free-surface beta sweeps.

use super::*;

pub(super) fn section_sweeps(
    md: &mut String,
    csv: &mut Csv,
    dam: &[&Done],
    still: &[&Done],
    plan: &Plan,
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 6. PPE tolerance and free-surface beta\n");
    let is_default = |d: &Done| match &d.job.param {
        Some((k, v)) => k == "numerics.ppe_tolerance" && (*v - 1e-6).abs() < 1e-18,
        None => false,
    };
    let dam_ref = dam.iter().find(|d| is_default(d));
    let _ = writeln!(
        md,
        "One parameter at a time from the defaults (PPE tolerance 1e-6, beta = 0.98; the \
         default run appears in both tables). Dam break: experiment 1 at dr = {} m to \
         t = {} s; **pressure noise** = RMS of the right-wall sensor (y = 0.01 m) about its \
         centred 45 ms moving average, after the impact (t >= 0.35 s), and the front's largest \
         deviation from the default run before the wall. Still water: the hydrostatic tank at \
         dr = {} m to t = {} s; noise = std of the bottom pressure after t = {} s, in % \
         of rho0 g H, and its mean error.\n",
        plan.sweep_dam.spacing_m,
        plan.sweep_dam.end_s.unwrap_or(f64::NAN),
        plan.sweep_still.spacing_m,
        plan.sweep_still.end_s.unwrap_or(f64::NAN),
        plan.hydro_settle
    );
    for (key, title) in [
        ("numerics.ppe_tolerance", "PPE tolerance"),
        ("numerics.free_surface_beta", "free-surface beta"),
    ] {
        let pick = |list: &[&Done]| -> Vec<(f64, usize)> {
            let mut v: Vec<(f64, usize)> = list
                .iter()
                .enumerate()
                .filter_map(|(i, d)| match &d.job.param {
                    Some((k, val)) if k == key => Some((*val, i)),
                    _ if key == "numerics.free_surface_beta" && is_default(d) => Some((0.98, i)),
                    _ => None,
                })
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        };
        let _ = writeln!(md, "### {title}\n");
        let mut table = Table::new(
            format!(
                "{title} | dam break: outcome | mean PPE iterations | wall (s) \
                 | right-wall pressure noise (Pa) | mean right-wall p after impact (Pa) \
                 | max front deviation (dr) | still water: bottom p noise (% of rho0 g H) \
                 | mean bottom p error (%) | PPE iterations"
            )
            .split(" | "),
        );
        let mut traces = Vec::new();
        for (n, (val, i)) in pick(dam).into_iter().enumerate() {
            let d = dam[i];
            let p: Vec<(f64, f64)> = d.series("pressure_right_wall_y0.010_pa");
            let after: Vec<f64> = p.iter().filter(|q| q.0 >= 0.35).map(|q| q.1).collect();
            let noise = noise_rms(&after, 4);
            let mean_p = mean(&after);
            let dev = dam_ref.map_or(f64::NAN, |r| {
                front_deviation(
                    &d.series("front_x_m"),
                    &r.series("front_x_m"),
                    0.584,
                    d.dr(),
                )
            });
            let (sn, se, sit) = still
                .iter()
                .find(|s| match &s.job.param {
                    Some((k, v)) if k == key => (*v - val).abs() < 1e-15,
                    _ => {
                        key == "numerics.free_surface_beta"
                            && (val - 0.98).abs() < 1e-12
                            && is_default(s)
                    }
                })
                .and_then(|s| {
                    let o = s.ok()?;
                    let sc = s.scene();
                    let pr = sc.fluid.density_kg_m3 * sc.fluid.gravity_m_s2 * sc.column.height_m;
                    let v: Vec<f64> = s
                        .series("pressure_bottom_centre_pa")
                        .iter()
                        .filter(|q| q.0 >= plan.hydro_settle)
                        .map(|q| (q.1 - pr) / pr * 100.0)
                        .collect();
                    Some((std_of(&v), mean(&v), o.summary.ppe_iterations.mean))
                })
                .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
            let it = d.ok().map_or(f64::NAN, |o| o.summary.ppe_iterations.mean);
            table.row([
                val.to_string(),
                outcome(d).replace('|', "/"),
                f(it, 1),
                f(d.wall_s, 0),
                f(noise, 1),
                f(mean_p, 1),
                f(dev / d.dr(), 2),
                f(sn, 3),
                f(se, 2),
                f(sit, 1),
            ]);
            let case = format!("{key}={val}");
            csv.put("sweep", &case, "dam_pressure_noise_pa", noise);
            csv.put("sweep", &case, "dam_front_deviation_m", dev);
            csv.put("sweep", &case, "dam_ppe_iterations_mean", it);
            csv.put("sweep", &case, "still_pressure_noise_pct", sn);
            csv.put("sweep", &case, "still_pressure_error_pct", se);
            traces.push(Line::new(format!("{val}"), p, n));
        }
        table.write_to(md);
        let _ = writeln!(md);
        let file = format!(
            "sweep_{}.png",
            key.trim_start_matches("numerics.").replace('.', "_")
        );
        line_panels(
            &figs.join(&file),
            &[Panel {
                title: format!("right-wall pressure (y = 0.01 m), {title}"),
                x_desc: "t (s)".into(),
                y_desc: "p (Pa)".into(),
                lines: traces,
                ..Panel::fitted()
            }],
            (900, 420),
        )?;
        let _ = writeln!(md, "![{title}](figures/{file})\n");
    }
    Ok(())
}
