//! The convergence section: observed orders, GCI and Richardson against
//! the experiments, and the model against itself.

use super::*;

/// The verdict on the asymptotic range: Roache's ratio within `tol` of 1
/// and an observed order inside the plausible band (a p far above the
/// scheme's formal order means the three values only happen to line up).
pub(super) fn asym_sentence(ratio: f64, order: f64, tol: f64, band: (f64, f64)) -> String {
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

pub(super) fn convergence_section(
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
    let _ = writeln!(
        md,
        "{}\n",
        text(
            "convergence",
            &[
                ("tol", tol.to_string()),
                ("agree_pct", format!("{:.0}", 200.0 * tol)),
            ],
        )
    );
    if let Some(note) = study_text(ctx, "convergence") {
        let _ = writeln!(md, "{note}\n");
    }
    let _ = writeln!(md, "| experiment | variant | kernel | probe | reference | measure | E by spacing (coarse → fine) | pairwise orders | slope (R²) | GCI p (3 finest) | p (3 coarsest) | E at dr → 0 (Richardson) | GCI fine % | asymptotic ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    let sentences = error_rows(md, ec, tol, band);
    let _ = writeln!(md);
    for s in sentences {
        let _ = writeln!(md, "- {s}");
    }
    let _ = writeln!(
        md,
        "\n### The model against itself\n\n{}\n",
        text("self_convergence", &[])
    );
    let _ = writeln!(md, "| experiment | variant | kernel | probe | window end (s) | difference to finest, by spacing | slope (R²) | order (3 finest) | Richardson error of finest % | time-mean GCI p | GCI fine % | asymptotic ratio |\n|---|---|---|---|---|---|---|---|---|---|---|---|");
    let sent = self_rows(md, sc, tol, band);
    let _ = writeln!(md);
    for s in sent {
        let _ = writeln!(md, "- {s}");
    }
    let _ = writeln!(md);
}

/// "dr: value" pairs, two decimals.
fn by_spacing(pts: &[(f64, f64)]) -> String {
    let pair = |(d, v): &(f64, f64)| format!("{d}: {v:.2}");
    pts.iter().map(pair).collect::<Vec<_>>().join(", ")
}

/// A slope and its R², or "–".
fn slope_cell(slope: Option<(f64, f64)>) -> String {
    slope.map_or("–".into(), |(s, r2)| format!("{s:.2} ({r2:.2})"))
}

/// The error-convergence table's rows; the MRE rows' sentences.
fn error_rows(md: &mut String, ec: &[ErrorConvergence], tol: f64, band: (f64, f64)) -> Vec<String> {
    let mut sentences = Vec::new();
    for e in ec {
        let es = by_spacing(&e.points);
        let pw = e
            .pairwise
            .iter()
            .map(|(_, _, p)| fo(*p, 2))
            .collect::<Vec<_>>()
            .join(", ");
        let slope = slope_cell(e.slope);
        let no_gci = |p: String| (p, "–".into(), "–".into(), "–".into());
        let (p, ext, gf, ar) = match &e.gci {
            Some(Ok(g)) => (
                f(g.order, 2),
                f(g.extrapolated, 2),
                f(g.gci_fine * 100.0, 1),
                f(g.asymptotic_ratio, 3),
            ),
            Some(Err(fail)) => no_gci(fail.to_string()),
            None => no_gci("needs 3 spacings".into()),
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
    sentences
}

/// The model-against-itself table's rows; their sentences.
fn self_rows(md: &mut String, sc: &[SelfConvergence], tol: f64, band: (f64, f64)) -> Vec<String> {
    let mut sent = Vec::new();
    for s in sc {
        let (d, slope) = (by_spacing(&s.diff_to_finest), slope_cell(s.slope));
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
    sent
}

/// Landing against interpolated sampling (`analysis::sampling_effects`),
/// when the study runs both.
pub(super) fn sampling_section(ctx: &Ctx, md: &mut String) {
    let effects = analysis::sampling_effects(ctx.input.study, ctx.input.cases, ctx.input.data);
    if effects.is_empty() {
        return;
    }
    let _ = writeln!(
        md,
        "## Sampling: landing steps against interpolated samples\n\n{}\n",
        text("sampling", &[])
    );
    let _ = writeln!(md, "| experiment | variant | kernel | dr (m) | probe | sampling % | largest difference | parts at (s) | next spacing (m) | next spacing % | ratio | steps land | steps interpolate |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for e in &effects {
        let (next_dr, next_pct) = match e.next_spacing_pct {
            Some((dr, pct)) => (dr.to_string(), f(pct, 3)),
            None => ("–".into(), "–".into()),
        };
        let ratio = e.ratio().map_or("–".into(), |r| f(r, 3));
        let _ = writeln!(
            md,
            "| {} | {} | {} | {} | {} | {} | {:.3e} | {} | {next_dr} | {next_pct} | {ratio} | {} | {} |",
            e.experiment,
            variant_label(&e.variant),
            e.kernel,
            e.spacing_m,
            e.probe,
            f(e.sampling_pct, 3),
            e.sampling_max,
            e.parts_at_s.map_or("never".into(), |t| f(t, 3)),
            e.steps_land,
            e.steps_interpolate
        );
    }
    let median = |mut v: Vec<f64>| {
        v.sort_by(f64::total_cmp);
        v.get(v.len() / 2).copied().unwrap_or(f64::NAN)
    };
    let worst = effects
        .iter()
        .filter_map(|e| Some((e.ratio()?, e)))
        .reduce(|w, c| if c.0 > w.0 { c } else { w });
    let ratios: Vec<f64> = effects
        .iter()
        .filter_map(analysis::SamplingEffect::ratio)
        .filter(|r| r.is_finite())
        .collect();
    let steps: Vec<f64> = effects
        .iter()
        .map(|e| e.steps_interpolate as f64 / e.steps_land as f64)
        .collect();
    let _ = writeln!(
        md,
        "\nOver {} probe series: the sampling change is a median {} of the next spacing's difference{}; interpolating runs take a median {} of the landing runs' steps.\n",
        effects.len(),
        f(median(ratios), 3),
        match worst {
            Some((r, e)) => format!(
                " and at most {} ({} {} {} m, {})",
                f(r, 3),
                e.experiment,
                e.kernel,
                e.spacing_m,
                e.probe
            ),
            None => String::new(),
        },
        f(median(steps), 3)
    );
}
