//! How the cost grows with the particle count: experiment 1 from about 1k
//! to 80k particles, both scheme presets (and the paper preset with the AMG
//! preconditioner, to show the preconditioner alone), each case in a child
//! process for its peak memory. Writes `reports/bench/scaling.md`,
//! `scaling.csv` and `figures/scaling.png`.
//!
//!   cargo xtask bench --scaling [--quick]

use crate::child::{peak_mb, repeat, CaseSpec, ChildResult};
use crate::stats::median;
use isph_harness::plots::{PlotResult, PALETTE};
use isph_harness::table::Table;
use isph_solver::KernelKind;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::Path;

/// `studies/scaling.toml`: the scaling report's cases (data, not Rust).
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScalingPlan {
    pub description: String,
    /// Relative to `studies/`.
    pub scene: String,
    pub kernel: KernelKind,
    #[serde(rename = "variant", default)]
    pub variants: Vec<Variant>,
    #[serde(rename = "spacing", default)]
    pub spacings: Vec<SpacingCase>,
}

/// A scheme variant of the table: scene overrides, `key=value`.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Variant {
    pub name: String,
    pub overrides: Vec<String>,
}

/// One spacing and the time it runs to; `quick` ones make `--quick`.
#[derive(Clone, Debug, PartialEq, serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SpacingCase {
    pub spacing_m: f64,
    pub end_time_s: f64,
    #[serde(default)]
    pub quick: bool,
}

/// Read and check `studies/scaling.toml`; an error names the file and the
/// field.
pub fn load_plan(root: &Path) -> Result<ScalingPlan, String> {
    let path = root.join("studies/scaling.toml");
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{}: {e}", path.display()))?;
    parse_plan(&text).map_err(|e| format!("{}: {e}", path.display()))
}

fn parse_plan(text: &str) -> Result<ScalingPlan, String> {
    let plan: ScalingPlan = toml::from_str(text).map_err(|e| e.to_string())?;
    if plan.variants.is_empty() {
        return Err("no [[variant]]: at least one is needed".into());
    }
    if plan.spacings.is_empty() {
        return Err("no [[spacing]]: at least one is needed".into());
    }
    for (k, c) in plan.spacings.iter().enumerate() {
        for (name, v, unit) in [
            ("spacing_m", c.spacing_m, "m"),
            ("end_time_s", c.end_time_s, "s"),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(format!("spacing[{k}].{name} is {v}; allowed: > 0 ({unit})"));
            }
        }
    }
    Ok(plan)
}

/// One measured case.
pub struct ScalingRow {
    pub variant: String,
    pub spacing_m: f64,
    pub end_time_s: f64,
    pub particles: usize,
    pub steps: usize,
    pub wall_s: f64,
    pub us_per_step: f64,
    pub us_per_particle_step: f64,
    pub ppe_iterations: f64,
    pub solve_share: f64,
    pub peak_rss_mb: f64,
    pub fault: Option<String>,
}

fn row(variant: &str, dr: f64, end: f64, runs: &[ChildResult]) -> ScalingRow {
    let walls: Vec<f64> = runs.iter().map(|r| r.summary.wall_time.total_s).collect();
    let wall = median(&walls);
    let s = &runs[0].summary;
    let steps = s.steps.max(1);
    let particles = s.particles.total;
    ScalingRow {
        variant: variant.to_string(),
        spacing_m: dr,
        end_time_s: end,
        particles,
        steps: s.steps,
        wall_s: wall,
        us_per_step: wall / steps as f64 * 1e6,
        us_per_particle_step: wall / (steps * particles.max(1)) as f64 * 1e6,
        ppe_iterations: s.ppe_iterations.mean,
        solve_share: s.wall_time.solve_s / s.wall_time.total_s.max(1e-12),
        peak_rss_mb: peak_mb(runs),
        fault: runs[0].fault.clone(),
    }
}

/// Run every case (`repetitions` each, medians) and write the report.
pub fn run_scaling(
    root: &Path,
    quick: bool,
    repetitions: usize,
) -> Result<Vec<ScalingRow>, String> {
    let plan = load_plan(root)?;
    let out = root.join("reports/bench");
    let work = out.join("scaling-work");
    let scene = root.join("studies").join(&plan.scene);
    let load_before = crate::bench::loadavg();
    let started = isph_harness::date::utc_now();
    let mut rows = Vec::new();
    for c in plan.spacings.iter().filter(|c| c.quick || !quick) {
        let (dr, end) = (c.spacing_m, c.end_time_s);
        for v in &plan.variants {
            let spec = CaseSpec {
                scene: scene.clone(),
                spacing_m: dr,
                kernel: plan.kernel,
                end_time_s: Some(end),
                overrides: v.overrides.clone(),
            };
            let tag = format!("scaling-{dr}-{}", v.name.split(' ').next().unwrap());
            let runs = repeat(None, &spec, &work, &tag, repetitions.max(1), |_, _| ())?;
            let r = row(&v.name, dr, end, &runs);
            eprintln!(
                "scaling: {} dr {dr}: {} particles, {} steps, {:.2} s, {:.3} us/particle-step, {:.1} PPE its/step",
                v.name, r.particles, r.steps, r.wall_s, r.us_per_particle_step, r.ppe_iterations
            );
            rows.push(r);
        }
    }
    let _ = std::fs::remove_dir_all(&work);
    std::fs::create_dir_all(out.join("figures")).map_err(|e| format!("{}: {e}", out.display()))?;
    figure(&out.join("figures/scaling.png"), &rows, &plan.variants)?;
    let md = markdown(&rows, &plan, &started, &load_before, repetitions, root);
    isph_io::write_atomic(&out.join("scaling.md"), md.as_bytes()).map_err(|e| e.to_string())?;
    isph_io::write_atomic(&out.join("scaling.csv"), csv(&rows).as_bytes())
        .map_err(|e| e.to_string())?;
    Ok(rows)
}

fn csv(rows: &[ScalingRow]) -> String {
    let mut s = String::from("variant,spacing_m,end_time_s,particles,steps,wall_s,us_per_step,us_per_particle_step,ppe_iterations_per_step,solve_share,peak_rss_mb,fault\n");
    for r in rows {
        let _ = writeln!(
            s,
            "\"{}\",{},{},{},{},{:.4},{:.2},{:.4},{:.2},{:.4},{:.1},\"{}\"",
            r.variant,
            r.spacing_m,
            r.end_time_s,
            r.particles,
            r.steps,
            r.wall_s,
            r.us_per_step,
            r.us_per_particle_step,
            r.ppe_iterations,
            r.solve_share,
            r.peak_rss_mb,
            r.fault.as_deref().unwrap_or("")
        );
    }
    s
}

/// Least-squares slope of log y against log x (NaN below two points).
fn loglog_slope(points: &[(f64, f64)]) -> f64 {
    let (x, y): (Vec<f64>, Vec<f64>) = points.iter().copied().unzip();
    isph_harness::metrics::loglog_slope(&x, &y).map_or(f64::NAN, |s| s.0)
}

fn markdown(
    rows: &[ScalingRow],
    plan: &ScalingPlan,
    started: &str,
    load: &str,
    repetitions: usize,
    root: &Path,
) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Cost against particle count\n");
    let _ = writeln!(
        s,
        "Generated by `cargo xtask bench --scaling` on {started}, {} CPUs ({}), load average at the start: {load}, {repetitions} repetition(s) per case (medians); {}.\n",
        crate::bench::cpus(),
        crate::bench::cpu_model(),
        crate::bench::solver_provenance(root)
    );
    let _ = writeln!(
        s,
        "Experiment 1 (`{}`), cubic spline, from rest to t = 0.05 s (dr >= 0.0015 m) or 0.015 s (finer: the paper preset faults at t = 0.019 s at dr = 0.00075 m, reports/stress), the solver's default threads. Each case runs in its own process (peak memory = its VmHWM). Time: the step loop's wall time (`summary.json` `wall_time.total_s`); per particle-step: divided by steps x all particles (fluid, wall, dummy). PPE iterations: BiCGSTAB iterations per step, mean. Variants: the paper preset (SSOR-BiCGSTAB, as the paper's results were made), the paper preset with the AMG preconditioner (`numerics.ppe_preconditioner = \"amg\"`: the preconditioner alone), the stabilised preset (preconditioner `auto`: SSOR below 10,000 unknowns, AMG from there, with `numerics.ppe_amg_reuse = \"hierarchy\"`: a full AMG set-up at most every 10 steps, the steps between keeping its coarse levels, each row finding its aggregate by particle id, and replacing only the fine matrix; `summary.json` counts `ppe_amg_setups` and `ppe_amg_reuses`), and the stabilised preset with `numerics.ppe_amg_reuse = \"none\"` (a new hierarchy every step, the stabilised preset's earlier default; the same runs as the row above where SSOR is taken). The first 0.05 s is the column starting to fall: the systems are the hydrostatic-like ones of the start, so read the iteration counts as those of that phase.\n",
        Path::new(&plan.scene)
            .file_name()
            .map_or(plan.scene.clone(), |n| n.to_string_lossy().to_string())
    );
    let mut t = Table::new(
        "variant | dr (m) | t end (s) | particles | steps | wall s | us / step | \
         us / particle-step | PPE its / step | solve share | peak RSS MB | fault"
            .split(" | "),
    );
    for r in rows {
        t.row([
            r.variant.clone(),
            r.spacing_m.to_string(),
            r.end_time_s.to_string(),
            r.particles.to_string(),
            r.steps.to_string(),
            format!("{:.2}", r.wall_s),
            format!("{:.0}", r.us_per_step),
            format!("{:.3}", r.us_per_particle_step),
            format!("{:.1}", r.ppe_iterations),
            format!("{:.0} %", 100.0 * r.solve_share),
            format!("{:.1}", r.peak_rss_mb),
            r.fault
                .clone()
                .unwrap_or(isph_harness::format::NO_VALUE.into()),
        ]);
    }
    t.write_to(&mut s);
    let _ = writeln!(
        s,
        "\n**Growth** (least-squares slopes on log axes over every spacing of the table; 0 = independent of N, 1 = proportional):\n"
    );
    let mut t = Table::new(
        "variant | us / particle-step vs N | PPE its / step vs N | peak memory vs N | \
         PPE its at dr 0.0015 / at dr 0.006 | at dr 0.00075 / at dr 0.006"
            .split(" | "),
    );
    for v in &plan.variants {
        let mine: Vec<&ScalingRow> = rows.iter().filter(|r| r.variant == v.name).collect();
        let pts = |f: &Measure| -> Vec<(f64, f64)> {
            mine.iter().map(|r| (r.particles as f64, f(r))).collect()
        };
        let ratio_at = |dr: f64| match (
            mine.iter().find(|r| r.spacing_m == 0.006),
            mine.iter().find(|r| r.spacing_m == dr),
        ) {
            (Some(c), Some(f)) => format!(
                "{:.2} ({:.1} / {:.1})",
                f.ppe_iterations / c.ppe_iterations,
                f.ppe_iterations,
                c.ppe_iterations
            ),
            _ => isph_harness::format::NO_VALUE.into(),
        };
        let slope = |f: &Measure| format!("{:.2}", loglog_slope(&pts(f)));
        t.row([
            v.name.clone(),
            slope(&|r| r.us_per_particle_step),
            slope(&|r| r.ppe_iterations),
            slope(&|r| r.peak_rss_mb),
            ratio_at(0.0015),
            ratio_at(0.00075),
        ]);
    }
    t.write_to(&mut s);
    let _ = writeln!(s, "\n![cost against particle count](figures/scaling.png)");
    s
}

/// One figure panel's quantity.
type Measure = dyn Fn(&ScalingRow) -> f64;

/// Blue, orange, green, red.
const COLORS: [RGBColor; 4] = [PALETTE[0], PALETTE[3], PALETTE[2], PALETTE[1]];

fn figure(path: &Path, rows: &[ScalingRow], variants: &[Variant]) -> Result<(), String> {
    isph_harness::plots::register_fonts();
    let tmp = path.with_extension("tmp.png");
    let panels: [(&str, &Measure); 4] = [
        ("time per step (ms)", &|r| r.us_per_step / 1e3),
        ("time per particle-step (us)", &|r| r.us_per_particle_step),
        ("PPE iterations per step", &|r| r.ppe_iterations),
        ("peak memory (MB)", &|r| r.peak_rss_mb),
    ];
    let r = (|| -> PlotResult {
        let root = BitMapBackend::new(&tmp, (1400, 1000)).into_drawing_area();
        root.fill(&WHITE)?;
        let areas = root.split_evenly((2, 2));
        let (n_lo, n_hi) = rows.iter().fold((f64::INFINITY, 0.0f64), |(lo, hi), r| {
            (lo.min(r.particles as f64), hi.max(r.particles as f64))
        });
        for (p, (area, (label, f))) in areas.iter().zip(panels).enumerate() {
            let vals: Vec<f64> = rows
                .iter()
                .map(f)
                .filter(|v| *v > 0.0 && v.is_finite())
                .collect();
            let lo = vals.iter().cloned().fold(f64::INFINITY, f64::min) / 1.5;
            let hi = vals.iter().cloned().fold(0.0, f64::max) * 1.5;
            let mut chart = ChartBuilder::on(area)
                .caption(label, ("sans-serif", 20))
                .margin(12)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(
                    ((n_lo / 1.3)..(n_hi * 1.3)).log_scale(),
                    (lo.max(1e-6)..hi.max(1e-5)).log_scale(),
                )?;
            chart
                .configure_mesh()
                .x_desc("particles")
                .y_labels(10)
                .x_label_formatter(&|x| format!("{x:.0}"))
                .y_label_formatter(&|y| {
                    if *y >= 10.0 {
                        format!("{y:.0}")
                    } else {
                        format!("{y:.2}")
                    }
                })
                .label_style(("sans-serif", 14))
                .draw()?;
            for (k, v) in variants.iter().enumerate() {
                let pts: Vec<(f64, f64)> = rows
                    .iter()
                    .filter(|r| r.variant == v.name)
                    .map(|r| (r.particles as f64, f(r)))
                    .filter(|p| p.1 > 0.0 && p.1.is_finite())
                    .collect();
                let c = COLORS[k % COLORS.len()];
                chart
                    .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))?
                    .label(v.name.as_str())
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], c.stroke_width(2))
                    });
                chart.draw_series(pts.iter().map(|&p| Circle::new(p, 4, c.filled())))?;
            }
            if p > 0 {
                continue;
            }
            chart
                .configure_series_labels()
                .position(SeriesLabelPosition::UpperLeft)
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 13))
                .draw()?;
        }
        root.present()?;
        Ok(())
    })();
    r.map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The shipped file gives the cases the report was made with when they
    /// were Rust constants.
    #[test]
    fn the_shipped_scaling_file_gives_the_old_cases() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let plan = load_plan(&root).unwrap();
        assert_eq!(plan.kernel, KernelKind::Cubic);
        assert!(root.join("studies").join(&plan.scene).is_file());
        let names: Vec<&str> = plan.variants.iter().map(|v| v.name.as_str()).collect();
        assert_eq!(
            names,
            [
                "paper (SSOR)",
                "paper (AMG)",
                "stabilised (auto: SSOR < 10,000 unknowns <= AMG)",
                "stabilised, AMG rebuilt every step"
            ]
        );
        assert_eq!(
            plan.variants[1].overrides,
            [
                "numerics.scheme=\"paper\"",
                "numerics.ppe_preconditioner=\"amg\""
            ]
        );
        assert_eq!(
            plan.variants[3].overrides,
            [
                "numerics.scheme=\"stabilised\"",
                "numerics.ppe_amg_reuse=\"none\""
            ]
        );
        let full: Vec<(f64, f64)> = plan
            .spacings
            .iter()
            .map(|c| (c.spacing_m, c.end_time_s))
            .collect();
        assert_eq!(
            full,
            [
                (0.008, 0.05),
                (0.006, 0.05),
                (0.004, 0.05),
                (0.003, 0.05),
                (0.002, 0.05),
                (0.0015, 0.05),
                (0.001, 0.015),
                (0.00075, 0.015)
            ]
        );
        let quick: Vec<f64> = plan
            .spacings
            .iter()
            .filter(|c| c.quick)
            .map(|c| c.spacing_m)
            .collect();
        assert_eq!(quick, [0.008, 0.006, 0.004]);
    }

    #[test]
    fn scaling_file_errors_name_the_field() {
        let base = "description = \"x\"\nscene = \"s.toml\"\nkernel = \"cubic\"\n[[variant]]\nname = \"v\"\noverrides = []\n";
        let e = parse_plan(&format!(
            "{base}[[spacing]]\nspacing_m = -1.0\nend_time_s = 0.05\n"
        ))
        .unwrap_err();
        assert!(
            e.contains("spacing[0].spacing_m") && e.contains("> 0"),
            "{e}"
        );
        let e = parse_plan(&format!(
            "{base}[[spacing]]\nspacing_m = 0.01\nend_time_s = 0.0\n"
        ))
        .unwrap_err();
        assert_eq!(e, "spacing[0].end_time_s is 0; allowed: > 0 (s)");
        let e = parse_plan(base).unwrap_err();
        assert!(e.contains("[[spacing]]"), "{e}");
        let e = parse_plan(&format!(
            "{base}[[spacing]]\nspacing_m = 0.01\nend_time_s = 0.05\nquik = true\n"
        ))
        .unwrap_err();
        assert!(e.contains("quik"), "{e}");
        let e = parse_plan(&base.replace("cubic", "cubicc")).unwrap_err();
        assert!(e.contains("cubicc") || e.contains("kernel"), "{e}");
    }

    #[test]
    fn loglog_slope_recovers_a_power_law() {
        let pts: Vec<(f64, f64)> = [1e3, 4e3, 2e4, 8e4]
            .iter()
            .map(|&n: &f64| (n, 3.0 * n.powf(0.5)))
            .collect();
        assert!((loglog_slope(&pts) - 0.5).abs() < 1e-12);
        assert!(loglog_slope(&pts[..1]).is_nan());
    }
}
