//! reports/<study>/README.md and its figures.

use crate::analysis::{self, ErrorConvergence, ResultRow, SelfConvergence};
use crate::case::Case;
use crate::convergence::in_asymptotic_range;
use crate::plots::{self, color, Line, Marker, Panel, Points};
use crate::runner::{CaseResult, Outcome};
use crate::spec::{Experiment, Reference, Role, Study};
use crate::store::{self, CaseData};
use isph_solver::KernelKind;
use polars::prelude::DataFrame;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct ReportInput<'a> {
    pub study: &'a Study,
    pub quick: bool,
    pub cases: &'a [Case],
    pub data: &'a BTreeMap<String, CaseData>,
    pub failures: &'a BTreeMap<String, String>,
    pub rows: &'a [ResultRow],
    pub frame: &'a DataFrame,
    pub results: &'a [CaseResult],
    pub invocation_wall_s: f64,
    pub shard: Option<(usize, usize)>,
    /// Cases run at once.
    pub jobs: usize,
}

fn f(v: f64, prec: usize) -> String {
    if v.is_finite() {
        let s = format!("{v:.prec$}");
        // no "-0.00"
        match s.strip_prefix('-') {
            Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
            _ => s,
        }
    } else {
        "–".into()
    }
}

fn fo(v: Option<f64>, prec: usize) -> String {
    v.map_or("–".into(), |v| f(v, prec))
}

/// CPU model, logical CPUs, memory, git commit, UTC date, solver.
pub fn machine_facts(root: &Path) -> Vec<(String, String)> {
    let mut v = isph_harness::machine::facts(root);
    v.push((
        "solver".into(),
        format!(
            "{} (source hash {}, part of every case id)",
            isph_solver::SOLVER_VERSION,
            crate::case::solver_source_hash()
        ),
    ));
    v
}

/// The kernel of the paper-layout tables: cubic if the study has it.
fn table_kernel(study: &Study) -> KernelKind {
    if study.kernels.contains(&KernelKind::Cubic) {
        KernelKind::Cubic
    } else {
        study.kernels[0]
    }
}

fn paper_value(
    paper: &serde_json::Value,
    table: &str,
    row: &str,
    metric: &str,
    dr: f64,
) -> Option<f64> {
    let spacings = paper.get("spacings_m")?.as_array()?;
    let k = spacings
        .iter()
        .position(|s| s.as_f64().is_some_and(|s| (s - dr).abs() < 1e-9))?;
    paper.get(table)?.get(row)?.get(metric)?.get(k)?.as_f64()
}

fn paper_cpu(paper: &serde_json::Value, key: &str, dr: f64) -> Option<f64> {
    let spacings = paper.get("spacings_m")?.as_array()?;
    let k = spacings
        .iter()
        .position(|s| s.as_f64().is_some_and(|s| (s - dr).abs() < 1e-9))?;
    let t3 = paper
        .as_object()?
        .iter()
        .find(|(k, _)| k.starts_with("table3"))?
        .1;
    t3.get(key)?.get(k)?.as_f64()
}

fn paper_particles(paper: &serde_json::Value, key: &str, dr: f64) -> Option<f64> {
    let spacings = paper.get("spacings_m")?.as_array()?;
    let k = spacings
        .iter()
        .position(|s| s.as_f64().is_some_and(|s| (s - dr).abs() < 1e-9))?;
    paper.get("particle_counts")?.get(key)?.get(k)?.as_f64()
}

fn kernel_key(k: KernelKind) -> String {
    format!("{}_spline", k.name())
}

struct Ctx<'a> {
    input: &'a ReportInput<'a>,
    paper: serde_json::Value,
    spacings: Vec<f64>,
    out_dir: PathBuf,
}

impl<'a> Ctx<'a> {
    fn row(
        &self,
        exp: &str,
        variant: &str,
        kernel: KernelKind,
        dr: f64,
        probe: &str,
        reference: &str,
    ) -> Option<&'a ResultRow> {
        self.input.rows.iter().find(|r| {
            r.experiment == exp
                && r.variant == variant
                && r.kernel == kernel.name()
                && (r.spacing_m - dr).abs() < 1e-12
                && r.probe == probe
                && r.reference == reference
        })
    }
    fn case(
        &self,
        exp_index: usize,
        variant: &str,
        kernel: KernelKind,
        dr: f64,
    ) -> Option<&'a Case> {
        self.input.cases.iter().find(|c| {
            c.experiment == exp_index
                && c.variant == variant
                && c.kernel == kernel
                && (c.spacing_m - dr).abs() < 1e-12
        })
    }
    fn data(&self, case: Option<&Case>) -> Option<&'a CaseData> {
        case.and_then(|c| self.input.data.get(&c.id))
    }
    fn variants(&self) -> Vec<String> {
        let mut v: Vec<String> = self.input.cases.iter().map(|c| c.variant.clone()).collect();
        v.sort();
        v.dedup();
        v
    }
}

/// Model series of a probe in plot units (T = t sqrt(2g/L), value / L).
fn plot_series(d: &CaseData, probe: &str, l: f64, g: f64) -> Vec<(f64, f64)> {
    let k = (2.0 * g / l).sqrt();
    match d.probe(probe) {
        Some(v) => {
            d.t.iter()
                .zip(v)
                .filter(|(t, v)| t.is_finite() && v.is_finite())
                .map(|(t, v)| (t * k, v / l))
                .collect()
        }
        None => Vec::new(),
    }
}

/// Reference points in plot units; (inside window, outside window).
type Pts = Vec<(f64, f64)>;

fn plot_reference(r: &Reference, exp: &Experiment) -> (Pts, Pts) {
    let s = &exp.scene;
    let l = s.column.width_m;
    let g = s.fluid.gravity_m_s2;
    let ft = r.time_unit.factor(s);
    let fv = r.value_unit.factor(s);
    let k = (2.0 * g / l).sqrt();
    let conv = |t: f64, v: f64| (t / ft * k, v / fv / l);
    let (wt, wv) = r.window_points(s);
    let inside: Vec<(f64, f64)> = wt.iter().zip(&wv).map(|(t, v)| conv(*t, *v)).collect();
    let outside =
        r.t.iter()
            .zip(&r.v)
            .filter(|(t, _)| !wt.contains(t))
            .map(|(t, v)| conv(*t, *v))
            .collect();
    (inside, outside)
}

const MARKERS: [Marker; 4] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Cross,
];

fn reference_points(exp: &Experiment, probe: &str) -> (Vec<Points>, Vec<Line>) {
    let mut pts = Vec::new();
    let mut lines = Vec::new();
    if let Some(p) = exp.probes.iter().find(|p| p.name == probe) {
        for (k, r) in p.references.iter().enumerate() {
            let (inside, outside) = plot_reference(r, exp);
            if r.role == Role::Peer {
                let mut all = inside.clone();
                all.extend(outside);
                all.sort_by(|a, b| a.0.total_cmp(&b.0));
                lines.push(Line {
                    label: format!("{} (peer model, not scored)", r.name),
                    pts: all,
                    color: plots::RGBColor(120, 120, 120),
                    width: 1,
                    dots: false,
                });
                continue;
            }
            let c = [
                plots::RGBColor(0, 0, 0),
                plots::RGBColor(150, 60, 0),
                plots::RGBColor(100, 0, 150),
                plots::RGBColor(0, 110, 110),
            ][k % 4];
            pts.push(Points {
                label: format!("{} ({})", r.name, r.role.name()),
                pts: inside,
                color: c,
                marker: MARKERS[k % MARKERS.len()],
            });
            if !outside.is_empty() {
                pts.push(Points {
                    label: format!("{} outside its window", r.name),
                    pts: outside,
                    color: plots::RGBColor(170, 170, 170),
                    marker: MARKERS[k % MARKERS.len()],
                });
            }
        }
    }
    // The primary reference last, on top.
    pts.reverse();
    (pts, lines)
}

fn figures(ctx: &Ctx, variant: &str, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let study = ctx.input.study;
    let kt = table_kernel(study);
    let vtag = if variant.is_empty() {
        String::new()
    } else {
        format!("_v{:08x}", crate::case::fnv1a64(variant.as_bytes()) as u32)
    };
    let fig_dir = ctx.out_dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| {
        format!(
            "{}: cannot create the figures folder: {e}",
            fig_dir.display()
        )
    })?;
    let mut scatter: Vec<Points> = Vec::new();
    for (ei, exp) in study.experiments.iter().enumerate() {
        let l = exp.scene.column.width_m;
        let g = exp.scene.fluid.gravity_m_s2;
        let fig = |k: &str| {
            exp.paper
                .figures
                .get(k)
                .map(|n| format!(" (paper Fig. {n})"))
                .unwrap_or_default()
        };
        let t_label = "T = t sqrt(2g/L)";
        let _ = writeln!(md, "\n### {}\n", exp.title);
        // Front for all spacings.
        let front = exp.probes.iter().find(|p| p.name == "front_x_m");
        if let Some(probe) = front {
            let mut panel = Panel {
                title: format!("{}: surge front, {} kernel", exp.key, kt.name()),
                x_desc: t_label.into(),
                y_desc: "Z = x_front / L".into(),
                ..Default::default()
            };
            for (k, dr) in ctx.spacings.iter().enumerate() {
                if let Some(d) = ctx.data(ctx.case(ei, variant, kt, *dr)) {
                    panel.lines.push(Line {
                        label: format!("dr = {dr} m"),
                        pts: plot_series(d, &probe.name, l, g),
                        color: color(k),
                        width: 2,
                        dots: false,
                    });
                }
            }
            let (pts, lines) = reference_points(exp, &probe.name);
            panel.points = pts;
            panel.lines.extend(lines);
            let t_max = probe
                .references
                .iter()
                .filter(|r| r.role != Role::Peer)
                .flat_map(|r| plot_reference(r, exp).0)
                .map(|p| p.0)
                .fold(0.0f64, f64::max);
            panel.x_range = Some((0.0, (t_max * 1.3).max(1.0)));
            panel.y_range = Some((0.0, exp.scene.tank.length_m / l * 1.08));
            let name = format!("front_{}{vtag}.png", exp.key);
            plots::line_panels(&fig_dir.join(&name), &[panel], (900, 600))?;
            let _ = writeln!(md, "![front]({})\n\n*Surge front against T for every spacing{}; black markers: the references inside their valid window, grey: outside it.*\n", format_args!("figures/{name}"), fig("front"));
        }
        // Gauge and left-wall heights.
        let mut panels = Vec::new();
        for probe in exp
            .probes
            .iter()
            .filter(|p| p.name != "front_x_m" && p.name.ends_with("_height_m"))
        {
            let mut panel = Panel {
                title: format!("{}: {}", exp.key, probe.label),
                x_desc: t_label.into(),
                y_desc: "h / L".into(),
                ..Default::default()
            };
            for (k, dr) in ctx.spacings.iter().enumerate() {
                if let Some(d) = ctx.data(ctx.case(ei, variant, kt, *dr)) {
                    panel.lines.push(Line {
                        label: format!("dr = {dr} m"),
                        pts: plot_series(d, &probe.name, l, g),
                        color: color(k),
                        width: 2,
                        dots: false,
                    });
                }
            }
            let (pts, lines) = reference_points(exp, &probe.name);
            if pts.is_empty() {
                panel.title.push_str(" (no published reference)");
            }
            panel.points = pts;
            panel.lines.extend(lines);
            panel.x_range = Some((
                0.0,
                exp.end_time_s(study, &exp.scene)
                    .unwrap_or(exp.scene.end_time_s)
                    * (2.0 * g / l).sqrt(),
            ));
            panels.push(panel);
        }
        if !panels.is_empty() {
            let name = format!("heights_{}{vtag}.png", exp.key);
            plots::line_panels(&fig_dir.join(&name), &panels, (720, 520))?;
            let _ = writeln!(md, "![heights](figures/{name})\n\n*Water heights against T{}: gauges (no published record exists, model only) and the residual height at the left wall.*\n", fig("heights"));
        }
        // Kernels at the kernel-table spacing.
        let kdr = exp.paper.kernel_spacing_m.unwrap_or(0.006);
        if let Some(probe) = front {
            let mut panel = Panel {
                title: format!("{}: surge front by kernel, dr = {kdr} m", exp.key),
                x_desc: t_label.into(),
                y_desc: "Z = x_front / L".into(),
                ..Default::default()
            };
            for (k, kern) in study.kernels.iter().enumerate() {
                if let Some(d) = ctx.data(ctx.case(ei, variant, *kern, kdr)) {
                    panel.lines.push(Line {
                        label: kern.name().to_string(),
                        pts: plot_series(d, &probe.name, l, g),
                        color: color(k),
                        width: 2,
                        dots: false,
                    });
                }
            }
            if !panel.lines.is_empty() {
                let (pts, _) = reference_points(exp, &probe.name);
                panel.points = pts;
                panel.x_range = Some((0.0, 4.5));
                panel.y_range = Some((0.0, exp.scene.tank.length_m / l * 1.08));
                let name = format!("kernels_{}{vtag}.png", exp.key);
                plots::line_panels(&fig_dir.join(&name), &[panel], (900, 600))?;
                let _ = writeln!(
                    md,
                    "![kernels](figures/{name})\n\n*The three kernels at dr = {kdr} m{}.*\n",
                    fig("kernels")
                );
            }
        }
        // Error against spacing (bars).
        let mut groups = Vec::new();
        let mut series: Vec<(String, Vec<Option<f64>>)> = Vec::new();
        let mut sorted = ctx.spacings.clone();
        sorted.sort_by(|a, b| b.total_cmp(a));
        for dr in &sorted {
            groups.push(format!("dr = {dr} m"));
        }
        for probe in &exp.probes {
            for r in probe.scored().filter(|r| r.role == Role::Primary) {
                for (metric, label) in [("mre", "MRE %"), ("nrmse", "NRMSE %")] {
                    let vals = sorted
                        .iter()
                        .map(|dr| {
                            ctx.row(&exp.key, variant, kt, *dr, &probe.name, &r.name)
                                .map(|x| {
                                    if metric == "mre" {
                                        x.mre_pct
                                    } else {
                                        x.nrmse_pct
                                    }
                                })
                                .filter(|v| v.is_finite())
                        })
                        .collect();
                    series.push((format!("{} {label} vs {}", probe.label, r.name), vals));
                }
            }
        }
        if series.iter().any(|s| s.1.iter().any(|v| v.is_some())) {
            let name = format!("error_bars_{}{vtag}.png", exp.key);
            plots::bar_chart(
                &fig_dir.join(&name),
                &format!("{}: error against spacing, {} kernel", exp.key, kt.name()),
                "error (%)",
                &groups,
                &series,
            )?;
            let _ = writeln!(md, "![error bars](figures/{name})\n\n*Error against spacing (paper Fig. 12), against the primary references.*\n");
        }
        // Snapshots of the finest cubic case.
        let finest = ctx.spacings.iter().copied().fold(f64::INFINITY, f64::min);
        if let Some(d) = ctx.data(ctx.case(ei, variant, kt, finest)) {
            let mut panels = Vec::new();
            for p in &d.snapshots {
                if let Ok((t, pts)) = store::read_snapshot_points(p) {
                    panels.push((
                        format!("t = {t:.3} s, T = {:.2}", t * (2.0 * g / l).sqrt()),
                        pts,
                    ));
                }
            }
            if !panels.is_empty() {
                let name = format!("snapshots_{}{vtag}.png", exp.key);
                let ext = (
                    exp.scene.tank.length_m / l,
                    exp.scene.tank.height_m.min(exp.scene.column.height_m * 2.0) / l,
                );
                plots::snapshot_panels(
                    &fig_dir.join(&name),
                    &format!(
                        "{}: particles coloured by pressure, dr = {finest} m, {} kernel",
                        exp.key,
                        kt.name()
                    ),
                    &panels,
                    ext,
                    l,
                )?;
                let _ = writeln!(md, "![snapshots](figures/{name})\n\n*Particles at the photograph times{}; fluid coloured by pressure, walls grey.*\n", fig("snapshots"));
            }
        }
        // Run time against error.
        if let Some(probe) = front {
            if let Some(r) = probe.primary() {
                for (k, kern) in study.kernels.iter().enumerate() {
                    let pts: Vec<(f64, f64)> = ctx
                        .spacings
                        .iter()
                        .filter_map(|dr| {
                            ctx.row(&exp.key, variant, *kern, *dr, &probe.name, &r.name)
                        })
                        .map(|x| (x.wall_s, x.mre_pct))
                        .collect();
                    scatter.push(Points {
                        label: format!("{} {}", exp.key, kern.name()),
                        pts,
                        color: color(k),
                        marker: MARKERS[ei % MARKERS.len()],
                    });
                }
            }
        }
    }
    if scatter.iter().any(|s| !s.pts.is_empty()) {
        let name = format!("time_vs_error{vtag}.png");
        plots::loglog_scatter(
            &fig_dir.join(&name),
            "Run time against front error",
            "wall time (s)",
            "front MRE vs primary reference (%)",
            &scatter,
        )?;
        let _ = writeln!(md, "### Run time against error\n\n![time vs error](figures/{name})\n\n*Each point a case; finer spacing costs more time. Log axes.*\n");
    }
    Ok(())
}

/// The verdict on the asymptotic range: Roache's ratio within `tol` of 1
/// and an observed order inside the plausible band (a p far above the
/// scheme's formal order means the three values only happen to line up).
fn asym_sentence(ratio: f64, order: f64, tol: f64, band: (f64, f64)) -> String {
    let ok_ratio = in_asymptotic_range(ratio, tol);
    let ok_order = order >= band.0 && order <= band.1;
    match (ok_ratio, ok_order) {
        (true, true) => "in the asymptotic range".into(),
        (true, false) => format!(
            "not in the asymptotic range: Roache's ratio is near 1, but p = {order:.2} is outside the plausible band {} .. {} for this scheme",
            band.0, band.1
        ),
        (false, _) => "not in the asymptotic range".into(),
    }
}

/// A variant's label in a table cell ("default" for none).
fn variant_label(v: &str) -> String {
    if v.is_empty() {
        "default".into()
    } else {
        format!("`{v}`")
    }
}

/// " (variant)" after an experiment's key, or nothing.
fn variant_suffix(v: &str) -> String {
    if v.is_empty() {
        String::new()
    } else {
        format!(" ({v})")
    }
}

fn convergence_section(
    ctx: &Ctx,
    md: &mut String,
    ec: &[ErrorConvergence],
    sc: &[SelfConvergence],
) {
    let tol = ctx.input.study.convergence.asymptotic_tolerance;
    let band = (
        ctx.input.study.convergence.order_band[0],
        ctx.input.study.convergence.order_band[1],
    );
    let _ = writeln!(md, "## Convergence\n");
    let _ = writeln!(md, "Against the experiments: E(dr) proportional to dr^n. *Pairwise* is the paper's ln(E1/E2)/ln(dr1/dr2) between successive spacings; *slope* is the least-squares fit of ln E on ln dr over every spacing; *GCI* is Roache's grid convergence index from the three finest spacings (observed order p solved as in Celik et al. 2008 for unequal ratios, safety factor 1.25), with Roache's asymptotic-range check GCI_23 / (r21^p GCI_12), which is 1 in the asymptotic range (here: within {tol}); with three points and a solved p this ratio equals E(finest)/E(next), i.e. it asks whether refinement still changes the quantity. With four spacings the order is also solved from the three coarsest: agreement of the two orders (within {:.0} %) is a second, independent sign of the asymptotic range. GCI fine % is relative to the finest value (Fs = 1.25). Errors against measurements contain the experiment's own error and need not fall to zero, so their order is a descriptive number, not the solver's order of accuracy.\n", 200.0 * tol);
    if let Some(o) = ctx.paper.get("reported_convergence_order") {
        let _ = writeln!(md, "The paper reports n = {} in its text and {} in its conclusion ({}); ln(56.7/17.7)/ln(8/3) = {:.2}.\n", o.get("text").map(|v| v.to_string()).unwrap_or_default(), o.get("conclusion").map(|v| v.to_string()).unwrap_or_default(), o.get("from").and_then(|v| v.as_str()).unwrap_or(""), (56.7f64 / 17.7).ln() / (8.0f64 / 3.0).ln());
    }
    let _ = writeln!(md, "| experiment | variant | kernel | probe | reference | measure | E by spacing (coarse → fine) | pairwise orders | slope (R²) | GCI p (3 finest) | p (3 coarsest) | E at dr → 0 (Richardson) | GCI fine % | asymptotic ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut sentences = Vec::new();
    for e in ec {
        let es = e
            .points
            .iter()
            .map(|(d, v)| format!("{d}: {v:.2}"))
            .collect::<Vec<_>>()
            .join(", ");
        let pw = e
            .pairwise
            .iter()
            .map(|(_, _, p)| fo(*p, 2))
            .collect::<Vec<_>>()
            .join(", ");
        let slope = e
            .slope
            .map_or("–".into(), |(s, r2)| format!("{s:.2} ({r2:.2})"));
        let (p, ext, gf, ar) = match &e.gci {
            Some(Ok(g)) => (
                f(g.order, 2),
                f(g.extrapolated, 2),
                f(g.gci_fine * 100.0, 1),
                f(g.asymptotic_ratio, 3),
            ),
            Some(Err(fail)) => (fail.to_string(), "–".into(), "–".into(), "–".into()),
            None => (
                "needs 3 spacings".into(),
                "–".into(),
                "–".into(),
                "–".into(),
            ),
        };
        let pc = match &e.gci_coarse_triple {
            Some(Ok(g)) => f(g.order, 2),
            Some(Err(fail)) => fail.to_string(),
            None => "–".into(),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {es} | {pw} | {slope} | {p} | {pc} | {ext} | {gf} | {ar} |",
            e.experiment,
            variant_label(&e.variant),
            e.kernel,
            e.probe,
            e.reference,
            e.metric
        );
        if e.metric == "mre_pct" {
            let head = format!(
                "{}{} {} {} against {}",
                e.experiment,
                variant_suffix(&e.variant),
                e.kernel,
                e.probe,
                e.reference
            );
            let s = match &e.gci {
                Some(Ok(g)) => {
                    let consistent = match &e.gci_coarse_triple {
                        Some(Ok(c)) => {
                            let agree = ((c.order - g.order) / g.order).abs() <= 2.0 * tol;
                            format!(
                                "; the three coarsest give p = {:.2}, {}",
                                c.order,
                                if agree {
                                    "consistent"
                                } else {
                                    "inconsistent, so the coarse spacings are outside the asymptotic range"
                                }
                            )
                        }
                        Some(Err(fail)) => format!("; the three coarsest give no order ({fail})"),
                        None => String::new(),
                    };
                    format!("{head}: observed order {:.2} from the three finest spacings{consistent}. Roache's ratio {:.3}: {}; the Richardson estimate of the MRE at dr → 0 is {:.2} % (the part of the error that refinement does not remove).", g.order, g.asymptotic_ratio, asym_sentence(g.asymptotic_ratio, g.order, tol, band), g.extrapolated)
                }
                Some(Err(fail)) => format!("{head}: no GCI, {fail}; not in the asymptotic range."),
                None => format!("{head}: fewer than three spacings, no GCI."),
            };
            sentences.push(s);
        }
    }
    let _ = writeln!(md);
    for s in sentences {
        let _ = writeln!(md, "- {s}");
    }
    let _ = writeln!(md, "\n### The model against itself\n\nEach spacing against the finest run of the same kernel, on the common sample grid up to the end of the probe's reference window (or of the run): RMS difference over the finest run's range, %. This is free of experimental error and tells whether the solver converges at all. *Order (3 finest)* comes from the RMS differences of successive solutions; *Richardson* is the resulting estimate of the finest run's own discretisation error (% of range); the last columns are the GCI of the probe's time mean over the window.\n");
    let _ = writeln!(md, "| experiment | variant | kernel | probe | window end (s) | difference to finest, by spacing | slope (R²) | order (3 finest) | Richardson error of finest % | time-mean GCI p | GCI fine % | asymptotic ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
    let mut sent = Vec::new();
    for s in sc {
        let d = s
            .diff_to_finest
            .iter()
            .map(|(dr, v)| format!("{dr}: {v:.2}"))
            .collect::<Vec<_>>()
            .join(", ");
        let slope = s
            .slope
            .map_or("–".into(), |(a, r2)| format!("{a:.2} ({r2:.2})"));
        let o3 = match &s.order_three_finest {
            Some(Ok(p)) => f(*p, 2),
            Some(Err(e)) => e.to_string(),
            None => "needs 3 spacings".into(),
        };
        let (gp, gf, ar) = match &s.mean_gci {
            Some(Ok(g)) => (
                f(g.order, 2),
                f(g.gci_fine * 100.0, 3),
                f(g.asymptotic_ratio, 3),
            ),
            Some(Err(e)) => (e.to_string(), "–".into(), "–".into()),
            None => ("needs 3 spacings".into(), "–".into(), "–".into()),
        };
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {d} | {slope} | {o3} | {} | {gp} | {gf} | {ar} |",
            s.experiment,
            variant_label(&s.variant),
            s.kernel,
            s.probe,
            f(s.t_end_s, 3),
            fo(s.richardson_error_pct, 2)
        );
        if let Some(Ok(g)) = &s.mean_gci {
            sent.push(format!(
                "{}{} {} {} (time mean): p = {:.2}, {}.",
                s.experiment,
                variant_suffix(&s.variant),
                s.kernel,
                s.probe,
                g.order,
                asym_sentence(g.asymptotic_ratio, g.order, tol, band)
            ));
        }
    }
    let _ = writeln!(md);
    for s in sent {
        let _ = writeln!(md, "- {s}");
    }
    let _ = writeln!(md);
}

pub fn write_report(
    input: &ReportInput,
    out_dir: &Path,
) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let study = input.study;
    let paper: serde_json::Value = match &study.paper_tables {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p)?)?,
        None => serde_json::Value::Null,
    };
    let mut spacings: Vec<f64> = input.cases.iter().map(|c| c.spacing_m).collect();
    spacings.sort_by(f64::total_cmp);
    spacings.dedup();
    let ctx = Ctx {
        input,
        paper,
        spacings: spacings.clone(),
        out_dir: out_dir.to_path_buf(),
    };
    let kt = table_kernel(study);
    let mut md = String::new();
    let title = if input.quick {
        format!("{} (quick)", study.name)
    } else {
        study.name.clone()
    };
    let _ = writeln!(md, "# Study `{title}`\n\n{}\n", study.description);
    let complete = input
        .cases
        .iter()
        .filter(|c| {
            input
                .data
                .get(&c.id)
                .is_some_and(|d| d.record.fault.is_none())
        })
        .count();
    let faulted = input
        .cases
        .iter()
        .filter(|c| {
            input
                .data
                .get(&c.id)
                .is_some_and(|d| d.record.fault.is_some())
        })
        .count();
    let _ = writeln!(md, "Generated by `cargo xtask study {}{}` from `{}`. {} cases planned: {complete} complete, {faulted} ended by a fault, {} failed, {} not run{}.\n",
        study.name, if input.quick { " --quick" } else { "" }, crate::spec::Study::display_path(study), input.cases.len(), input.failures.len(),
        input.cases.len() - complete - faulted - input.failures.len(),
        input.shard.map(|(k, n)| format!(" (this invocation ran shard {k}/{n}; other shards' case folders are merged by copying them into `cases/`)")).unwrap_or_default());
    if !input.quick {
        let _ = writeln!(md, "Numbers labelled *paper* are the paper's own, read from `reference_data/paper_tables.json`; every other number was computed by this run from the case folders in `cases/` (git-ignored) and is in `results.csv` / `results.parquet`.\n");
    } else {
        let _ = writeln!(md, "Quick mode: the coarse spacings only ({}), to exercise the whole pipeline. Numbers labelled *paper* are the paper's own (`reference_data/paper_tables.json`).\n", study.quick_spacings_m.iter().map(|d| d.to_string()).collect::<Vec<_>>().join(", "));
    }

    // ---- Set-up
    let _ = writeln!(md, "## Set-up\n");
    let _ = writeln!(md, "| experiment | scene file | column (m) | tank (m) | gate | end time (s) | probes | time shift (s) |\n|---|---|---|---|---|---|---|---|");
    for e in &study.experiments {
        let s = &e.scene;
        let gate = match s.gate.kind {
            isph_solver::scene::GateKind::None => "none".to_string(),
            isph_solver::scene::GateKind::Instant => "removed at t = 0".to_string(),
            isph_solver::scene::GateKind::Lifted => {
                format!("lifted at {} m/s", s.gate.speed_m_s.unwrap_or(f64::NAN))
            }
        };
        let _ = writeln!(
            md,
            "| {} | `{}` | {} x {} | {} x {} | {gate} | {} | {} | {} |",
            e.key,
            e.display_scene,
            s.column.width_m,
            s.column.height_m,
            s.tank.length_m,
            s.tank.height_m,
            match e.end_time_s.or(study.end_time_s) {
                Some(crate::spec::EndTime::Auto) => format!(
                    "auto = {:.3}",
                    e.end_time_s(study, s).unwrap_or(s.end_time_s)
                ),
                _ => format!("{}", e.end_time_s(study, s).unwrap_or(s.end_time_s)),
            },
            s.probe_names().join(", "),
            s.numerics.time_shift_s
        );
    }
    let _ = writeln!(
        md,
        "\nL = the column width; T = t sqrt(2g/L), tau = t sqrt(g/L). Spacings: {} m. Kernels:\n",
        spacings
            .iter()
            .map(|d| d.to_string())
            .collect::<Vec<_>>()
            .join(", ")
    );
    for k in &study.kernels {
        let _ = writeln!(md, "- **{}**: {}", k.name(), k.description());
    }
    if study.kernels.contains(&KernelKind::Beta) {
        let _ = writeln!(md, "\nThe paper's \"beta spline\" (its eq. 18) is lost in the extracted text of the paper: the quartic B-spline M5 used here is **our interpretation**, not the paper's stated formula.");
    }
    if let Some(e) = study.experiments.first() {
        let n = &e.scene.numerics;
        let _ = writeln!(md, "\nSolver settings (scene `numerics`, the same in every scene unless listed as an override): h/dr = {}, free-surface beta = {}, dt <= {} h/|u|max (CFL), dt <= {} h²/nu (viscous), dt <= {} sqrt(h/|f|max) (force), dt_max = {} s, PPE relative tolerance {}, at most {} iterations; rho0 = {} kg/m³, nu = {} m²/s, g = {} m/s².",
            n.h_over_dr, n.free_surface_beta, n.cfl, n.viscous_number, n.force_number, n.dt_max_s, n.ppe_tolerance, n.ppe_max_iterations, e.scene.fluid.density_kg_m3, e.scene.fluid.kinematic_viscosity_m2_s, e.scene.fluid.gravity_m_s2);
        for e in &study.experiments {
            if !e.fixed_overrides.is_empty() {
                let _ = writeln!(
                    md,
                    "- {} overrides: {}",
                    e.key,
                    e.fixed_overrides
                        .iter()
                        .map(|(k, v)| format!("{k} = {v}"))
                        .collect::<Vec<_>>()
                        .join(", ")
                );
            }
        }
        if !study.sweeps.is_empty() {
            let _ = writeln!(
                md,
                "\nSweeps: {}",
                study
                    .sweeps
                    .iter()
                    .map(|(k, v)| format!(
                        "`{k}` in [{}]",
                        v.iter()
                            .map(|x| x.to_string())
                            .collect::<Vec<_>>()
                            .join(", ")
                    ))
                    .collect::<Vec<_>>()
                    .join("; ")
            );
        }
    }
    // First start to last finish of the case folders used (they may come from
    // earlier invocations or other shards).
    let span = {
        let recs: Vec<_> = input
            .cases
            .iter()
            .filter_map(|c| input.data.get(&c.id))
            .map(|d| &d.record)
            .collect();
        let end = recs
            .iter()
            .map(|r| r.finished_unix_s as f64)
            .fold(f64::NEG_INFINITY, f64::max);
        let start = recs
            .iter()
            .map(|r| r.finished_unix_s as f64 - r.wall_s)
            .fold(f64::INFINITY, f64::min);
        (end >= start).then_some(end - start)
    };
    let case_wall: f64 = input
        .cases
        .iter()
        .filter_map(|c| input.data.get(&c.id))
        .map(|d| d.record.wall_s)
        .sum();
    let _ = writeln!(md, "\n| machine | |\n|---|---|");
    for (k, v) in machine_facts(&study.root) {
        let _ = writeln!(md, "| {k} | {v} |");
    }
    let ran = input
        .results
        .iter()
        .filter(|r| matches!(r.outcome, Outcome::Ran { .. }))
        .count();
    let _ = writeln!(
        md,
        "| wall time of this invocation | {:.1} s ({ran} cases run, {} reused from earlier runs) |",
        input.invocation_wall_s,
        input
            .results
            .iter()
            .filter(|r| r.outcome == Outcome::Cached)
            .count()
    );
    let _ = writeln!(
        md,
        "| sum of case wall times | {case_wall:.1} s (cases run concurrently) |\n| wall time of the cases, first start to last finish | {} |\n",
        span.map_or("–".to_string(), |s| format!("{s:.0} s ({:.1} min)", s / 60.0))
    );

    // ---- failures
    let bad: Vec<String> = input
        .cases
        .iter()
        .filter_map(|c| {
            if let Some(m) = input.failures.get(&c.id) {
                Some(format!("- `{}` ({}): **failed**: {m}", c.id, c.label()))
            } else {
                input
                    .data
                    .get(&c.id)
                    .and_then(|d| d.record.fault.as_ref())
                    .map(|fl| {
                        format!(
                            "- `{}` ({}): **fault**, kept up to the fault: {fl}",
                            c.id,
                            c.label()
                        )
                    })
            }
        })
        .collect();
    if !bad.is_empty() {
        let _ = writeln!(md, "## Failed cases\n\nThese did not stop the other cases. A fault's case folder keeps what was computed up to it; its error is over the points reached.\n");
        for b in bad {
            let _ = writeln!(md, "{b}");
        }
        let _ = writeln!(md);
    }

    // ---- cases no run finished (another shard's, a task that ran out of
    // time or was killed, a case still running elsewhere)
    let cases_root = out_dir.join("cases");
    let missing: Vec<String> = input
        .cases
        .iter()
        .filter(|c| !input.data.contains_key(&c.id) && !input.failures.contains_key(&c.id))
        .map(|c| {
            let why = match input.results.iter().find(|r| r.id == c.id).map(|r| &r.outcome) {
                Some(Outcome::Busy(m)) => format!("left to another run: {m}"),
                Some(Outcome::NotStarted) => "not started".to_string(),
                _ => match crate::claim::holder(&cases_root, &c.id) {
                    Some(h) => format!("running elsewhere now: {}", h.describe()),
                    None if crate::claim::claim_path(&cases_root, &c.id).exists() => {
                        format!(
                            "started but not finished: its run ended (killed, out of time, or crashed) and left a stale claim{}",
                            crate::claim::read(&cases_root, &c.id)
                                .map(|i| format!(" ({})", i.describe()))
                                .unwrap_or_default()
                        )
                    }
                    None => "no run finished it".to_string(),
                },
            };
            format!("- `{}` ({}): {why}", c.id, c.label())
        })
        .collect();
    if !missing.is_empty() {
        let _ = writeln!(md, "## Cases not finished\n\n{} of {} planned cases have no case folder in `cases/`: not run by this invocation (another shard's), or their run ended before them (a Slurm task that hit its time limit is killed: the case it was running is lost, the finished ones are kept). Run the same command again, or resubmit the Slurm array, to compute only these; stale claims are taken over.\n", missing.len(), input.cases.len());
        for m in &missing {
            let _ = writeln!(md, "{m}");
        }
        let _ = writeln!(md);
    }

    for variant in ctx.variants() {
        if !variant.is_empty() {
            let _ = writeln!(md, "# Variant: {variant}\n");
        }
        tables(&ctx, &variant, &mut md, kt);
    }
    let ec = analysis::error_convergences(input.rows);
    let sc = analysis::self_convergences(study, input.cases, input.data);
    convergence_section(&ctx, &mut md, &ec, &sc);
    {
        let fig_dir = out_dir.join("figures");
        std::fs::create_dir_all(&fig_dir).map_err(|e| {
            format!(
                "{}: cannot create the figures folder: {e}",
                fig_dir.display()
            )
        })?;
        crate::pressure_report::section(input, &fig_dir, &mut md)?;
    }

    let _ = writeln!(
        md,
        "## Figures\n\nDimensionless axes as in the paper: T = t sqrt(2g/L), lengths over L."
    );
    for variant in ctx.variants() {
        if !variant.is_empty() {
            let _ = writeln!(md, "\n## Figures, variant {variant}");
        }
        figures(&ctx, &variant, &mut md)?;
    }

    // kernel ranking via polars
    if let Ok(table) =
        crate::results::kernel_ranking(input.frame).and_then(|r| crate::results::to_markdown(&r))
    {
        let _ = writeln!(md, "## Kernels over all spacings\n\nMean, best and worst MRE (%) over the spacings run, per kernel, best first (a polars group-by of `results.csv`; faulted cases included over the points they reached).\n\n{table}");
    }

    // ---- references
    let _ = writeln!(
        md,
        "## References and their provenance\n\n{INITIAL_CONDITION_RULE}\n"
    );
    for e in &study.experiments {
        for p in &e.probes {
            if p.references.is_empty() {
                let _ = writeln!(
                    md,
                    "- {} {}: {}",
                    e.key,
                    p.label,
                    p.no_reference
                        .as_deref()
                        .unwrap_or("no published reference")
                );
            }
            for r in &p.references {
                let (wt, _) = r.window_points(&e.scene);
                let fixed = r.initial_condition_points(&e.scene);
                let _ = writeln!(md, "\n### {} — {} {} (`{}`)\n\nRole: **{}**{}. Columns `{}` ({}) and `{}` ({}). Window: {} ({} of {} points inside{}).{}\n",
                    r.name, e.key, p.label, r.display_file, r.role.name(),
                    if r.role == Role::Peer { " — another model's result, plotted only, never used as an error reference" } else { "" },
                    r.time_column, r.time_unit.label(), r.value_column, r.value_unit.label(),
                    if r.window.why.is_empty() { "every point".to_string() } else { r.window.why.clone() }, wt.len(), r.t.len(),
                    if fixed.is_empty() { String::new() } else { format!("; {} left out as fixed by the initial condition: {}", fixed.len(), fixed.iter().map(|(t, v)| format!("({t}, {v})")).collect::<Vec<_>>().join(", ")) },
                    if r.note.is_empty() { String::new() } else { format!(" {}.", r.note) });
                let _ = writeln!(md, "```text");
                for c in &r.comments {
                    let _ = writeln!(md, "# {c}");
                }
                let _ = writeln!(md, "```");
            }
        }
    }
    let _ = writeln!(md, "\n## Reproduce\n\n```sh\ncargo xtask study {}{}        # reuses finished case folders; --force recomputes\ncargo xtask study {} --shard 1/2 # one half of the cases (merge by copying cases/*)\n```\n", study.name, if input.quick { " --quick" } else { "" }, study.name);

    let path = out_dir.join("README.md");
    isph_io::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

/// The scoring rule for reference points fixed by the initial condition.
pub const INITIAL_CONDITION_RULE: &str = "Reference points that the initial condition fixes are left out of every error: a point at or before the model's t = 0 (reference time, in s, at most the scene's time shift) is matched by the model's initial state by construction, not predicted, and counting it would lower every MRE by one point's share.";

fn cell(ours: Option<&ResultRow>, metric: &str, paper: Option<f64>) -> String {
    let v = ours.map(|r| {
        if metric == "mre_pct" {
            r.mre_pct
        } else {
            r.nrmse_pct
        }
    });
    let p = paper.map_or("–".to_string(), |p| format!("{p}"));
    let mark = if ours.is_some_and(|r| r.status != "complete") {
        "†"
    } else {
        ""
    };
    let n = ours.map_or(0, |r| r.n_points);
    match v {
        Some(v) if v.is_finite() => format!("**{v:.2}**{mark} ({p}), n = {n}"),
        Some(_) => format!("no result ({p})"),
        None => format!("not run ({p})"),
    }
}

fn tables(ctx: &Ctx, variant: &str, md: &mut String, kt: KernelKind) {
    let study = ctx.input.study;
    let ours_hdr = "each cell: **ours** (paper)";
    for (ei, exp) in study.experiments.iter().enumerate() {
        let Some(table) = exp.paper.table.as_deref() else {
            continue;
        };
        let num = table
            .trim_start_matches("table")
            .split('_')
            .next()
            .unwrap_or("?");
        let paper_rows: Vec<_> = exp
            .probes
            .iter()
            .filter(|p| p.paper_row.is_some())
            .collect();
        let _ = writeln!(
            md,
            "## Table {num}: {} ({} kernel)\n\nError in %, {ours_hdr}; † marks a case that ended in a fault (scored over the points it reached, see Failed cases). Ours against:",
            exp.title,
            kt.name()
        );
        for p in &paper_rows {
            match p.primary() {
                Some(r) => {
                    let _ = writeln!(
                        md,
                        "- {}: `{}` ({}){}",
                        p.label,
                        r.display_file,
                        r.name,
                        if r.note.is_empty() {
                            String::new()
                        } else {
                            format!(" — {}", r.note)
                        }
                    );
                }
                None => {
                    let _ = writeln!(
                        md,
                        "- {}: {}",
                        p.label,
                        p.no_reference
                            .as_deref()
                            .unwrap_or("no published reference")
                    );
                }
            }
        }
        let fixed: Vec<String> = paper_rows
            .iter()
            .filter_map(|p| p.primary())
            .filter_map(|r| {
                let pts = r.initial_condition_points(&exp.scene);
                let (wt, _) = r.window_points(&exp.scene);
                (!pts.is_empty()).then(|| {
                    let n = wt.len() + pts.len();
                    format!(
                        "`{}` drops {} ({} of its {n} points in the window; {} remain), so our MRE over it is up to {n}/{} times the MRE that counts the point (exactly that if the point's own error, a fraction of a particle spacing, were zero)",
                        r.name,
                        pts.iter()
                            .map(|(t, v)| format!("({} = {t}, {} = {v})", r.time_column, r.value_column))
                            .collect::<Vec<_>>()
                            .join(", "),
                        pts.len(),
                        wt.len(),
                        wt.len()
                    )
                })
            })
            .collect();
        let _ = writeln!(
            md,
            "\n{INITIAL_CONDITION_RULE} n = the reference points used in the cell."
        );
        if !fixed.is_empty() {
            let _ = writeln!(md, " Here {}. The paper does not say whether it counted such points: if it did, its numbers are that much lower than ours for the same model error, and the comparison of a cell with the paper's moves by that factor.", fixed.join("; "));
        }
        let _ = write!(md, "\n| dr (m) |");
        for p in &paper_rows {
            let _ = write!(md, " {} NRMSE % | {} MRE % |", p.label, p.label);
        }
        let _ = writeln!(md, "\n|---|{}", "---|---|".repeat(paper_rows.len()));
        for dr in &ctx.spacings {
            let _ = write!(md, "| {dr} |");
            for p in &paper_rows {
                let row = p.paper_row.as_deref().unwrap_or("");
                let pn = paper_value(&ctx.paper, table, row, "nrmse_pct", *dr);
                let pm = paper_value(&ctx.paper, table, row, "mre_pct", *dr);
                match p.primary() {
                    Some(r) => {
                        let ours = ctx.row(&exp.key, variant, kt, *dr, &p.name, &r.name);
                        let _ = write!(
                            md,
                            " {} | {} |",
                            cell(ours, "nrmse_pct", pn),
                            cell(ours, "mre_pct", pm)
                        );
                    }
                    None => {
                        let peak = ctx
                            .row(&exp.key, variant, kt, *dr, &p.name, "none")
                            .map(|r| r.model_max)
                            .filter(|v| v.is_finite())
                            .map_or(String::new(), |v| format!("; model peak {v:.3} m"));
                        let pf = |x: Option<f64>| x.map_or("–".into(), |x| x.to_string());
                        let _ = write!(
                            md,
                            " no published reference{peak} ({}) | no published reference ({}) |",
                            pf(pn),
                            pf(pm)
                        );
                    }
                }
            }
            let _ = writeln!(md);
        }
        // Every scored reference, every kernel.
        let _ = writeln!(
            md,
            "\nEvery scored reference and kernel for {} (MRE % / NRMSE % / points used):\n",
            exp.key
        );
        let _ = write!(md, "| probe | reference | role | kernel |");
        for dr in &ctx.spacings {
            let _ = write!(md, " {dr} m |");
        }
        let _ = writeln!(
            md,
            "\n|---|---|---|---|{}",
            "---|".repeat(ctx.spacings.len())
        );
        for p in &exp.probes {
            for r in p.scored() {
                for k in &study.kernels {
                    let _ = write!(
                        md,
                        "| {} | {} | {} | {} |",
                        p.label,
                        r.name,
                        r.role.name(),
                        k.name()
                    );
                    for dr in &ctx.spacings {
                        match ctx.row(&exp.key, variant, *k, *dr, &p.name, &r.name) {
                            Some(x) if x.n_points > 0 => {
                                let _ = write!(
                                    md,
                                    " {} / {} / {} |",
                                    f(x.mre_pct, 2),
                                    f(x.nrmse_pct, 2),
                                    x.n_points
                                );
                            }
                            _ => {
                                let _ = write!(md, " – |");
                            }
                        }
                    }
                    let _ = writeln!(md);
                }
            }
        }
        let _ = writeln!(md);
        let _ = ei;
    }

    // Table 3
    let cpu_exps: Vec<(usize, &Experiment)> = study
        .experiments
        .iter()
        .enumerate()
        .filter(|(_, e)| e.paper.cpu.is_some())
        .collect();
    if !cpu_exps.is_empty() {
        let how = if ctx
            .input
            .results
            .iter()
            .any(|r| matches!(r.outcome, Outcome::Ran { .. }))
        {
            format!("up to {} cases ran at a time on this machine's {} logical CPUs, each with {} solver thread(s); any other load on the machine counts too", ctx.input.jobs, std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1), crate::runner::threads_per_case(ctx.input.jobs))
        } else {
            "as recorded by the runs that computed the cases (earlier invocations, other shards or Slurm array tasks: `computed_by` in each case.json); any other load on their machines counts too".to_string()
        };
        let _ = writeln!(md, "## Table 3: run time ({} kernel)\n\nOur wall time per case (s; {how}) beside the paper's CPU seconds on a dual-core 3.06 GHz PC; ratio = paper / ours; † marks a case that ended in a fault before its end time. Particles: all kinds, ours (paper).\n", kt.name());
        let _ = write!(md, "| dr (m) |");
        for (_, e) in &cpu_exps {
            let _ = write!(
                md,
                " {} particles | {} ours (s) | {} paper (s) | ratio |",
                e.key, e.key, e.key
            );
        }
        let _ = writeln!(md, "\n|---|{}", "---|---|---|---|".repeat(cpu_exps.len()));
        for dr in &ctx.spacings {
            let _ = write!(md, "| {dr} |");
            for (ei, e) in &cpu_exps {
                let key = e.paper.cpu.as_deref().unwrap_or("");
                let d = ctx.data(ctx.case(*ei, variant, kt, *dr));
                let ours = d.map(|d| d.record.wall_s);
                let mark = if d.is_some_and(|d| d.record.fault.is_some()) {
                    "†"
                } else {
                    ""
                };
                let p = paper_cpu(&ctx.paper, key, *dr);
                let pp = paper_particles(&ctx.paper, key, *dr);
                let ratio = match (ours, p) {
                    (Some(o), Some(p)) if o > 0.0 => format!("{:.0}", p / o),
                    _ => "–".into(),
                };
                let _ = write!(
                    md,
                    " {} ({}) | {}{mark} | {} | {ratio} |",
                    d.map_or("–".into(), |d| d.summary.particles.total.to_string()),
                    pp.map_or("–".into(), |v| v.to_string()),
                    fo(ours, 1),
                    p.map_or("–".into(), |v| v.to_string())
                );
            }
            let _ = writeln!(md);
        }
        let _ = writeln!(md);
    }

    // Tables 4, 5
    for (ei, exp) in study.experiments.iter().enumerate() {
        let Some(kt_key) = exp.paper.kernel_table.as_deref() else {
            continue;
        };
        let kdr = exp.paper.kernel_spacing_m.unwrap_or(0.006);
        let num = kt_key
            .trim_start_matches("table")
            .split('_')
            .next()
            .unwrap_or("?");
        let Some(front) = exp.probes.iter().find(|p| p.name == "front_x_m") else {
            continue;
        };
        let Some(r) = front.primary() else { continue };
        let _ = writeln!(md, "## Table {num}: kernels, {} , dr = {kdr} m\n\nFront MRE %, {ours_hdr}; ours against `{}` ({}).\n\n| kernel | front MRE % | front NRMSE % (ours) | points |\n|---|---|---|---|", exp.title, r.display_file, r.name);
        for k in &study.kernels {
            let ours = ctx.row(&exp.key, variant, *k, kdr, &front.name, &r.name);
            let p = ctx
                .paper
                .get(kt_key)
                .and_then(|t| t.get(kernel_key(*k)))
                .and_then(|v| v.as_f64());
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} |",
                k.name(),
                cell(ours, "mre_pct", p),
                ours.map_or("–".into(), |x| f(x.nrmse_pct, 2)),
                ours.map_or("–".into(), |x| x.n_points.to_string())
            );
        }
        let _ = writeln!(md);
        let _ = ei;
    }
}
