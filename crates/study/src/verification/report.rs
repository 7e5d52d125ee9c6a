//! The verification report: tables, the orders at a glance, log-log
//! figures and each case's paragraph.

use super::*;
use crate::case::Case;
use crate::plots::{color, loglog, LogLog, Marker, Points, SeriesLabelPosition};
use crate::runner::{CaseResult, Outcome};
use crate::spec::{Experiment, Study};
use crate::store::CaseData;
use isph_solver::Scene;
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

// ---------------------------------------------------------------------------
// The report

pub struct VerificationInput<'a> {
    pub study: &'a Study,
    pub quick: bool,
    pub cases: &'a [Case],
    pub data: &'a BTreeMap<String, CaseData>,
    pub failures: &'a BTreeMap<String, String>,
    pub results: &'a [CaseResult],
    pub invocation_wall_s: f64,
}

impl VerificationInput<'_> {
    /// The asymptotic tolerance and the plausible order band.
    fn tol_band(&self) -> (f64, [f64; 2]) {
        let c = &self.study.convergence;
        (c.asymptotic_tolerance, c.order_band)
    }
}

/// Spacings per reference length of an experiment: d/dr (wave), L/dr
/// (vortex), H/dr (still water).
fn reference_length(exact: &Exact, scene: &Scene) -> (f64, &'static str) {
    match exact {
        Exact::StandingWave { .. } => (scene.column.height_m, "d/dr"),
        Exact::TaylorGreen => (
            taylor_green_of(scene).map_or(scene.tank.length_m, |t| t.1),
            "L/dr",
        ),
        Exact::Hydrostatic { .. } => (scene.column.height_m, "H/dr"),
    }
}

fn fmt(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(v) if v.is_finite() => {
            if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
                format!("{v:.prec$e}")
            } else {
                format!("{v:.prec$}")
            }
        }
        _ => "-".into(),
    }
}

fn pct(v: Option<f64>) -> String {
    match v {
        Some(v) if v.is_finite() => {
            let p = 100.0 * v;
            if p.abs() < 0.01 && p != 0.0 {
                format!("{p:.1e} %")
            } else {
                format!("{p:.3} %")
            }
        }
        _ => "-".into(),
    }
}

/// A series key: (variant, kernel name).
type SeriesKey = (String, String);

/// Points of every series of one experiment and measure.
fn series_of(
    inp: &VerificationInput,
    ei: usize,
    exact: &Exact,
    mi: usize,
) -> BTreeMap<SeriesKey, Vec<Point>> {
    let mut out: BTreeMap<SeriesKey, Vec<Point>> = BTreeMap::new();
    for c in inp.cases.iter().filter(|c| c.experiment == ei) {
        let (len, _) = reference_length(exact, &c.scene);
        let m = match inp.data.get(&c.id) {
            Some(d) => measure_case(exact, c, d).swap_remove(mi),
            None => Measured::missing(
                (inp.failures.get(&c.id).cloned()).unwrap_or_else(|| "not run".into()),
            ),
        };
        let wall = inp.data.get(&c.id).map(|d| d.record.wall_s);
        out.entry((c.variant.clone(), c.kernel.name().to_string()))
            .or_default()
            .push(Point {
                dr: c.spacing_m,
                resolution: len / c.spacing_m,
                m,
                wall_s: wall,
                case_id: c.id.clone(),
            });
    }
    for v in out.values_mut() {
        v.sort_by(|a, b| b.dr.total_cmp(&a.dr));
    }
    out
}

fn short_variant(v: &str) -> String {
    if v.is_empty() {
        "-".into()
    } else {
        v.replace("numerics.", "").replace('"', "")
    }
}

/// Error against spacing on log-log axes, every series joined, with
/// reference slopes 1 and 2 (`plots::loglog`).
fn figure(
    path: &Path,
    title: &str,
    series: &BTreeMap<SeriesKey, Vec<Point>>,
) -> Result<(), String> {
    let points: Vec<Points> = series
        .iter()
        .enumerate()
        .map(|(k, ((variant, kernel), s))| Points {
            label: format!("{} {kernel}", short_variant(variant)),
            pts: s
                .iter()
                .filter_map(|p| p.m.error.map(|e| (p.dr, e)))
                .collect(),
            color: color(k),
            marker: Marker::Circle,
        })
        .collect();
    let how = LogLog {
        connect: true,
        slopes: vec![1.0, 2.0],
        pad: (1.3, 2.0),
        size: (900, 620),
        y_label_area: 70,
        legend: SeriesLabelPosition::LowerRight,
    };
    loglog(
        path,
        title,
        "dr (m)",
        "error against the exact value",
        &points,
        &how,
    )
    .map_err(|e| format!("{}: {e}", path.display()))
}

/// Write reports/<study>/README.md, results.csv and the figures.
/// The report's title, how it was made and on what machine.
fn preamble(inp: &VerificationInput) -> String {
    let study = inp.study;
    let tol = study.convergence.asymptotic_tolerance;
    let band = study.convergence.order_band;
    let mut md = String::new();
    let _ = writeln!(md, "# {}\n", study.description.trim());
    let _ = writeln!(
        md,
        "Generated by `cargo xtask study {}{}` from `{}`; methods, formulas and sources: \
         [docs/verification.md](../../docs/verification.md). Errors are relative, \
         |value / exact - 1|, except the Taylor-Green L2 velocity error, which is itself an \
         error. Orders: the least-squares slope of ln error on ln dr over every spacing (and \
         over the three finest), the error's pairwise orders (coarse pair first), and \
         Roache's GCI of the three finest solutions of the measure itself (Celik et al. \
         2008: order p, GCI of the fine pair with Fs = 1.25, and the asymptotic-range ratio \
         GCI_32 / (r^p GCI_21), asymptotic within {tol} of 1 and p in [{}, {}]).\n",
        study.name,
        if inp.quick { " --quick" } else { "" },
        study.display_path(),
        band[0],
        band[1],
    );
    let total_wall: f64 = inp.data.values().map(|d| d.record.wall_s).sum();
    let ran: f64 = inp
        .results
        .iter()
        .filter_map(|r| match &r.outcome {
            Outcome::Ran { wall_s, .. } => Some(*wall_s),
            _ => None,
        })
        .sum();
    let _ = writeln!(
        md,
        "{} cases planned, {} complete; the sum of their run times is {:.0} s ({:.1} min); \
         this invocation ran cases for {:.0} s and took {:.0} s (0 for a \
         `--report-only` run).\n",
        inp.cases.len(),
        inp.data.len(),
        total_wall,
        total_wall / 60.0,
        ran,
        inp.invocation_wall_s
    );
    crate::report::machine_table(&study.root, &mut md);
    md.push('\n');
    md
}

/// Where a measure's section is: its experiment and its definition.
struct Measure<'a> {
    ei: usize,
    exp: &'a Experiment,
    exact: &'a Exact,
    mi: usize,
    d: &'a MeasureDef,
    res_name: &'static str,
}

/// One measure's section: its table of values, its table of orders (and
/// their rows of the summary), its figure; its rows of results.csv.
fn measure_section(
    inp: &VerificationInput,
    at: &Measure,
    fig_dir: &Path,
    body: &mut String,
    csv: &mut String,
    summary: &mut String,
) {
    let Measure {
        ei,
        exp,
        exact,
        mi,
        d,
        res_name,
    } = *at;
    let (tol, band) = inp.tol_band();
    let series = series_of(inp, ei, exact, mi);
    let _ = writeln!(body, "### {}: {}\n", exp.key, d.label);
    let exact_value = |x| format!("{} {}", fmt(Some(x), 5), d.unit);
    let exact_is = d
        .exact
        .map_or("0 (the measure is an error)".into(), exact_value);
    let _ = writeln!(body, "Exact: {exact_is}.\n");
    // Table: one row per series and spacing.
    let _ = writeln!(
        body,
        "| variant | kernel | dr (m) | {res_name} | value ({}) | error | run time (s) | note |\n|---|---|---|---|---|---|---|---|",
        d.unit
    );
    for ((variant, kernel), pts) in &series {
        for p in pts {
            let _ = writeln!(
                body,
                "| {} | {kernel} | {} | {:.0} | {} | {} | {} | {} |",
                short_variant(variant),
                p.dr,
                p.resolution,
                fmt(p.m.value, 5),
                pct(p.m.error),
                fmt(p.wall_s, 1),
                p.m.note
            );
            let _ = writeln!(
                csv,
                "{},{},\"{}\",{kernel},{},{},{},{},{},{},\"{}\",{}",
                exp.key,
                d.key,
                variant.replace('"', "'"),
                p.dr,
                p.resolution,
                p.m.value.map_or(String::new(), |v| v.to_string()),
                d.exact.map_or("0".into(), |v| v.to_string()),
                p.m.error.map_or(String::new(), |v| v.to_string()),
                p.wall_s.map_or(String::new(), |v| v.to_string()),
                p.m.note.replace('"', "'"),
                p.case_id
            );
        }
    }
    body.push('\n');
    let _ = writeln!(
        body,
        "| variant | kernel | LS slope (R^2) | LS slope, 3 finest | pairwise orders | GCI p | GCI_fine | asymptotic ratio | extrapolated | verdict |\n|---|---|---|---|---|---|---|---|---|---|"
    );
    for ((variant, kernel), pts) in &series {
        let o = orders(pts, tol, band);
        let pw = o
            .pairwise
            .iter()
            .map(|v| fmt(*v, 2))
            .collect::<Vec<_>>()
            .join(", ");
        let (gp, gf, gr, gx) = match &o.gci {
            Ok(g) => (
                fmt(Some(g.order), 2),
                pct(Some(g.gci_fine)),
                fmt(Some(g.asymptotic_ratio), 3),
                fmt(Some(g.extrapolated), 5),
            ),
            Err(f) => (f.to_string(), "-".into(), "-".into(), "-".into()),
        };
        let v = verdict(pts, &o);
        let _ = writeln!(
            body,
            "| {} | {kernel} | {} | {} | {pw} | {gp} | {gf} | {gr} | {gx} | {v} |",
            short_variant(variant),
            o.slope
                .map_or("-".into(), |(s, r2)| format!("{s:.2} ({r2:.2})")),
            fmt(o.slope_fine3, 2),
        );
        let _ = writeln!(
            summary,
            "| {} | {} | {} | {kernel} | {} | {} | {gp} | {gf} | {} | {v} |",
            exp.key,
            d.key,
            short_variant(variant),
            o.slope.map_or("-".into(), |(s, _)| format!("{s:.2}")),
            fmt(o.slope_fine3, 2),
            if o.asymptotic { "yes" } else { "no" },
        );
    }
    body.push('\n');
    let name = format!("{}_{}.png", exp.key, d.key);
    match figure(
        &fig_dir.join(&name),
        &format!("{}: {} (error vs dr)", exp.key, d.label),
        &series,
    ) {
        Ok(()) => {
            let _ = writeln!(body, "![{} {}](figures/{name})\n", exp.key, d.key);
        }
        Err(e) => {
            let _ = writeln!(body, "(figure not drawn: {e})\n");
        }
    }
}

pub fn write_report(inp: &VerificationInput, out_dir: &Path) -> Result<PathBuf, String> {
    let study = inp.study;
    let fig_dir = out_dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| format!("{}: {e}", fig_dir.display()))?;
    let mut md = String::new();
    let mut csv = String::from(
        "experiment,measure,variant,kernel,spacing_m,resolution,value,exact,error,wall_s,note,case_id\n",
    );
    md.push_str(&preamble(inp));
    let mut summary = String::from(
        "| case | measure | variant | kernel | LS slope (all) | LS slope (3 finest) | GCI order p | GCI_fine | asymptotic | verdict |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut body = String::new();
    for (ei, exp) in study.experiments.iter().enumerate() {
        let Some(exact) = &exp.exact else { continue };
        let scene = &exp.scene;
        let (_, res_name) = reference_length(exact, scene);
        let _ = writeln!(body, "## {}\n", exp.title);
        let _ = writeln!(body, "{}\n", exact_text(exact, scene));
        let defs = measure_defs(exact, scene);
        for (mi, d) in defs.iter().enumerate() {
            let at = Measure {
                ei,
                exp,
                exact,
                mi,
                d,
                res_name,
            };
            measure_section(inp, &at, &fig_dir, &mut body, &mut csv, &mut summary);
        }
        let _ = writeln!(body, "{}\n", case_paragraph(inp, ei, exp, exact));
    }
    let _ = writeln!(md, "## Observed orders at a glance\n\n{summary}");
    md.push_str(&body);
    let failed: Vec<&Case> = inp
        .cases
        .iter()
        .filter(|c| !inp.data.contains_key(&c.id))
        .collect();
    if !failed.is_empty() {
        let _ = writeln!(md, "## Cases not finished\n");
        for c in failed {
            let _ = writeln!(
                md,
                "- `{}`: {}",
                c.id,
                inp.failures
                    .get(&c.id)
                    .map_or("not run (or left to another run)", |s| s.as_str())
            );
        }
        md.push('\n');
    }
    let readme = out_dir.join("README.md");
    isph_io::write_atomic(&readme, md.as_bytes())
        .map_err(|e| format!("{}: {e}", readme.display()))?;
    let rc = out_dir.join("results.csv");
    isph_io::write_atomic(&rc, csv.as_bytes()).map_err(|e| format!("{}: {e}", rc.display()))?;
    Ok(readme)
}

/// The exact solution's statement for the report.
fn exact_text(exact: &Exact, scene: &Scene) -> String {
    match exact {
        Exact::StandingWave { probe } => {
            let w = WaveExact::of(scene);
            format!(
                "Depth d = {} m, tank L = {} m, eta(x, 0) = a cos(k x) with a = {} m (a/d = {:.3}, \
                 k a = {:.4}), k = pi / L = {:.4} 1/m, k d = {:.4}, nu = {:e} m^2/s, released from \
                 rest. Linear theory: omega0 = sqrt(g k tanh(k d)) = {:.5} rad/s, T0 = {:.5} s; \
                 amplitude decay rate gamma = 2 nu k^2 (bulk, Lamb 1932 §348) + k sqrt(nu \
                 omega/2) / sinh(2 k d) (bottom Stokes layer) + sqrt(nu omega/2) (1 - 2 k d / \
                 sinh(2 k d)) / L (the two side walls) = {:.5} + {:.5} + {:.5} = {:.5} 1/s. \
                 Measured on the probe `{probe}` (water height at the left wall: the top of the \
                 first particle column plus dr/2).",
                w.depth,
                w.length,
                w.amplitude,
                w.amplitude / w.depth,
                w.k * w.amplitude,
                w.k,
                w.k * w.depth,
                scene.fluid.kinematic_viscosity_m2_s,
                w.omega,
                w.period,
                w.gamma_bulk,
                w.gamma_bottom,
                w.gamma_walls,
                w.gamma()
            )
        }
        Exact::TaylorGreen => {
            let (u, l, nu) = taylor_green_of(scene).unwrap_or((0.0, 1.0, 0.0));
            format!(
                "Periodic square L = {l} m, U = {u} m/s, nu = {nu} m^2/s (Re = U L / nu = {:.0}), \
                 no gravity, no walls, no free surface. u = -U cos(2 pi x/L) sin(2 pi y/L) F, \
                 v = U sin(2 pi x/L) cos(2 pi y/L) F, F = exp(-8 pi^2 nu t / L^2); the kinetic \
                 energy decays as F^2, at the rate 16 pi^2 nu / L^2 = {:.5} 1/s. The pressure \
                 level of the pure-Neumann PPE is fixed by removing the mean of the source and of \
                 the solution (mean p = {} Pa).",
                u * l / nu.max(1e-300),
                16.0 * PI * PI * nu / (l * l),
                scene.numerics.periodic_pressure_level_pa
            )
        }
        Exact::Hydrostatic { probe, window_s } => format!(
            "Still water of depth H = {} m in a {} m tank: the bottom pressure is rho0 g H = {:.3} \
             Pa. Measured: the mean of `{probe}` (Shepard average at the bottom face) over \
             t = {} .. {} s.",
            scene.column.height_m,
            scene.tank.length_m,
            scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * scene.column.height_m,
            window_s[0],
            window_s[1]
        ),
    }
}

/// The case's paragraph: what order each series shows, plainly.
fn case_paragraph(inp: &VerificationInput, ei: usize, exp: &Experiment, exact: &Exact) -> String {
    let defs = measure_defs(exact, &exp.scene);
    let (tol, band) = inp.tol_band();
    let mut s = format!("**{}, in short.** ", exp.key);
    for (mi, d) in defs.iter().enumerate() {
        let series = series_of(inp, ei, exact, mi);
        let mut orders_txt = Vec::new();
        let (mut stalls, mut none, mut asym) = (Vec::new(), Vec::new(), 0);
        for ((v, k), pts) in &series {
            let name = format!("{} {k}", short_variant(v));
            let o = orders(pts, tol, band);
            let finest = pts.last().and_then(|p| p.m.error);
            match o.slope {
                Some((slope, _)) => {
                    orders_txt.push(format!("{name} {slope:.2} (finest error {})", pct(finest)))
                }
                None => none.push(name.clone()),
            }
            let last = o.pairwise.last().copied().flatten();
            if o.slope.is_some() && last.is_none_or(|l| l < 0.3) {
                stalls.push(name);
            }
            asym += usize::from(o.asymptotic);
        }
        let _ = write!(s, "{}: ", d.label);
        let faulted = series
            .values()
            .flatten()
            .filter(|p| p.m.note.contains("fault at"))
            .count();
        if faulted > 0 {
            let _ = write!(
                s,
                "{faulted} of {} cases faulted before the end time (their values are over the \
                 time reached, see the notes); ",
                series.values().map(|v| v.len()).sum::<usize>()
            );
        }
        if !orders_txt.is_empty() {
            let _ = write!(
                s,
                "observed order (least-squares slope of the error over the four spacings) {}",
                orders_txt.join(", ")
            );
        }
        if !none.is_empty() {
            let _ = write!(
                s,
                "; no order for {} (too few values: faults)",
                none.join(", ")
            );
        }
        if orders_txt.is_empty() {
            // nothing more to say
        } else if stalls.is_empty() {
            s.push_str("; the finest pair still converges in every series with an order");
        } else {
            let _ = write!(
                s,
                "; the error stops falling (or grows) at the finest pair for {}: consistent \
                 with a floor of the particle-sum error, which depends on dr / h and is not \
                 reduced at h/dr = 1.2 fixed (these data alone cannot tell it from noise in \
                 the measure)",
                stalls.join(", ")
            );
        }
        let _ = write!(
            s,
            "; {asym} of {} series in the asymptotic range by the GCI check. ",
            series.len()
        );
    }
    s.trim_end().to_string()
}
