//! The paper-layout tables (Tables 1-4 of the paper: error by spacing,
//! run time, kernels), ours beside the paper's numbers.

use super::*;

/// The kernel of the paper-layout tables: cubic if the study has it.
pub(super) fn table_kernel(study: &Study) -> KernelKind {
    if study.kernels.contains(&KernelKind::Cubic) {
        KernelKind::Cubic
    } else {
        study.kernels[0]
    }
}

/// The index of spacing `dr` in the paper's `spacings_m`.
fn paper_index(paper: &serde_json::Value, dr: f64) -> Option<usize> {
    let spacings = paper.get("spacings_m")?.as_array()?;
    spacings
        .iter()
        .position(|s| s.as_f64().is_some_and(|s| (s - dr).abs() < 1e-9))
}

pub(super) fn paper_value(
    paper: &serde_json::Value,
    table: &str,
    row: &str,
    metric: &str,
    dr: f64,
) -> Option<f64> {
    let k = paper_index(paper, dr)?;
    paper.get(table)?.get(row)?.get(metric)?.get(k)?.as_f64()
}

pub(super) fn paper_cpu(paper: &serde_json::Value, key: &str, dr: f64) -> Option<f64> {
    let k = paper_index(paper, dr)?;
    let t3 = paper
        .as_object()?
        .iter()
        .find(|(k, _)| k.starts_with("table3"))?
        .1;
    t3.get(key)?.get(k)?.as_f64()
}

pub(super) fn paper_particles(paper: &serde_json::Value, key: &str, dr: f64) -> Option<f64> {
    let k = paper_index(paper, dr)?;
    paper.get("particle_counts")?.get(key)?.get(k)?.as_f64()
}

pub(super) fn cell(ours: Option<&ResultRow>, metric: &str, paper: Option<f64>) -> String {
    let v = ours.map(|r| r.metric(metric));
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

/// The paper's number of a table key ("table4_..." -> "4").
fn table_number(key: &str) -> &str {
    let rest = key.trim_start_matches("table");
    rest.split('_').next().unwrap_or("?")
}

/// How a paper-layout cell reads.
const OURS_HDR: &str = "each cell: **ours** (paper)";

pub(super) fn tables(ctx: &Ctx, variant: &str, md: &mut String, kt: KernelKind) {
    for exp in &ctx.input.study.experiments {
        let Some(table) = exp.paper.table.as_deref() else {
            continue;
        };
        let paper_rows: Vec<_> = exp
            .probes
            .iter()
            .filter(|p| p.paper_row.is_some())
            .collect();
        paper_table_head(exp, table, &paper_rows, kt, md);
        paper_table_rows(ctx, exp, table, &paper_rows, variant, kt, md);
        every_reference(ctx, exp, variant, md);
        let _ = writeln!(md);
    }
    run_time_table(ctx, variant, md, kt);
    kernel_tables(ctx, variant, md);
}

/// A paper-layout error table's heading: what ours are scored against, and
/// the reference points the initial condition fixes.
fn paper_table_head(
    exp: &Experiment,
    table: &str,
    paper_rows: &[&ProbeSpec],
    kt: KernelKind,
    md: &mut String,
) {
    let ours_hdr = OURS_HDR;
    let num = table_number(table);
    let _ = writeln!(
        md,
        "## Table {num}: {} ({} kernel)\n\nError in %, {ours_hdr}; † marks a case that ended in a fault (scored over the points it reached, see Failed cases). Ours against:",
        exp.title,
        kt.name()
    );
    for p in paper_rows {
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
                let _ = writeln!(md, "- {}: {}", p.label, p.no_reference_text());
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
        "\n{} n = the reference points used in the cell.",
        initial_condition_rule()
    );
    if !fixed.is_empty() {
        let _ = writeln!(md, " Here {}. The paper does not say whether it counted such points: if it did, its numbers are that much lower than ours for the same model error, and the comparison of a cell with the paper's moves by that factor.", fixed.join("; "));
    }
}

/// The paper-layout rows: every spacing, each paper row's NRMSE and MRE,
/// ours beside the paper's.
fn paper_table_rows(
    ctx: &Ctx,
    exp: &Experiment,
    table: &str,
    paper_rows: &[&ProbeSpec],
    variant: &str,
    kt: KernelKind,
    md: &mut String,
) {
    let heads = paper_rows
        .iter()
        .flat_map(|p| [format!("{} NRMSE %", p.label), format!("{} MRE %", p.label)]);
    let mut t = Table::new(std::iter::once("dr (m)".to_string()).chain(heads));
    for dr in &ctx.spacings {
        let mut cells = vec![dr.to_string()];
        for p in paper_rows {
            let row = p.paper_row.as_deref().unwrap_or("");
            let pn = paper_value(&ctx.paper, table, row, "nrmse_pct", *dr);
            let pm = paper_value(&ctx.paper, table, row, "mre_pct", *dr);
            match p.primary() {
                Some(r) => {
                    let ours = ctx.row(&exp.key, variant, kt, *dr, &p.name, &r.name);
                    cells.extend([cell(ours, "nrmse_pct", pn), cell(ours, "mre_pct", pm)]);
                }
                None => {
                    let peak = ctx
                        .row(&exp.key, variant, kt, *dr, &p.name, "none")
                        .map(|r| r.model_max)
                        .filter(|v| v.is_finite())
                        .map_or(String::new(), |v| format!("; model peak {v:.3} m"));
                    let pf = |x: Option<f64>| x.map_or("–".into(), |x| x.to_string());
                    cells.push(format!("no published reference{peak} ({})", pf(pn)));
                    cells.push(format!("no published reference ({})", pf(pm)));
                }
            }
        }
        t.row(cells);
    }
    md.push('\n');
    t.write_to(md);
}

/// Every scored reference of an experiment and every kernel.
fn every_reference(ctx: &Ctx, exp: &Experiment, variant: &str, md: &mut String) {
    let study = ctx.input.study;
    // Every scored reference, every kernel.
    let _ = writeln!(
        md,
        "\nEvery scored reference and kernel for {} (MRE % / NRMSE % / points used):\n",
        exp.key
    );
    let mut t = Table::new(
        ["probe", "reference", "role", "kernel"]
            .map(String::from)
            .into_iter()
            .chain(ctx.spacings.iter().map(|dr| format!("{dr} m"))),
    );
    for p in &exp.probes {
        for r in p.scored() {
            for k in &study.kernels {
                let mut cells = vec![p.label.clone(), r.name.clone()];
                cells.extend([r.role.name(), k.name()].map(String::from));
                for dr in &ctx.spacings {
                    cells.push(
                        match ctx.row(&exp.key, variant, *k, *dr, &p.name, &r.name) {
                            Some(x) if x.n_points > 0 => {
                                let (m, n) = (f(x.mre_pct, 2), f(x.nrmse_pct, 2));
                                format!("{m} / {n} / {}", x.n_points)
                            }
                            _ => "–".into(),
                        },
                    );
                }
                t.row(cells);
            }
        }
    }
    t.write_to(md);
}

/// Table 3: run time, ours beside the paper's CPU seconds.
fn run_time_table(ctx: &Ctx, variant: &str, md: &mut String, kt: KernelKind) {
    let study = ctx.input.study;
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
            text(
                "table3_ran_here",
                &[
                    ("jobs", ctx.input.jobs.to_string()),
                    ("cpus", isph_harness::machine::logical_cpus().to_string()),
                    (
                        "threads",
                        crate::runner::threads_per_case(ctx.input.jobs).to_string(),
                    ),
                ],
            )
        } else {
            text("table3_recorded", &[])
        };
        let _ = writeln!(
            md,
            "## Table 3: run time ({} kernel)\n\n{}\n",
            kt.name(),
            text("table3", &[("how", how)])
        );
        let heads = cpu_exps.iter().flat_map(|(_, e)| {
            let k = &e.key;
            [
                format!("{k} particles"),
                format!("{k} ours (s)"),
                format!("{k} paper (s)"),
                "ratio".into(),
            ]
        });
        let mut t = Table::new(std::iter::once("dr (m)".to_string()).chain(heads));
        for dr in &ctx.spacings {
            let mut cells = vec![dr.to_string()];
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
                let n = d.map_or("–".into(), |d| d.summary.particles.total.to_string());
                cells.extend([
                    format!("{n} ({})", pp.map_or("–".into(), |v| v.to_string())),
                    format!("{}{mark}", fo(ours, 1)),
                    p.map_or("–".into(), |v| v.to_string()),
                    ratio,
                ]);
            }
            t.row(cells);
        }
        t.write_to(md);
        let _ = writeln!(md);
    }
}

/// Tables 4 and 5: the kernels' front MRE at the paper's kernel spacing.
fn kernel_tables(ctx: &Ctx, variant: &str, md: &mut String) {
    let study = ctx.input.study;
    let ours_hdr = OURS_HDR;
    // Tables 4, 5
    for exp in &study.experiments {
        let Some(kt_key) = exp.paper.kernel_table.as_deref() else {
            continue;
        };
        let kdr = exp.paper.kernel_spacing_m.unwrap_or(0.006);
        let num = table_number(kt_key);
        let Some(front) = exp.probes.iter().find(|p| p.name == "front_x_m") else {
            continue;
        };
        let Some(r) = front.primary() else { continue };
        let _ = writeln!(md, "## Table {num}: kernels, {} , dr = {kdr} m\n\nFront MRE %, {ours_hdr}; ours against `{}` ({}).\n", exp.title, r.display_file, r.name);
        let mut t = Table::new(["kernel", "front MRE %", "front NRMSE % (ours)", "points"]);
        for k in &study.kernels {
            let ours = ctx.row(&exp.key, variant, *k, kdr, &front.name, &r.name);
            let p = ctx
                .paper
                .get(kt_key)
                .and_then(|t| t.get(kernel_key(*k)))
                .and_then(|v| v.as_f64());
            t.row([
                k.name().to_string(),
                cell(ours, "mre_pct", p),
                ours.map_or("–".into(), |x| f(x.nrmse_pct, 2)),
                ours.map_or("–".into(), |x| x.n_points.to_string()),
            ]);
        }
        t.write_to(md);
        let _ = writeln!(md);
    }
}
