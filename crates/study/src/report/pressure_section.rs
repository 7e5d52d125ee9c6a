//! The report's wall-pressure section: for every probe scored against a
//! pressure reference, the impact measures of every case beside the
//! reference's own, the figure of the signals (raw faint and behind,
//! filtered on top)
//! and the model's convergence to itself for the peak, the arrival and the
//! plateau mean.

use super::{find_case, find_row, variant_file_tag, ReportInput};
use crate::analysis::{model_in_reference_units, ResultRow};
use crate::case::Case;
use crate::convergence::{gci, in_asymptotic_range, Gci, GciFailure};
use crate::plots::{self, color, Line, Marker, Panel, Points};
use crate::pressure::{filtered_grid, PressureMeasures};
use crate::spec::{Experiment, ProbeSpec, Reference, Study};
use isph_harness::format::fixed as f;
use isph_solver::KernelKind;
use std::fmt::Write as _;
use std::path::Path;

/// Variants in the order of the study's cases (the sweep's own order).
fn variants(cases: &[Case]) -> Vec<String> {
    let mut v: Vec<String> = Vec::new();
    for c in cases {
        if !v.contains(&c.variant) {
            v.push(c.variant.clone());
        }
    }
    v
}

fn variant_label(v: &str) -> String {
    if v.is_empty() {
        "as in the scene".into()
    } else {
        v.to_string()
    }
}

/// Every (experiment index, probe, reference) scored with pressure measures.
pub fn pressure_references(study: &Study) -> Vec<(usize, &ProbeSpec, &Reference)> {
    let mut out = Vec::new();
    for (ei, e) in study.experiments.iter().enumerate() {
        for p in &e.probes {
            for r in p.scored() {
                if r.pressure.is_some() {
                    out.push((ei, p, r));
                }
            }
        }
    }
    out
}

/// The quantities whose convergence to itself is reported.
/// A measure's name and how to read it from the measures.
type Quantity = (&'static str, fn(&PressureMeasures) -> f64);

const QUANTITIES: [Quantity; 5] = [
    ("first peak, raw", |m| m.peak_raw),
    ("first peak, filtered", |m| m.peak_filtered),
    ("arrival time", |m| m.arrival_t),
    ("plateau mean", |m| m.plateau_mean),
    ("noise RMS", |m| m.noise_rms),
];

fn gci_cells(g: &Result<Gci, GciFailure>, tol: f64, band: (f64, f64)) -> [String; 5] {
    match g {
        Ok(g) => {
            let asym = in_asymptotic_range(g.asymptotic_ratio, tol)
                && g.order >= band.0
                && g.order <= band.1;
            [
                f(g.order, 2),
                f(g.extrapolated, 3),
                f(g.gci_fine * 100.0, 1),
                f(g.asymptotic_ratio, 3),
                if asym {
                    "in the asymptotic range".into()
                } else {
                    "not in the asymptotic range".into()
                },
            ]
        }
        Err(e) => [
            e.to_string(),
            "–".into(),
            "–".into(),
            "–".into(),
            "no order".into(),
        ],
    }
}

/// One wall-pressure probe against its reference: what the section reads.
struct Ctx<'a> {
    input: &'a ReportInput<'a>,
    study: &'a Study,
    ei: usize,
    exp: &'a Experiment,
    probe: &'a ProbeSpec,
    r: &'a Reference,
    spec: &'a crate::spec::PressureSpec,
    set: crate::pressure::PressureSettings,
    spacings: Vec<f64>,
    vars: Vec<String>,
    /// The reference's own measures.
    refm: Option<PressureMeasures>,
    h: f64,
    rho_g_h: f64,
    tol: f64,
    band: (f64, f64),
    tu: &'static str,
    vu: &'static str,
}

impl Ctx<'_> {
    fn case(&self, v: &str, k: KernelKind, dr: f64) -> Option<&Case> {
        find_case(self.input.cases, self.ei, (v, k, dr))
    }

    fn row(&self, v: &str, k: KernelKind, dr: f64) -> Option<&ResultRow> {
        let (exp, probe, r) = (&self.exp.key, &self.probe.name, &self.r.name);
        find_row(self.input.rows, exp, (v, k, dr), probe, r)
    }
}

/// The wall-pressure section of every probe scored against a pressure
/// reference: the measures' definitions, the table, the figures, the
/// model against itself and the finest runs.
pub fn section(
    input: &ReportInput,
    fig_dir: &Path,
    md: &mut String,
) -> Result<(), Box<dyn std::error::Error>> {
    let study = input.study;
    let refs = pressure_references(study);
    if refs.is_empty() {
        return Ok(());
    }
    let mut spacings: Vec<f64> = input.cases.iter().map(|c| c.spacing_m).collect();
    spacings.sort_by(|a, b| b.total_cmp(a));
    spacings.dedup();
    let vars = variants(input.cases);
    for (ei, probe, r) in refs {
        let exp = &study.experiments[ei];
        let spec = r.pressure.as_ref().expect("filtered above");
        let scene = &exp.scene;
        let h = scene.column.height_m;
        let c = Ctx {
            input,
            study,
            ei,
            exp,
            probe,
            r,
            spec,
            set: spec.settings(r.value_unit, scene),
            spacings: spacings.clone(),
            vars: vars.clone(),
            refm: input
                .rows
                .iter()
                .filter(|x| {
                    x.experiment == exp.key && x.probe == probe.name && x.reference == r.name
                })
                .find_map(|x| x.pressure.map(|p| p.1)),
            h,
            rho_g_h: scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * h,
            tol: study.convergence.asymptotic_tolerance,
            band: (
                study.convergence.order_band[0],
                study.convergence.order_band[1],
            ),
            tu: r.time_unit.label(),
            vu: r.value_unit.label(),
        };
        intro(&c, md);
        table(&c, md);
        figures(&c, fig_dir, md)?;
        self_convergence(&c, md);
        finest_runs(&c, md);
    }
    Ok(())
}

/// The section's heading and the measures' definitions.
fn intro(c: &Ctx, md: &mut String) {
    let (study, exp, probe, r, spec, set, h, rho_g_h, tu, vu) = (
        c.study, c.exp, c.probe, c.r, c.spec, &c.set, c.h, c.rho_g_h, c.tu, c.vu,
    );
    let (wt, _) = r.window_points(&exp.scene);
    let _ = writeln!(
        md,
        "## Wall pressure: {}, {} against `{}`\n",
        exp.title, probe.label, r.name
    );
    let _ = writeln!(md, "Probe `{}`; reference `{}` ({}), times in {tu}, pressures in {vu} (rho g H = {rho_g_h:.1} Pa with H = {h} m, the column height). The model's time is not shifted: t = 0 is the gate's removal in both.{}\n", probe.name, r.display_file, r.role.name(), if r.note.is_empty() { String::new() } else { format!(" {}.", r.note) });
    let _ = writeln!(
        md,
        "Measures, with the settings declared in `{}` (times in {tu}):\n",
        study.display_path()
    );
    let _ = writeln!(md, "- **arrival**: the first time the signal exceeds {} rho g H ({} in {vu}), interpolated linearly between the samples that bracket the crossing;", spec.arrival_fraction, f(set.arrival_threshold, 4));
    let _ = writeln!(
        md,
        "- **first peak, raw**: the largest sample within {} after the arrival, and its time;",
        spec.peak_window
    );
    let _ = writeln!(md, "- **first peak, filtered**: the same after a centred moving average of width {} (the mean of the piecewise-linear signal over the window, clipped at the ends of the record), applied alike to the model at every spacing and to the reference; searched from half a width before the arrival to half a width after the peak window, since the filter spreads the peak that much;", spec.filter_width);
    let _ = writeln!(
        md,
        "- **plateau mean**: the time mean of the raw signal over [{}, {}];",
        spec.plateau[0], spec.plateau[1]
    );
    let _ = writeln!(md, "- **NRMSE %** (docs/method.md eq. 21): the filtered model against the filtered reference at the reference's times inside its window ({} points), over the range of the filtered reference;", wt.len());
    let _ = writeln!(md, "- **noise**: the RMS of raw minus filtered over the signal's own samples after the impact, from the end of the peak window (arrival + {}) to the end of the reference's window (t = {}); the reference's is that of the digitised curve at its own points.\n", spec.peak_window, f(wt.last().copied().unwrap_or(f64::NAN), 3));
    if !spec.why.is_empty() {
        let _ = writeln!(md, "Why these settings: {}\n", spec.why);
    }
    let _ = writeln!(md, "The **MRE is not given** for this signal: the pressure is zero before the impact and the reference itself reads 0.000 to 0.02 there (at t = {} it is {}), so a relative error divides by zero or by digitisation noise. Its cells in `results.csv` are empty.\n",
        r.t.iter().zip(&r.v).find(|(_, v)| **v == 0.0).map_or("–".into(), |(t, _)| t.to_string()),
        r.t.iter().zip(&r.v).find(|(_, v)| **v == 0.0).map_or("–".into(), |(_, v)| format!("{v}")));
}

/// The measures of every case beside the reference's.
fn table(c: &Ctx, md: &mut String) {
    let (study, r, h, refm) = (c.study, c.r, c.h, c.refm);
    let (vars, spacings) = (c.vars.clone(), c.spacings.clone());
    // ---- the table
    let _ = writeln!(md, "| scheme / variant | kernel | dr (m) | H/dr | arrival | first peak raw (at t) | first peak filtered (at t) | plateau mean | NRMSE % filtered (points) | noise RMS | wall time (s) |\n|---|---|---|---|---|---|---|---|---|---|---|");
    // The reference's own numbers, once.
    if let Some(m) = refm {
        let _ = writeln!(md, "| **measured** (`{}`) | – | – | – | **{}** | **{}** ({}) | **{}** ({}) | **{}** | – | {} | – |", r.name, f(m.arrival_t, 3), f(m.peak_raw, 3), f(m.peak_raw_t, 3), f(m.peak_filtered, 3), f(m.peak_filtered_t, 3), f(m.plateau_mean, 3), f(m.noise_rms, 3));
    }
    for v in &vars {
        for k in &study.kernels {
            for dr in &spacings {
                let Some(x) = c.row(v, *k, *dr) else {
                    continue;
                };
                let mark = if x.status == "complete" { "" } else { " †" };
                match &x.pressure {
                    Some((m, _)) => {
                        let _ = writeln!(md, "| {} | {} | {dr} | {:.0} | {} | {} ({}) | {} ({}) | {} | {} ({}) | {} | {:.0}{mark} |", variant_label(v), k.name(), h / dr, f(m.arrival_t, 3), f(m.peak_raw, 3), f(m.peak_raw_t, 3), f(m.peak_filtered, 3), f(m.peak_filtered_t, 3), f(m.plateau_mean, 3), f(x.nrmse_pct, 1), x.n_points, f(m.noise_rms, 3), x.wall_s);
                    }
                    None => {
                        let _ = writeln!(
                            md,
                            "| {} | {} | {dr} | {:.0} | {} | | | | | | |",
                            variant_label(v),
                            k.name(),
                            h / dr,
                            x.status
                        );
                    }
                }
            }
        }
    }
    let _ = writeln!(md, "\n† the case ended before its end time (see Failed cases); measured over the part it reached.\n");
}

/// One figure per variant and kernel: the full record and the impact.
fn figures(c: &Ctx, fig_dir: &Path, md: &mut String) -> Result<(), Box<dyn std::error::Error>> {
    let (study, exp, probe, r, spec, set, refm, tu, vu) = (
        c.study, c.exp, c.probe, c.r, c.spec, &c.set, c.refm, c.tu, c.vu,
    );
    let scene = &exp.scene;
    let (vars, spacings) = (c.vars.clone(), c.spacings.clone());
    // ---- figures: one per variant and kernel, full record and impact
    for v in vars.iter() {
        for k in &study.kernels {
            let mut full = Panel {
                title: format!(
                    "{}: {}, {} kernel{}",
                    exp.key,
                    probe.label,
                    k.name(),
                    if v.is_empty() {
                        String::new()
                    } else {
                        format!(", {v}")
                    }
                ),
                x_desc: tu.into(),
                y_desc: vu.into(),
                ..Default::default()
            };
            // Raw signals faint and first (behind), filtered ones on top.
            let mut filtered = Vec::new();
            for (ci, dr) in spacings.iter().enumerate() {
                let Some(d) = c
                    .case(v, *k, *dr)
                    .and_then(|case| c.input.data.get(&case.id))
                else {
                    continue;
                };
                let Some((mt, mv)) = model_in_reference_units(d, &probe.name, r, scene) else {
                    continue;
                };
                let (ft, fv) = filtered_grid(&mt, &mv, set.filter_width);
                full.lines.push(Line {
                    label: format!("dr = {dr} m, raw"),
                    pts: mt.iter().copied().zip(mv.iter().copied()).collect(),
                    color: faint(color(ci)),
                    width: 1,
                    dots: false,
                });
                filtered.push(Line {
                    label: format!("dr = {dr} m, filtered (width {})", spec.filter_width),
                    pts: ft.into_iter().zip(fv).collect(),
                    color: color(ci),
                    width: 3,
                    dots: false,
                });
            }
            if full.lines.is_empty() {
                continue;
            }
            full.lines.append(&mut filtered);
            let (rft, rfv) = filtered_grid(&r.t, &r.v, set.filter_width);
            full.lines.push(Line {
                label: format!("{} filtered alike", r.name),
                pts: rft.into_iter().zip(rfv).collect(),
                color: plots::RGBColor(0, 0, 0),
                width: 3,
                dots: false,
            });
            full.points.push(Points {
                label: format!("{} (measured points)", r.name),
                pts: r.t.iter().copied().zip(r.v.iter().copied()).collect(),
                color: plots::RGBColor(0, 0, 0),
                marker: Marker::Circle,
            });
            let ymax = r.v.iter().copied().fold(0.0f64, f64::max);
            let t_end = r.t.last().copied().unwrap_or(1.0);
            full.x_range = Some((0.0, t_end * 1.02));
            full.y_range = Some((-0.5, (ymax * 1.6).max(1.0)));
            let mut zoom = full.clone();
            let ta = refm.map_or(2.4, |m| m.arrival_t);
            zoom.title = format!("the impact, {} to {}", f(ta - 0.4, 1), f(ta + 1.1, 1));
            let (za, zb) = (ta - 0.4, ta + 1.1);
            zoom.x_range = Some((za, zb));
            // plotters does not clip: keep what is inside the zoom
            for l in &mut zoom.lines {
                l.pts.retain(|p| p.0 >= za && p.0 <= zb);
            }
            for p in &mut zoom.points {
                p.pts.retain(|q| q.0 >= za && q.0 <= zb);
            }
            let vtag = variant_file_tag(v);
            let name = format!("pressure_{}_{}_{}{vtag}.png", exp.key, r.name, k.name());
            plots::line_panels(&fig_dir.join(&name), &[full, zoom], (900, 560))?;
            let _ = writeln!(md, "![pressure](figures/{name})\n\n*{} against {tu}, {} kernel, {}: every spacing raw (thin, faint, behind) and filtered (thick, moving average of width {}); black dots the measured points of `{}`, the thick black line the same filtered alike. Right: the impact. The axis stops at 1.6 times the measured peak: raw spikes above it are cut off in the figure (the table has their values).*\n", vu, k.name(), variant_label(v), spec.filter_width, r.name);
        }
    }

    Ok(())
}

/// The measures at the three finest spacings: order, GCI, Richardson.
fn self_convergence(c: &Ctx, md: &mut String) {
    let (study, probe, refm, tol, band) = (c.study, c.probe, c.refm, c.tol, c.band);
    let (vars, spacings) = (c.vars.clone(), c.spacings.clone());
    // ---- convergence to itself
    let _ = writeln!(md, "### {}: the model against itself\n\nThe measures at the three finest spacings of each kernel, solved for the observed order and Roache's GCI as in the Convergence section (Celik et al. 2008, Fs = 1.25; asymptotic when the ratio is within {tol} of 1 and the order inside {} .. {}). No reference enters: this asks whether refinement settles the number at all.\n", probe.label, band.0, band.1);
    let _ = writeln!(md, "| scheme / variant | kernel | quantity | by spacing (coarse → fine) | measured | order p | value at dr → 0 (Richardson) | GCI fine % | asymptotic ratio | verdict |\n|---|---|---|---|---|---|---|---|---|---|");
    let mut sentences = Vec::new();
    for v in &vars {
        for k in &study.kernels {
            let ms: Vec<(f64, PressureMeasures)> = spacings
                .iter()
                .filter_map(|dr| {
                    c.row(v, *k, *dr)
                        .and_then(|x| x.pressure.map(|p| (*dr, p.0)))
                })
                .collect();
            if ms.len() < 3 {
                let _ = writeln!(
                    md,
                    "| {} | {} | every measure | {} of {} spacings complete | | needs 3 spacings | – | – | – | no estimate |",
                    variant_label(v),
                    k.name(),
                    ms.len(),
                    spacings.len()
                );
                sentences.push(format!(
                    "{} kernel, {}: only {} of {} spacings complete, so no convergence estimate yet.",
                    k.name(),
                    variant_label(v),
                    ms.len(),
                    spacings.len()
                ));
                if ms.len() < 2 {
                    continue;
                }
            }
            for (qi, (qname, q)) in QUANTITIES.iter().enumerate() {
                let vals = ms
                    .iter()
                    .map(|(dr, m)| format!("{dr}: {}", f(q(m), 3)))
                    .collect::<Vec<_>>()
                    .join(", ");
                let measured = refm.map_or(f64::NAN, |m| q(&m));
                let n = ms.len();
                let cells = if n >= 3 {
                    let (a, b, c) = (&ms[n - 1], &ms[n - 2], &ms[n - 3]);
                    let g = gci([a.0, b.0, c.0], [q(&a.1), q(&b.1), q(&c.1)]);
                    let cells = gci_cells(&g, tol, band);
                    if qi <= 1 {
                        let trend = match &g {
                            Ok(g) if cells[4] == "in the asymptotic range" => format!("converges under refinement (observed order {:.2}, Richardson value {:.3}, measured {})", g.order, g.extrapolated, f(measured, 3)),
                            Ok(g) => format!("changes monotonically with dr (observed order {:.2}) but is not in the asymptotic range (Roache's ratio {:.3}), so its convergence is not shown by these spacings", g.order, g.asymptotic_ratio),
                            Err(GciFailure::Degenerate) if q(&a.1) == q(&b.1) && q(&b.1) == q(&c.1) => "is the same at the three finest spacings: refinement does not change it".to_string(),
                            Err(e) => format!("does not converge over these spacings: {e}"),
                        };
                        sentences.push(format!(
                            "{} kernel, {}: the {qname} ({vals}; measured {}) {trend}.",
                            k.name(),
                            variant_label(v),
                            f(measured, 3)
                        ));
                    }
                    cells
                } else {
                    ["needs 3 spacings", "–", "–", "–", "–"].map(String::from)
                };
                let _ = writeln!(
                    md,
                    "| {} | {} | {qname} | {vals} | {} | {} |",
                    variant_label(v),
                    k.name(),
                    f(measured, 3),
                    cells.join(" | ")
                );
            }
        }
    }
    let _ = writeln!(md);
    if !sentences.is_empty() {
        let _ = writeln!(md, "Does the peak pressure converge under refinement?\n");
        for s in sentences {
            let _ = writeln!(md, "- {s}");
        }
        let _ = writeln!(md);
    }
}

/// The finest run of each kernel and variant beside the measurement.
fn finest_runs(c: &Ctx, md: &mut String) {
    let (study, probe, refm, h) = (c.study, c.probe, c.refm, c.h);
    let (vars, spacings) = (c.vars.clone(), c.spacings.clone());
    // ---- closing note: finest run of each kernel and variant
    let _ = writeln!(
        md,
        "### {}: the finest runs beside the measurement\n\nThe finest spacing with a result, per kernel and variant (the finest planned: {} m).\n",
        probe.label,
        spacings.last().copied().unwrap_or(f64::NAN)
    );
    for v in &vars {
        for k in &study.kernels {
            let finest_row = spacings.iter().rev().find_map(|dr| {
                c.row(v, *k, *dr)
                    .filter(|x| x.pressure.is_some())
                    .map(|x| (*dr, x))
            });
            if let (Some((finest, x)), Some(m)) = (finest_row, refm) {
                if let Some((o, _)) = &x.pressure {
                    let _ = writeln!(md, "- {} kernel, {}, dr = {finest} m (H/dr = {:.0}): arrival {} (measured {}); first peak raw {} at {} (measured {} at {}), filtered {} at {} (measured, filtered alike, {} at {}); plateau mean {} (measured {}); noise RMS {} (digitised curve {}); NRMSE of the filtered signal {} %.", k.name(), variant_label(v), h / finest, f(o.arrival_t, 3), f(m.arrival_t, 3), f(o.peak_raw, 3), f(o.peak_raw_t, 3), f(m.peak_raw, 3), f(m.peak_raw_t, 3), f(o.peak_filtered, 3), f(o.peak_filtered_t, 3), f(m.peak_filtered, 3), f(m.peak_filtered_t, 3), f(o.plateau_mean, 3), f(m.plateau_mean, 3), f(o.noise_rms, 3), f(m.noise_rms, 3), f(x.nrmse_pct, 1));
                }
            }
        }
    }
    let _ = writeln!(md);
}

/// A colour 70 % of the way to white: a raw signal drawn behind its
/// filtered one in the same hue.
fn faint(c: plots::RGBColor) -> plots::RGBColor {
    let f = |v: u8| (v as f64 + 0.7 * (255.0 - v as f64)).round() as u8;
    plots::RGBColor(f(c.0), f(c.1), f(c.2))
}
