//! The report: the scheme of each variant, the tables, the targets and
//! the figures.

use super::*;

use crate::plots::{line_panels, snapshot_grid, Line, Panel, SnapshotPanel};
use crate::stress::{f, machine, still_water, utc_now, Done};
use isph_harness::table::Table as MdTable;
use isph_solver::ParticleKind;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;

pub(super) fn scheme_text(d: &Done) -> String {
    let Some(o) = d.ok() else {
        return "n/a".into();
    };
    let s = &o.summary.scheme;
    use isph_solver::scheme::{FreeSurface, PpeSource, Shifting};
    let fs = match s.free_surface {
        FreeSurface::Density { beta } => format!("density (beta {beta})"),
        FreeSurface::Divergence { threshold } => format!("divergence (< {threshold})"),
    } + match s.free_surface_pressure {
        isph_solver::FreeSurfacePressure::Zero => "",
        isph_solver::FreeSurfacePressure::AirGhost => ", air ghosts at p = 0",
    };
    let src = match s.ppe_source {
        PpeSource::DensityInvariant => "density_invariant".to_string(),
        PpeSource::DivergenceFree => "divergence_free".to_string(),
        PpeSource::Mixed { relaxation } => format!("mixed (relaxation {relaxation})"),
        PpeSource::Split { relaxation } => format!("split (relaxation {relaxation})"),
    };
    // Every parameter of the shift as the summary holds it.
    let sh = match s.shifting {
        Shifting::None => "none".to_string(),
        other => serde_json::to_value(other)
            .ok()
            .and_then(|v| v.as_object().cloned())
            .map(|o| {
                o.iter()
                    .map(|(k, v)| format!("{k} {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
                    .replace('"', "")
            })
            .unwrap_or_else(|| format!("{other:?}")),
    };
    format!(
        "{:?} | {fs} | {src} | {:?} | {} | {sh}",
        s.preset, s.pressure_gradient, s.kernel_correction
    )
    .to_lowercase()
}

#[allow(clippy::too_many_arguments)]
/// The report's title and how it was made.
fn header(
    root: &Path,
    spec: &StudySpec,
    runs: usize,
    opts: &StabilisationOptions,
    total_wall_s: f64,
) -> String {
    let built = isph_solver::source::source_hash_hex();
    let on_disk = format!(
        "{:016x}",
        isph_solver::source::source_hash_on_disk(&root.join("crates/solver"))
    );
    let mut md = String::new();
    let _ = writeln!(
        md,
        "# Stabilisation: the paper scheme, one option at a time, the stabilised preset\n"
    );
    let _ = writeln!(
        md,
        "Written by `cargo xtask stabilisation{}` on {}{} from `studies/stabilisation.toml` \
         ({}). Every number below was computed by the runs of this report; \
         `stabilisation.csv` holds them all, `figures/` the plots.\n",
        if opts.quick { " --quick" } else { "" },
        utc_now(),
        if opts.quick {
            " (**quick mode**: the quick spacings and end times; the full report is \
             `reports/stabilisation/`)"
        } else {
            ""
        },
        spec.description
    );
    let _ = writeln!(
        md,
        "- solver source hash (built into the binary that ran): `{built}`{}\n\
         - solver version: `{}`\n- machine: {}\n\
         - {} runs, each a case folder of `reports/cases/` (the study pipeline's: \
         computed once for a solver source, one thread each with another run beside it, \
         and read back after), so a run's wall time is one thread's with another run beside \
         it; this invocation's wall time {} s\n\
         - cubic kernel, h = 1.2 dr, every scene's numerics except the overrides listed\n",
        if on_disk == built {
            " (the same as the checkout's on disk when the report was written)".to_string()
        } else {
            format!(
                " (**the checkout's solver on disk was `{on_disk}` when the report was written**: \
                 it was edited after the build)"
            )
        },
        isph_solver::SOLVER_VERSION,
        machine(),
        runs,
        f(total_wall_s, 0)
    );

    md
}

/// The variants as run: each one's overrides and the scheme its run read
/// back.
fn variants_section(spec: &StudySpec, ran: &[Ran]) -> String {
    let mut md = String::new();
    let _ = writeln!(
        md,
        "## Variants\n\nThe first is the baseline of every comparison. The scheme as run is \
         read back from the run's summary (`summary.scheme`), at the first case's first \
         spacing.\n\n| variant | overrides | preset | free surface | PPE source | pressure \
         gradient | kernel correction | shifting |\n|---|---|---|---|---|---|---|---|"
    );
    for (vi, v) in spec.variants.iter().enumerate() {
        let d = ran.iter().find(|r| r.variant == vi && r.case == 0);
        let _ = writeln!(
            md,
            "| `{}` | {} | {} |",
            v.name,
            if v.overrides.is_empty() {
                "none".to_string()
            } else {
                v.overrides
                    .iter()
                    .map(|o| format!("`{o}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            d.map_or("not run".into(), |r| scheme_text(&r.done))
        );
    }
    let _ = writeln!(md);
    md
}

/// What a case's tables measure, and how.
fn case_text(
    c: &CaseSpec,
    first: &Done,
    end: f64,
    reference: &[(f64, f64)],
    quick: bool,
) -> String {
    match c.kind {
        CaseKind::StillWater => {
            let s = first.scene();
            format!(
                "`{}` ({} overrides: {}) to t = {end} s, snapshots every {} s. \
                 The stress report's still-water measures: bottom pressure from the \
                 `bottom_centre` sensor against rho0 g H = {} Pa; speeds from the \
                 snapshots (fastest and mass-weighted RMS of the fluid), **after \
                 settling** = t >= {} s; **closest pair** = the smallest distance \
                 between two fluid particles at the last snapshot, over dr; **drift** = \
                 mean error over the last {} s minus that over the first settled {} s \
                 (percentage points of rho0 g H); **bounded** = the stress report's \
                 definition (1 = yes).\n",
                c.scene,
                c.key,
                if c.overrides.is_empty() {
                    "none".into()
                } else {
                    c.overrides.join(", ")
                },
                c.snapshot_interval_s.unwrap_or(f64::NAN),
                f(
                    s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * s.column.height_m,
                    1
                ),
                c.settle(),
                c.window(quick),
                c.window(quick),
            )
        }
        CaseKind::DamBreak => {
            format!(
                "`{}` to t = {end} s. **Outside the main body**: fluid particles not \
                 connected to the largest group, where chains of fluid particles closer \
                 than 1.5 dr connect; **closest pair** at the same snapshot; **pressure \
                 noise**: RMS of `{}` about its centred 9-sample (45 ms) moving average \
                 for t >= {} s (the stress report's measure), over rho0 g H of the column \
                 (H = {} m); **front MRE** against `{}` ({} points short of the right \
                 wall, less those fixed by the initial condition as in the studies, the \
                 model interpolated at their times; docs/method.md eq. 20); \
                 **free-surface particles**: fluid particles marked free surface at each \
                 snapshot. µs per particle-step = wall time / (steps x all particles).\n",
                c.scene,
                c.pressure_sensor.clone().unwrap_or_default(),
                c.noise_after_s.unwrap_or(0.35),
                first.scene().column.height_m,
                c.front_reference.clone().unwrap_or_default(),
                reference.len(),
            )
        }
    }
}

pub(super) fn write_report(
    dir: &Path,
    root: &Path,
    spec: &StudySpec,
    ran: &[Ran],
    references: &HashMap<usize, Vec<(f64, f64)>>,
    opts: &StabilisationOptions,
    total_wall_s: f64,
) -> Result<Vec<String>, Box<dyn std::error::Error>> {
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    let base = spec.variants[0].name.clone();
    let stab = spec
        .variants
        .iter()
        .find(|v| v.name == "stabilised")
        .map(|v| v.name.clone());
    let mut md = header(root, spec, ran.len(), opts, total_wall_s);
    let mut csv = String::from("case,dr_m,variant,metric,value\n");

    // Tables per case and spacing.
    let mut sections = String::new();
    let mut tables: Vec<(usize, f64, Table)> = Vec::new();
    for (ci, c) in spec.cases.iter().enumerate() {
        let spacings = c.spacings(opts.quick);
        for &dr in &spacings {
            let runs = runs_of(spec, ran, ci, dr);
            if runs.is_empty() {
                continue;
            }
            let first = runs[0].1;
            let end = c.end(opts.quick);
            let _ = writeln!(sections, "## {}, dr = {dr} m\n", c.title);
            let reference = references.get(&ci).cloned().unwrap_or_default();
            let _ = writeln!(
                sections,
                "{}",
                case_text(c, first, end, &reference, opts.quick)
            );
            let table = match c.kind {
                CaseKind::StillWater => still_table(c, &runs, opts.quick),
                CaseKind::DamBreak => dam_table(c, &runs, &reference),
            };
            let _ = writeln!(sections, "{}", table.markdown());
            let _ = writeln!(
                sections,
                "Each option's effect (ratio or difference to the `{base}` row):\n\n{}",
                table.effects()
            );
            let faults: Vec<String> = runs
                .iter()
                .filter_map(|(v, d)| match &d.out {
                    Ok(o) => o
                        .fault
                        .as_ref()
                        .map(|fl| format!("- `{}`: fault: {fl}", v.name)),
                    Err(e) => Some(format!("- `{}`: refused: {e}", v.name)),
                })
                .collect();
            if !faults.is_empty() {
                let _ = writeln!(
                    sections,
                    "Faults (a result, not an error of the task; measures cover what the run \
                     reached):\n\n{}\n",
                    faults.join("\n")
                );
            }
            for (v, _, vals) in &table.rows {
                for (col, val) in table.cols.iter().zip(vals) {
                    let _ = writeln!(csv, "{},{dr},{v},{},{val}", c.key, col.key);
                }
            }
            // Figures.
            if let Some(st) = &stab {
                let pick = |name: &str| runs.iter().find(|r| r.0.name == name).map(|r| r.1);
                if let (Some(p), Some(s)) = (pick(&base), pick(st)) {
                    match c.kind {
                        CaseKind::StillWater => {
                            let file = format!("{}_bottom_pressure_dr{dr}.png", c.key);
                            still_figure(&figs.join(&file), c, p, s, &base, st, opts.quick)?;
                            let _ = writeln!(
                                sections,
                                "![bottom pressure, {base} and {st}](figures/{file})\n"
                            );
                        }
                        CaseKind::DamBreak if dr == min_of(&spacings) => {
                            let file = format!("{}_snapshots_dr{dr}.png", c.key);
                            snapshot_figure(&figs.join(&file), c, p, s, &base, st)?;
                            let _ = writeln!(
                                sections,
                                "Snapshots at the photograph times, `{base}` (left) and `{st}` \
                                 (right), particles coloured by pressure (one colour scale):\n\n\
                                 ![snapshots, {base} and {st}](figures/{file})\n"
                            );
                        }
                        CaseKind::DamBreak => {}
                    }
                }
            }
            tables.push((ci, dr, table));
        }
    }

    // Targets.
    let (target_md, lines) = targets(spec, &tables, &base, stab.as_deref(), opts.quick);
    let _ = writeln!(md, "{target_md}");

    md.push_str(&variants_section(spec, ran));
    md.push_str(&sections);
    isph_io::write_atomic(&dir.join("stabilisation.csv"), csv.as_bytes())?;
    isph_io::write_atomic(&dir.join("README.md"), md.as_bytes())?;
    Ok(lines)
}

pub(super) fn min_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The targets of issue 10 that these runs measure, for both presets.
/// Issue 10's still-water targets: the measure's key, its name, the bound,
/// and whether the bound is on its absolute value.
const STILL_WATER_TARGETS: &[(&str, &str, Bound, bool)] = &[
    (
        "vmax_settled_over_sqrt_gh",
        "fastest particle after settling / sqrt(gH)",
        Bound::AtMost(0.05),
        false,
    ),
    (
        "vrms_settled_over_sqrt_gh",
        "RMS speed after settling / sqrt(gH)",
        Bound::AtMost(0.01),
        false,
    ),
    (
        "closest_pair_end_dr",
        "closest pair / dr",
        Bound::AtLeast(0.5),
        false,
    ),
    (
        "max_sample_error_pct",
        "largest single bottom-pressure sample error (%)",
        Bound::AtMost(10.0),
        false,
    ),
    (
        "drift_pct",
        "|drift| of the bottom-pressure error (points)",
        Bound::AtMost(1.0),
        true,
    ),
];

pub(super) fn targets(
    spec: &StudySpec,
    tables: &[(usize, f64, Table)],
    base: &str,
    stab: Option<&str>,
    quick: bool,
) -> (String, Vec<String>) {
    let mut md = String::from("## Targets of issue 10\n\n");
    let _ = writeln!(
        md,
        "The issue's targets for the stabilised preset that these runs measure, with the \
         value of both presets{}. Targets measured elsewhere: the CFL sweep, the 4x finer \
         column, the 5 s long run (`cargo xtask stress`, both presets), the Lobovsky wall \
         pressure (`cargo xtask study validation`, both presets), convergence to itself (the \
         convergence study with `numerics.scheme` overridden), the bench's cost at dr = \
         0.003. Why the stabilised preset misses the targets it misses, measured: \
         docs/stabilisation.md, \"The targets the stabilised preset misses, and why\".\n",
        if quick {
            " (**quick mode: shorter still water and dr = 0.006 only, so these are not the \
             issue's conditions**)"
        } else {
            ""
        }
    );
    let Some(stab) = stab else {
        md.push_str("No `stabilised` variant in the study file: no targets.\n");
        return (md, Vec::new());
    };
    let (bq, sq) = (format!("`{base}`"), format!("`{stab}`"));
    let mut table = MdTable::new(["target", "bound", &bq, "verdict", &sq, "verdict"]);
    let mut lines = Vec::new();
    let mut row = |what: String, bound: Bound, p: f64, s: f64, pv: String, sv: String| {
        let b = match bound {
            Bound::AtMost(x) => format!("<= {x}"),
            Bound::AtLeast(x) => format!(">= {x}"),
        };
        lines.push(format!(
            "{what}: {base} {} ({pv}), {stab} {} ({sv})",
            g3(p),
            g3(s)
        ));
        table.row([what, b, g3(p), pv, g3(s), sv]);
    };
    let find = |kind: CaseKind| -> Option<&(usize, f64, Table)> {
        // The finest spacing of the first case of that kind.
        let ci = spec.cases.iter().position(|c| c.kind == kind)?;
        tables
            .iter()
            .filter(|t| t.0 == ci)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    let verdicts = |p: f64, s: f64, b: Bound| (verdict(p, b), verdict(s, b));
    if let Some((ci, dr, t)) = find(CaseKind::StillWater) {
        let at = format!("still water, dr = {dr}, {} s", spec.cases[*ci].end(quick));
        for &(key, what, bound, abs) in STILL_WATER_TARGETS {
            let g = |v: &str| {
                let x = t.value(v, key);
                if abs {
                    x.abs()
                } else {
                    x
                }
            };
            let (p, s) = (g(base), g(stab));
            let (pv, sv) = verdicts(p, s, bound);
            row(format!("{at}: {what}"), bound, p, s, pv, sv);
        }
    }
    if let Some((ci, dr, t)) = find(CaseKind::DamBreak) {
        let c = &spec.cases[*ci];
        let at = format!("experiment 1, dr = {dr}");
        let both = |key: &str| (t.value(base, key), t.value(stab, key));
        for &tt in &c.connected_at_s {
            let key = format!("outside_pct_t{tt}");
            let (p, s) = both(&key);
            let b = Bound::AtMost(1.0);
            let name = t
                .cols
                .iter()
                .find(|c| c.key == key)
                .map_or(key.clone(), |c| c.head.clone());
            let (pv, sv) = verdicts(p, s, b);
            row(format!("{at}: {name}"), b, p, s, pv, sv);
        }
        // Noise: at least 3x lower than the paper's.
        let (p, s) = both("pressure_noise_rho_g_h");
        let b = Bound::AtLeast(3.0);
        row(
            format!("{at}: right-wall pressure noise (rho0 g H); the bound is on `{base}` noise / this noise"),
            b,
            p,
            s,
            "the reference".into(),
            format!("ratio {}: {}", f(p / s, 2), verdict(p / s, b)),
        );
        // Cost per particle-step at most 1.3x the paper's.
        let (p, s) = both("us_per_particle_step");
        let b = Bound::AtMost(1.3);
        row(
            format!("{at}: µs per particle-step (one thread, beside another run); the bound is on this / `{base}`"),
            b,
            p,
            s,
            "the reference".into(),
            format!("ratio {}: {}", f(s / p, 2), verdict(s / p, b)),
        );
        let (p, s) = both("wall_s");
        let b = Bound::AtMost(30.0);
        let not_comparable =
            "not comparable: one thread beside another run (the bench measures it)";
        row(
            format!("{at}: wall time to 1 s (s; here one thread beside another run, the bench measures it on the whole machine)"),
            b,
            p,
            s,
            not_comparable.into(),
            not_comparable.into(),
        );
    }
    table.write_to(&mut md);
    (md, lines)
}

pub(super) fn still_figure(
    path: &Path,
    c: &CaseSpec,
    paper: &Done,
    stab: &Done,
    pn: &str,
    sn: &str,
    quick: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let series = |d: &Done| {
        still_water(d, c.settle(), c.window(quick))
            .map(|w| w.err)
            .unwrap_or_default()
    };
    let (a, b) = (series(paper), series(stab));
    let lim = a
        .iter()
        .chain(&b)
        .map(|p| p.1.abs())
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max)
        * 1.05;
    let panel = |name: &str, pts: Vec<(f64, f64)>, k: usize| Panel {
        title: format!("bottom pressure error, {name}"),
        x_desc: "t (s)".into(),
        y_desc: "(p - rho0 g H) / rho0 g H (%)".into(),
        lines: vec![Line::new(name, pts, k)],
        y_range: Some((-lim, lim)),
        ..Panel::fitted()
    };
    line_panels(path, &[panel(pn, a, 0), panel(sn, b, 1)], (620, 400))
}

pub(super) fn snapshot_figure(
    path: &Path,
    c: &CaseSpec,
    paper: &Done,
    stab: &Done,
    pn: &str,
    sn: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let s = paper.scene();
    let l = s.column.width_m;
    let to_t = |t: f64| t * (2.0 * s.fluid.gravity_m_s2 / l).sqrt();
    let mut panels: Vec<SnapshotPanel> = Vec::new();
    for &t in &s.snapshots.times_s {
        for (name, d) in [(pn, paper), (sn, stab)] {
            let pts = snapshot_at(&d.snapshots, t)
                .map(|sn| {
                    (0..sn.x.len())
                        .filter(|&i| sn.kind[i] != ParticleKind::Dummy)
                        .map(|i| {
                            (
                                sn.x[i],
                                sn.y[i],
                                sn.pressure[i],
                                sn.kind[i] == ParticleKind::Fluid,
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            let title = match snapshot_at(&d.snapshots, t) {
                Some(_) => format!("{name}, T = {} (t = {t} s)", f(to_t(t), 1)),
                None => format!("{name}, T = {}: not reached", f(to_t(t), 1)),
            };
            panels.push((title, pts));
        }
    }
    snapshot_grid(
        path,
        &format!("{}, dr = {} m: {pn} and {sn}", c.title, paper.dr()),
        &panels,
        2,
        (s.tank.length_m / l, s.tank.height_m / l),
        l,
    )
}
