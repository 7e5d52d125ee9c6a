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

    /// The experiment's surge-front probe, if it has one.
    fn front(&self) -> Option<&ProbeSpec> {
        self.exp.probes.iter().find(|p| p.name == "front_x_m")
    }

    /// A panel against T.
    fn panel(&self, title: String, y_desc: &str) -> Panel {
        Panel {
            title,
            x_desc: T_LABEL.into(),
            y_desc: y_desc.into(),
            ..Default::default()
        }
    }

    /// The model line of one case's probe in plot units.
    fn line(&self, label: String, d: &CaseData, probe: &str, k: usize) -> Line {
        Line {
            label,
            pts: plot_series(d, probe, self.l, self.g),
            color: color(k),
            width: 2,
            dots: false,
        }
    }

    /// The probe at every spacing of the table kernel, one line each.
    fn spacing_lines(&self, probe: &str) -> Vec<Line> {
        let ctx = self.ctx;
        let mut lines = Vec::new();
        for (k, dr) in ctx.spacings.iter().enumerate() {
            if let Some(d) = ctx.data(ctx.case(self.ei, self.variant, self.kt, *dr)) {
                lines.push(self.line(format!("dr = {dr} m"), d, probe, k));
            }
        }
        lines
    }

    /// The tank's length in plot units, with a margin.
    fn z_range(&self) -> Option<(f64, f64)> {
        Some((0.0, self.exp.scene.tank.length_m / self.l * 1.08))
    }
}

const T_LABEL: &str = "T = t sqrt(2g/L)";

type Drawn = Result<(), Box<dyn std::error::Error>>;

/// `dir/figures`, created.
pub(super) fn figures_dir(dir: &Path) -> Result<PathBuf, String> {
    let fig_dir = dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| {
        format!(
            "{}: cannot create the figures folder: {e}",
            fig_dir.display()
        )
    })?;
    Ok(fig_dir)
}

pub(super) fn figures(ctx: &Ctx, variant: &str, md: &mut String) -> Drawn {
    let study = ctx.input.study;
    let kt = table_kernel(study);
    let vtag = variant_file_tag(variant);
    let fig_dir = figures_dir(&ctx.out_dir)?;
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
fn front_figure(f: &Fig, md: &mut String) -> Drawn {
    let exp = f.exp;
    // Front for all spacings.
    if let Some(probe) = f.front() {
        let title = format!("{}: surge front, {} kernel", exp.key, f.kt.name());
        let mut panel = f.panel(title, "Z = x_front / L");
        panel.lines = f.spacing_lines(&probe.name);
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
        panel.y_range = f.z_range();
        let name = format!("front_{}{}.png", exp.key, f.vtag);
        plots::line_panels(&f.fig_dir.join(&name), &[panel], (900, 600))?;
        let _ = writeln!(md, "![front]({})\n\n*Surge front against T for every spacing{}; black markers: the references inside their valid window, grey: outside it.*\n", format_args!("figures/{name}"), f.paper_fig("front"));
    }
    Ok(())
}

/// The gauge and left-wall heights at every spacing.
fn heights_figure(f: &Fig, md: &mut String) -> Drawn {
    let (study, exp) = (f.ctx.input.study, f.exp);
    // Gauge and left-wall heights.
    let mut panels = Vec::new();
    for probe in exp
        .probes
        .iter()
        .filter(|p| p.name != "front_x_m" && p.name.ends_with("_height_m"))
    {
        let mut panel = f.panel(format!("{}: {}", exp.key, probe.label), "h / L");
        panel.lines = f.spacing_lines(&probe.name);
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
                * (2.0 * f.g / f.l).sqrt(),
        ));
        panels.push(panel);
    }
    if !panels.is_empty() {
        let name = format!("heights_{}{}.png", exp.key, f.vtag);
        plots::line_panels(&f.fig_dir.join(&name), &panels, (720, 520))?;
        let _ = writeln!(md, "![heights](figures/{name})\n\n*Water heights against T{}: gauges (no published record exists, model only) and the residual height at the left wall.*\n", f.paper_fig("heights"));
    }
    Ok(())
}

/// The surge front of every kernel at the kernel-table spacing.
fn kernels_figure(f: &Fig, md: &mut String) -> Drawn {
    let (ctx, exp) = (f.ctx, f.exp);
    // Kernels at the kernel-table spacing.
    let kdr = exp.paper.kernel_spacing_m.unwrap_or(0.006);
    if let Some(probe) = f.front() {
        let title = format!("{}: surge front by kernel, dr = {kdr} m", exp.key);
        let mut panel = f.panel(title, "Z = x_front / L");
        for (k, kern) in ctx.input.study.kernels.iter().enumerate() {
            if let Some(d) = ctx.data(ctx.case(f.ei, f.variant, *kern, kdr)) {
                let line = f.line(kern.name().to_string(), d, &probe.name, k);
                panel.lines.push(line);
            }
        }
        if !panel.lines.is_empty() {
            let (pts, _) = reference_points(exp, &probe.name);
            panel.points = pts;
            panel.x_range = Some((0.0, 4.5));
            panel.y_range = f.z_range();
            let name = format!("kernels_{}{}.png", exp.key, f.vtag);
            plots::line_panels(&f.fig_dir.join(&name), &[panel], (900, 600))?;
            let _ = writeln!(
                md,
                "![kernels](figures/{name})\n\n*The three kernels at dr = {kdr} m{}.*\n",
                f.paper_fig("kernels")
            );
        }
    }
    Ok(())
}

/// Error against spacing (paper Fig. 12), against the primary references.
fn error_bars_figure(f: &Fig, md: &mut String) -> Drawn {
    let (ctx, exp, kt) = (f.ctx, f.exp, f.kt);
    // Error against spacing (bars).
    let mut sorted = ctx.spacings.clone();
    sorted.sort_by(|a, b| b.total_cmp(a));
    let groups: Vec<String> = sorted.iter().map(|dr| format!("dr = {dr} m")).collect();
    let mut series: Vec<(String, Vec<Option<f64>>)> = Vec::new();
    for probe in &exp.probes {
        for r in probe.scored().filter(|r| r.role == Role::Primary) {
            for (metric, label) in [("mre_pct", "MRE %"), ("nrmse_pct", "NRMSE %")] {
                let vals = sorted
                    .iter()
                    .map(|dr| {
                        ctx.row(&exp.key, f.variant, kt, *dr, &probe.name, &r.name)
                            .map(|x| x.metric(metric))
                            .filter(|v| v.is_finite())
                    })
                    .collect();
                series.push((format!("{} {label} vs {}", probe.label, r.name), vals));
            }
        }
    }
    if series.iter().any(|s| s.1.iter().any(|v| v.is_some())) {
        let name = format!("error_bars_{}{}.png", exp.key, f.vtag);
        plots::bar_chart(
            &f.fig_dir.join(&name),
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
fn snapshots_figure(f: &Fig, md: &mut String) -> Drawn {
    let (ctx, exp, kt, l) = (f.ctx, f.exp, f.kt, f.l);
    // Snapshots of the finest cubic case.
    let finest = ctx.spacings.iter().copied().fold(f64::INFINITY, f64::min);
    let Some(d) = ctx.data(ctx.case(f.ei, f.variant, kt, finest)) else {
        return Ok(());
    };
    let mut panels = Vec::new();
    for p in &d.snapshots {
        if let Ok((t, pts)) = store::read_snapshot_points(p) {
            let title = format!("t = {t:.3} s, T = {:.2}", t * (2.0 * f.g / l).sqrt());
            panels.push((title, pts));
        }
    }
    if !panels.is_empty() {
        let name = format!("snapshots_{}{}.png", exp.key, f.vtag);
        let ext = (
            exp.scene.tank.length_m / l,
            exp.scene.tank.height_m.min(exp.scene.column.height_m * 2.0) / l,
        );
        plots::snapshot_panels(
            &f.fig_dir.join(&name),
            &format!(
                "{}: particles coloured by pressure, dr = {finest} m, {} kernel",
                exp.key,
                kt.name()
            ),
            &panels,
            ext,
            l,
        )?;
        let _ = writeln!(md, "![snapshots](figures/{name})\n\n*Particles at the photograph times{}; fluid coloured by pressure, walls grey.*\n", f.paper_fig("snapshots"));
    }
    Ok(())
}

/// Run time against front MRE: the experiment's points of the scatter.
fn time_error_points(f: &Fig, scatter: &mut Vec<Points>) {
    let (ctx, exp) = (f.ctx, f.exp);
    // Run time against error.
    let Some((probe, r)) = f.front().and_then(|p| Some((p, p.primary()?))) else {
        return;
    };
    for (k, kern) in ctx.input.study.kernels.iter().enumerate() {
        let pts: Vec<(f64, f64)> = ctx
            .spacings
            .iter()
            .filter_map(|dr| ctx.row(&exp.key, f.variant, *kern, *dr, &probe.name, &r.name))
            .map(|x| (x.wall_s, x.mre_pct))
            .collect();
        scatter.push(Points {
            label: format!("{} {}", exp.key, kern.name()),
            pts,
            color: color(k),
            marker: MARKERS[f.ei % MARKERS.len()],
        });
    }
}

/// The figures of every variant.
pub(super) fn all_figures(ctx: &Ctx, md: &mut String) -> Drawn {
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
