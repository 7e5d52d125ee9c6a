//! Tables: rows are variants, columns are measures, each beside the
//! reference variant's.

use super::*;

use crate::stress::{e3, f, noise_rms, outcome, still_water, Done};
use isph_harness::table::Table as MdTable;
use isph_solver::ParticleKind;

// ---------------------------------------------------------------------------
// Tables: rows are variants, columns are measures.

/// How a measure is compared with the baseline's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) enum Cmp {
    /// variant / baseline
    Ratio,
    /// variant - baseline (for percentages and signed values)
    Diff,
}

pub(super) struct Col {
    pub(super) head: String,
    pub(super) key: String,
    pub(super) digits: usize,
    /// Scientific notation.
    pub(super) sci: bool,
    pub(super) cmp: Cmp,
}

pub(super) fn col(head: impl Into<String>, key: impl Into<String>, digits: usize, cmp: Cmp) -> Col {
    Col {
        head: head.into(),
        key: key.into(),
        digits,
        sci: false,
        cmp,
    }
}

pub(super) fn fmt_val(c: &Col, v: f64) -> String {
    if c.sci {
        e3(v)
    } else {
        f(v, c.digits)
    }
}

pub(super) fn fmt_effect(c: &Col, v: f64, base: f64) -> String {
    if !v.is_finite() || !base.is_finite() {
        return isph_harness::format::NO_VALUE.into();
    }
    match c.cmp {
        Cmp::Ratio if base == 0.0 && v == 0.0 => "x1".into(),
        Cmp::Ratio if base == 0.0 => "n/a (paper 0)".into(),
        Cmp::Ratio => format!("x{}", f(v / base, 2)),
        Cmp::Diff => {
            let d = v - base;
            let s = fmt_val(c, d);
            if d > 0.0 {
                format!("+{s}")
            } else {
                s
            }
        }
    }
}

/// One table of a case at one spacing.
#[derive(Default)]
pub(super) struct Table {
    pub(super) cols: Vec<Col>,
    /// (variant, outcome, values)
    pub(super) rows: Vec<(String, String, Vec<f64>)>,
}

impl Table {
    pub(super) fn value(&self, variant: &str, key: &str) -> f64 {
        let Some(k) = self.cols.iter().position(|c| c.key == key) else {
            return f64::NAN;
        };
        self.rows
            .iter()
            .find(|r| r.0 == variant)
            .map_or(f64::NAN, |r| r.2[k])
    }

    pub(super) fn markdown(&self) -> String {
        let heads = self.cols.iter().map(|c| c.head.clone());
        let mut t = MdTable::new(
            ["variant".to_string(), "outcome".into()]
                .into_iter()
                .chain(heads),
        );
        for (name, oc, vals) in &self.rows {
            let cells = self.cols.iter().zip(vals).map(|(c, v)| fmt_val(c, *v));
            t.row(
                [format!("`{name}`"), oc.replace('|', "/")]
                    .into_iter()
                    .chain(cells),
            );
        }
        t.render()
    }

    /// Each variant's measures against the first row's.
    pub(super) fn effects(&self) -> String {
        let Some((base_name, _, base)) = self.rows.first() else {
            return String::new();
        };
        let heads = self.cols.iter().map(|c| match c.cmp {
            Cmp::Ratio => format!("{} (ratio)", c.head),
            Cmp::Diff => format!("{} (difference)", c.head),
        });
        let mut t = MdTable::new(
            [format!("variant vs `{base_name}`")]
                .into_iter()
                .chain(heads),
        );
        for (name, _, vals) in self.rows.iter().skip(1) {
            let cells =
                (self.cols.iter().zip(vals).zip(base)).map(|((c, v), b)| fmt_effect(c, *v, *b));
            t.row([format!("`{name}`")].into_iter().chain(cells));
        }
        t.render()
    }
}

/// Steps, PPE iterations, wall time, cost and fallbacks of a run.
pub(super) fn cost_cols() -> Vec<Col> {
    vec![
        col("steps", "steps", 0, Cmp::Ratio),
        col("mean PPE iterations", "ppe_iterations_mean", 1, Cmp::Ratio),
        col("wall (s)", "wall_s", 1, Cmp::Ratio),
        col(
            "µs per particle-step",
            "us_per_particle_step",
            2,
            Cmp::Ratio,
        ),
        col(
            "kernel-correction fallbacks",
            "kernel_correction_fallbacks",
            0,
            Cmp::Diff,
        ),
    ]
}

pub(super) fn cost_vals(d: &Done) -> Vec<f64> {
    match d.ok() {
        Some(o) => {
            let ps = o.summary.steps as f64 * o.summary.particles.total as f64;
            vec![
                o.summary.steps as f64,
                o.summary.ppe_iterations.mean,
                d.wall_s,
                if ps > 0.0 {
                    d.wall_s * 1e6 / ps
                } else {
                    f64::NAN
                },
                o.summary.kernel_correction_fallbacks as f64,
            ]
        }
        None => vec![f64::NAN; 5],
    }
}

pub(super) fn still_table(case: &CaseSpec, runs: &[(&VariantSpec, &Done)], quick: bool) -> Table {
    let mut cols = vec![
        col(
            "fastest particle after settling / sqrt(gH)",
            "vmax_settled_over_sqrt_gh",
            3,
            Cmp::Ratio,
        ),
        col(
            "largest RMS speed after settling / sqrt(gH)",
            "vrms_settled_over_sqrt_gh",
            3,
            Cmp::Ratio,
        ),
        col(
            "closest fluid pair / dr at the end",
            "closest_pair_end_dr",
            3,
            Cmp::Ratio,
        ),
        col(
            "largest single bottom-p error after settling (% of rho0 g H)",
            "max_sample_error_pct",
            2,
            Cmp::Ratio,
        ),
        col(
            "drift of the bottom-p error (points)",
            "drift_pct",
            2,
            Cmp::Diff,
        ),
        col(
            "largest window mean of the error (%)",
            "worst_window_pct",
            2,
            Cmp::Ratio,
        ),
        col("bounded (stress definition)", "bounded", 0, Cmp::Diff),
    ];
    cols[0].sci = true;
    cols[1].sci = true;
    cols.extend(cost_cols());
    let rows = runs
        .iter()
        .map(|(v, d)| {
            let mut vals = match still_water(d, case.settle(), case.window(quick)) {
                Some(w) => vec![
                    w.vmax_settled / w.sqrt_gh,
                    w.vrms_settled / w.sqrt_gh,
                    w.last.nn_min,
                    w.max_err,
                    w.drift,
                    w.worst_window,
                    f64::from(w.bounded as u8),
                ],
                None => vec![f64::NAN; 7],
            };
            vals.extend(cost_vals(d));
            (v.name.clone(), outcome(d), vals)
        })
        .collect();
    Table { cols, rows }
}

pub(super) fn dam_table(
    case: &CaseSpec,
    runs: &[(&VariantSpec, &Done)],
    reference: &[(f64, f64)],
) -> Table {
    let t_of = |d: &Done, t: f64| {
        let s = d.scene();
        t * (2.0 * s.fluid.gravity_m_s2 / s.column.width_m).sqrt()
    };
    let Some(first) = runs.first() else {
        return Table::default();
    };
    let snap_times = first
        .1
        .job
        .scene
        .as_ref()
        .map(|s| s.snapshots.times_s.clone())
        .unwrap_or_default();
    let mut cols = Vec::new();
    for &t in &case.connected_at_s {
        let tt = f(t_of(first.1, t), 1);
        cols.push(col(
            format!("% fluid outside the main body, T = {tt}"),
            format!("outside_pct_t{t}"),
            2,
            Cmp::Diff,
        ));
        cols.push(col(
            format!("closest fluid pair / dr, T = {tt}"),
            format!("closest_pair_dr_t{t}"),
            3,
            Cmp::Ratio,
        ));
    }
    cols.push(col(
        "right-wall pressure noise (rho0 g H)",
        "pressure_noise_rho_g_h",
        3,
        Cmp::Ratio,
    ));
    cols.push(col(
        "front MRE up to the right wall (%)",
        "front_mre_pct",
        2,
        Cmp::Diff,
    ));
    cols.push(col(
        "front points used (a faulted run: those it reached)",
        "front_points",
        0,
        Cmp::Diff,
    ));
    for &t in &snap_times {
        cols.push(col(
            format!("free-surface particles, T = {}", f(t_of(first.1, t), 1)),
            format!("free_surface_t{t}"),
            0,
            Cmp::Ratio,
        ));
    }
    cols.extend(cost_cols());
    let sensor = case.pressure_sensor.clone().unwrap_or_default();
    let after = case.noise_after_s.unwrap_or(0.35);
    let rows = runs
        .iter()
        .map(|(v, d)| {
            let dr = d.dr();
            let mut vals = Vec::new();
            for &t in &case.connected_at_s {
                match snapshot_at(&d.snapshots, t) {
                    Some(s) => {
                        let b = body_stats(s, dr);
                        vals.push(b.outside_pct);
                        vals.push(b.closest_dr);
                    }
                    None => vals.extend([f64::NAN, f64::NAN]),
                }
            }
            let (noise, mre) = match d.ok() {
                Some(_) => {
                    let s = d.scene();
                    let rgh = s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * s.column.height_m;
                    let p: Vec<f64> = d
                        .series(&sensor)
                        .iter()
                        .filter(|q| q.0 >= after)
                        .map(|q| q.1)
                        .collect();
                    (
                        noise_rms(&p, 4) / rgh,
                        mre_pct(&d.series("front_x_m"), reference),
                    )
                }
                None => (f64::NAN, (f64::NAN, 0)),
            };
            vals.push(noise);
            vals.push(mre.0);
            vals.push(mre.1 as f64);
            for &t in &snap_times {
                vals.push(snapshot_at(&d.snapshots, t).map_or(f64::NAN, |s| {
                    s.free_surface
                        .iter()
                        .zip(&s.kind)
                        .filter(|(fs, k)| **fs && **k == ParticleKind::Fluid)
                        .count() as f64
                }));
            }
            vals.extend(cost_vals(d));
            (v.name.clone(), outcome(d), vals)
        })
        .collect();
    Table { cols, rows }
}
