//! The figures of the report: time series against the references, error
//! bars, kernels, snapshots, run time against error.

use super::*;

/// Model series of a probe in plot units (T = t sqrt(2g/L), value / L).
pub(super) fn plot_series(d: &CaseData, probe: &str, l: f64, g: f64) -> Vec<(f64, f64)> {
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
pub(super) type Pts = Vec<(f64, f64)>;

pub(super) fn plot_reference(r: &Reference, exp: &Experiment) -> (Pts, Pts) {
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

pub(super) const MARKERS: [Marker; 4] = [
    Marker::Circle,
    Marker::Triangle,
    Marker::Square,
    Marker::Cross,
];

pub(super) fn reference_points(exp: &Experiment, probe: &str) -> (Vec<Points>, Vec<Line>) {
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

/// Where one experiment's figures go and what they read.
struct Fig<'a> {
    ctx: &'a Ctx<'a>,
    variant: &'a str,
    vtag: String,
    kt: KernelKind,
    fig_dir: std::path::PathBuf,
    ei: usize,
    exp: &'a Experiment,
    /// Column width and gravity: T = t sqrt(2 g / L), lengths over L.
    l: f64,
    g: f64,
}

impl Fig<'_> {
    /// " (paper Fig. n)" for a figure the paper has.
    fn paper_fig(&self, k: &str) -> String {
        self.exp
            .paper
            .figures
            .get(k)
            .map(|n| format!(" (paper Fig. {n})"))
            .unwrap_or_default()
    }
}

const T_LABEL: &str = "T = t sqrt(2g/L)";

pub(super) fn figures(
    ctx: &Ctx,
    variant: &str,
    md: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    let study = ctx.input.study;
    let kt = table_kernel(study);
    let vtag = variant_file_tag(variant);
    let fig_dir = ctx.out_dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| {
        format!(
            "{}: cannot create the figures folder: {e}",
            fig_dir.display()
        )
    })?;
    let mut scatter: Vec<Points> = Vec::new();
    for (ei, exp) in study.experiments.iter().enumerate() {
        let _ = writeln!(md, "\n### {}\n", exp.title);
        let fig = Fig {
            ctx,
            variant,
            vtag: vtag.clone(),
            kt,
            fig_dir: fig_dir.clone(),
            ei,
            exp,
            l: exp.scene.column.width_m,
            g: exp.scene.fluid.gravity_m_s2,
        };
        front_figure(&fig, md)?;
        heights_figure(&fig, md)?;
        kernels_figure(&fig, md)?;
        error_bars_figure(&fig, md)?;
        snapshots_figure(&fig, md)?;
        time_error_points(&fig, &mut scatter);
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

/// The surge front at every spacing.
fn front_figure(f: &Fig, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let ctx = f.ctx;
    let variant = f.variant;
    let vtag = &f.vtag;
    let kt = f.kt;
    let fig_dir = &f.fig_dir;
    let ei = f.ei;
    let exp = f.exp;
    let (l, g) = (f.l, f.g);
    let t_label = T_LABEL;
    let fig = |k: &str| f.paper_fig(k);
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
    Ok(())
}

/// The gauge and left-wall heights at every spacing.
fn heights_figure(f: &Fig, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let ctx = f.ctx;
    let study = ctx.input.study;
    let variant = f.variant;
    let vtag = &f.vtag;
    let kt = f.kt;
    let fig_dir = &f.fig_dir;
    let ei = f.ei;
    let exp = f.exp;
    let (l, g) = (f.l, f.g);
    let t_label = T_LABEL;
    let fig = |k: &str| f.paper_fig(k);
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
    Ok(())
}

/// The surge front of every kernel at the kernel-table spacing.
fn kernels_figure(f: &Fig, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let ctx = f.ctx;
    let study = ctx.input.study;
    let variant = f.variant;
    let vtag = &f.vtag;
    let fig_dir = &f.fig_dir;
    let ei = f.ei;
    let exp = f.exp;
    let (l, g) = (f.l, f.g);
    let t_label = T_LABEL;
    let fig = |k: &str| f.paper_fig(k);
    let front = exp.probes.iter().find(|p| p.name == "front_x_m");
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
    Ok(())
}

/// Error against spacing (paper Fig. 12), against the primary references.
fn error_bars_figure(f: &Fig, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let ctx = f.ctx;
    let variant = f.variant;
    let vtag = &f.vtag;
    let kt = f.kt;
    let fig_dir = &f.fig_dir;
    let exp = f.exp;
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
    Ok(())
}

/// Snapshots of the finest case of the table kernel.
fn snapshots_figure(f: &Fig, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let ctx = f.ctx;
    let variant = f.variant;
    let vtag = &f.vtag;
    let kt = f.kt;
    let fig_dir = &f.fig_dir;
    let ei = f.ei;
    let exp = f.exp;
    let (l, g) = (f.l, f.g);
    let fig = |k: &str| f.paper_fig(k);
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
    Ok(())
}

/// Run time against front MRE: the experiment's points of the scatter.
fn time_error_points(f: &Fig, scatter: &mut Vec<Points>) {
    let ctx = f.ctx;
    let study = ctx.input.study;
    let variant = f.variant;
    let ei = f.ei;
    let exp = f.exp;
    let front = exp.probes.iter().find(|p| p.name == "front_x_m");
    // Run time against error.
    if let Some(probe) = front {
        if let Some(r) = probe.primary() {
            for (k, kern) in study.kernels.iter().enumerate() {
                let pts: Vec<(f64, f64)> = ctx
                    .spacings
                    .iter()
                    .filter_map(|dr| ctx.row(&exp.key, variant, *kern, *dr, &probe.name, &r.name))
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

/// The figures of every variant.
pub(super) fn all_figures(ctx: &Ctx, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let _ = writeln!(
        md,
        "## Figures\n\nDimensionless axes as in the paper: T = t sqrt(2g/L), lengths over L."
    );
    for variant in ctx.variants() {
        if !variant.is_empty() {
            let _ = writeln!(md, "\n## Figures, variant {variant}");
        }
        figures(ctx, &variant, md)?;
    }
    Ok(())
}
