//! From case folders to numbers: one result row per (case, probe,
//! reference), and the convergence estimates of each quantity.

use crate::case::Case;
use crate::convergence::{gci, loglog_slope, pairwise_order, Gci, GciFailure};
use crate::metrics::{error_metrics, interp, paired};
use crate::pressure::{filtered_nrmse, measures, PressureMeasures};
use crate::spec::{Experiment, ProbeSpec, Reference, Study};
use crate::store::CaseData;
use isph_solver::Scene;
use std::collections::BTreeMap;

/// One row of results.csv.
#[derive(Clone, Debug, PartialEq)]
pub struct ResultRow {
    pub experiment: String,
    pub scene: String,
    pub variant: String,
    pub kernel: String,
    pub spacing_m: f64,
    pub probe: String,
    /// Reference name, or "none" where no published reference exists.
    pub reference: String,
    pub reference_file: String,
    pub role: String,
    pub mre_pct: f64,
    pub nrmse_pct: f64,
    pub n_points: usize,
    /// Largest model value of the probe over the run (m, or Pa).
    pub model_max: f64,
    pub wall_s: f64,
    pub particles: usize,
    pub steps: usize,
    pub ppe_iters_mean: f64,
    pub t_reached_s: f64,
    /// "complete", "fault: ...", "failed: ..." or "not run".
    pub status: String,
    pub case_id: String,
    /// A pressure reference's measures: (model, reference), in the
    /// reference's units; there `mre_pct` is NaN (undefined) and
    /// `nrmse_pct` is that of the filtered signals.
    pub pressure: Option<(PressureMeasures, PressureMeasures)>,
}

impl ResultRow {
    /// The error `metric`: `mre_pct` for "mre_pct", else `nrmse_pct`.
    pub fn metric(&self, metric: &str) -> f64 {
        if metric == "mre_pct" {
            self.mre_pct
        } else {
            self.nrmse_pct
        }
    }
}

/// The model series of one probe in a reference's units.
pub fn model_in_reference_units(
    data: &CaseData,
    probe: &str,
    r: &Reference,
    scene: &Scene,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let v = data.probe(probe)?;
    let ft = r.time_unit.factor(scene);
    let fv = r.value_unit.factor(scene);
    let (t, v): (Vec<f64>, Vec<f64>) = data
        .t
        .iter()
        .zip(v)
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .map(|(t, v)| (t * ft, v * fv))
        .unzip();
    Some((t, v))
}

/// The pressure measures of a case's probe and of the reference (both in
/// the reference's units), and the NRMSE % of the filtered model against
/// the filtered reference with its number of points; None if the
/// reference is not a pressure reference or the probe is missing.
pub fn score_pressure(
    data: &CaseData,
    probe: &str,
    r: &Reference,
    scene: &Scene,
) -> Option<(PressureMeasures, PressureMeasures, f64, usize)> {
    let spec = r.pressure.as_ref()?;
    let set = spec.settings(r.value_unit, scene);
    let (mt, mv) = model_in_reference_units(data, probe, r, scene)?;
    let (wt, _) = r.window_points(scene);
    let end = wt.last().copied().unwrap_or(f64::NAN);
    let ours = measures(&mt, &mv, &set, end);
    let theirs = measures(&r.t, &r.v, &set, end);
    let (nrmse, n) = filtered_nrmse((&mt, &mv), (&r.t, &r.v), set.filter_width, &wt);
    Some((ours, theirs, nrmse, n))
}

/// Error of a case's probe against one reference, over the valid window.
pub fn score(
    data: &CaseData,
    probe: &str,
    r: &Reference,
    scene: &Scene,
) -> crate::metrics::ErrorMetrics {
    let (rt, rv) = r.window_points(scene);
    match model_in_reference_units(data, probe, r, scene) {
        Some((mt, mv)) => error_metrics(&paired(&mt, &mv, &rt, &rv)),
        None => error_metrics(&[]),
    }
}

/// Status text of a case.
pub fn status_of(data: Option<&CaseData>, failure: Option<&String>) -> String {
    match (data, failure) {
        (Some(d), _) => match &d.record.fault {
            None => "complete".into(),
            Some(f) => format!("fault: {f}"),
        },
        (None, Some(f)) => format!("failed: {f}"),
        (None, None) => "not run".into(),
    }
}

/// Every result row of the planned cases.
pub fn result_rows(
    study: &Study,
    cases: &[Case],
    data: &BTreeMap<String, CaseData>,
    failures: &BTreeMap<String, String>,
) -> Vec<ResultRow> {
    let mut rows = Vec::new();
    for case in cases {
        let exp = &study.experiments[case.experiment];
        let d = data.get(&case.id);
        let status = status_of(d, failures.get(&case.id));
        for probe in &exp.probes {
            let model_max = d
                .and_then(|d| d.probe(&probe.name))
                .map(|v| {
                    v.iter()
                        .copied()
                        .filter(|x| x.is_finite())
                        .fold(f64::NAN, f64::max)
                })
                .unwrap_or(f64::NAN);
            let row = ResultRow {
                experiment: exp.key.clone(),
                scene: case.scene.name.clone(),
                variant: case.variant.clone(),
                kernel: case.kernel.name().to_string(),
                spacing_m: case.spacing_m,
                probe: probe.name.clone(),
                reference: "none".into(),
                reference_file: String::new(),
                role: "none".into(),
                mre_pct: f64::NAN,
                nrmse_pct: f64::NAN,
                n_points: 0,
                model_max,
                wall_s: d.map(|d| d.record.wall_s).unwrap_or(f64::NAN),
                particles: d.map(|d| d.summary.particles.total).unwrap_or(0),
                steps: d.map(|d| d.summary.steps).unwrap_or(0),
                ppe_iters_mean: d.map(|d| d.summary.ppe_iterations.mean).unwrap_or(f64::NAN),
                t_reached_s: d.map(|d| d.summary.t_reached_s).unwrap_or(f64::NAN),
                status: status.clone(),
                case_id: case.id.clone(),
                pressure: None,
            };
            let scored: Vec<&Reference> = probe.scored().collect();
            if scored.is_empty() {
                rows.push(row);
                continue;
            }
            for r in scored {
                let mut row = row.clone();
                row.reference = r.name.clone();
                row.reference_file = r.display_file.clone();
                row.role = r.role.name().into();
                if let Some(d) = d {
                    if r.pressure.is_some() {
                        if let Some((ours, theirs, nrmse, n)) =
                            score_pressure(d, &probe.name, r, &case.scene)
                        {
                            row.nrmse_pct = nrmse;
                            row.n_points = n;
                            row.pressure = Some((ours, theirs));
                        }
                    } else {
                        let m = score(d, &probe.name, r, &case.scene);
                        row.mre_pct = m.mre_pct;
                        row.nrmse_pct = m.nrmse_pct;
                        row.n_points = m.n_points;
                    }
                }
                rows.push(row);
            }
        }
    }
    rows
}

/// Convergence of one error measure over spacing.
#[derive(Clone, Debug)]
pub struct ErrorConvergence {
    pub experiment: String,
    pub variant: String,
    pub kernel: String,
    pub probe: String,
    pub reference: String,
    pub metric: &'static str,
    /// (spacing, error), coarsest first.
    pub points: Vec<(f64, f64)>,
    /// (coarse dr, fine dr, order) between successive spacings.
    pub pairwise: Vec<(f64, f64, Option<f64>)>,
    /// (slope, R^2) of ln E on ln dr.
    pub slope: Option<(f64, f64)>,
    /// GCI of the three finest spacings.
    pub gci: Option<Result<Gci, GciFailure>>,
    /// The same from the three coarsest (with four or more spacings): an
    /// order that agrees with the finest triple's is a sign of the
    /// asymptotic range.
    pub gci_coarse_triple: Option<Result<Gci, GciFailure>>,
}

fn error_convergence(
    points: Vec<(f64, f64)>,
    head: (&str, &str, &str, &str, &str, &'static str),
) -> ErrorConvergence {
    let mut pts = points;
    pts.sort_by(|a, b| b.0.total_cmp(&a.0));
    let pairwise = pts
        .windows(2)
        .map(|w| {
            (
                w[0].0,
                w[1].0,
                pairwise_order(w[0].0, w[0].1, w[1].0, w[1].1),
            )
        })
        .collect();
    let (dr, e): (Vec<f64>, Vec<f64>) = pts.iter().copied().unzip();
    let slope = loglog_slope(&dr, &e).map(|(s, _, r2)| (s, r2));
    let gci3 = if pts.len() >= 3 {
        let n = pts.len();
        let (a, b, c) = (pts[n - 1], pts[n - 2], pts[n - 3]);
        Some(gci([a.0, b.0, c.0], [a.1, b.1, c.1]))
    } else {
        None
    };
    let coarse3 = if pts.len() >= 4 {
        let (a, b, c) = (pts[2], pts[1], pts[0]);
        Some(gci([a.0, b.0, c.0], [a.1, b.1, c.1]))
    } else {
        None
    };
    ErrorConvergence {
        experiment: head.0.into(),
        variant: head.1.into(),
        kernel: head.2.into(),
        probe: head.3.into(),
        reference: head.4.into(),
        metric: head.5,
        points: pts,
        pairwise,
        slope,
        gci: gci3,
        gci_coarse_triple: coarse3,
    }
}

/// Orders and GCI of MRE and NRMSE against each scored reference.
pub fn error_convergences(rows: &[ResultRow]) -> Vec<ErrorConvergence> {
    let mut groups: BTreeMap<(String, String, String, String, String), Vec<&ResultRow>> =
        BTreeMap::new();
    for r in rows.iter().filter(|r| r.role != "none") {
        groups
            .entry((
                r.experiment.clone(),
                r.variant.clone(),
                r.kernel.clone(),
                r.probe.clone(),
                r.reference.clone(),
            ))
            .or_default()
            .push(r);
    }
    let mut out = Vec::new();
    for ((e, v, k, p, r), rs) in groups {
        for metric in ["mre_pct", "nrmse_pct"] {
            let pts: Vec<(f64, f64)> = rs
                .iter()
                .map(|x| (x.spacing_m, x.metric(metric)))
                .filter(|(_, y)| y.is_finite())
                .collect();
            if pts.len() >= 2 {
                out.push(error_convergence(pts, (&e, &v, &k, &p, &r, metric)));
            }
        }
    }
    out
}

/// The model's convergence to itself for one (experiment, variant, kernel,
/// probe): each spacing against the finest, on a common time grid.
#[derive(Clone, Debug)]
pub struct SelfConvergence {
    pub experiment: String,
    pub variant: String,
    pub kernel: String,
    pub probe: String,
    /// End of the comparison window (s).
    pub t_end_s: f64,
    pub finest_m: f64,
    /// (spacing, RMS difference to the finest / range of the finest, %).
    pub diff_to_finest: Vec<(f64, f64)>,
    pub slope: Option<(f64, f64)>,
    /// Order from the RMS differences of successive solutions of the three
    /// finest spacings (Celik et al. with norms), and the Richardson estimate
    /// of the finest run's own error (% of its range).
    pub order_three_finest: Option<Result<f64, GciFailure>>,
    pub richardson_error_pct: Option<f64>,
    /// GCI of the probe's time mean over the window (three finest).
    pub mean_gci: Option<Result<Gci, GciFailure>>,
}

/// A time series: (times, values).
type Series = (Vec<f64>, Vec<f64>);

/// The sample times of a probe's comparison window: multiples of the
/// scene's sample interval up to the window's end or `t_last`, whichever
/// comes first (returned too).
fn window_grid(probe: &ProbeSpec, scene: &Scene, t_last: f64) -> (f64, Vec<f64>) {
    let t_end = probe.window_end(scene).map_or(t_last, |w| w.min(t_last));
    let dt = scene.probes.sample_interval_s;
    let n = (t_end / dt).floor() as usize;
    let grid = (0..=n)
        .map(|k| k as f64 * dt)
        .filter(|t| *t <= t_end)
        .collect();
    (t_end, grid)
}

/// Max minus min of a series interpolated onto `grid` (NaN if empty).
fn range_on(grid: &[f64], s: &Series) -> f64 {
    let vals: Vec<f64> = grid.iter().filter_map(|t| interp(&s.0, &s.1, *t)).collect();
    vals.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - vals.iter().copied().fold(f64::INFINITY, f64::min)
}

fn rms_diff(grid: &[f64], a: &Series, b: &Series) -> f64 {
    let mut s = 0.0;
    let mut n = 0usize;
    for &t in grid {
        if let (Some(x), Some(y)) = (interp(&a.0, &a.1, t), interp(&b.0, &b.1, t)) {
            s += (x - y) * (x - y);
            n += 1;
        }
    }
    if n == 0 {
        f64::NAN
    } else {
        (s / n as f64).sqrt()
    }
}

fn series(d: &CaseData, probe: &str) -> Option<(Vec<f64>, Vec<f64>)> {
    let v = d.probe(probe)?;
    Some(
        d.t.iter()
            .zip(v)
            .filter(|(t, v)| t.is_finite() && v.is_finite())
            .map(|(t, v)| (*t, *v))
            .unzip(),
    )
}

pub fn self_convergences(
    study: &Study,
    cases: &[Case],
    data: &BTreeMap<String, CaseData>,
) -> Vec<SelfConvergence> {
    let mut groups: BTreeMap<(usize, String, String), Vec<&Case>> = BTreeMap::new();
    for c in cases {
        if data.contains_key(&c.id) {
            groups
                .entry((c.experiment, c.variant.clone(), c.kernel.name().to_string()))
                .or_default()
                .push(c);
        }
    }
    let mut out = Vec::new();
    for ((ei, variant, kernel), mut cs) in groups {
        if cs.len() < 2 {
            continue;
        }
        cs.sort_by(|a, b| a.spacing_m.total_cmp(&b.spacing_m));
        let exp: &Experiment = &study.experiments[ei];
        for probe in &exp.probes {
            let ser: Vec<(f64, Series)> = cs
                .iter()
                .filter_map(|c| series(&data[&c.id], &probe.name).map(|s| (c.spacing_m, s)))
                .filter(|(_, s)| s.0.len() >= 2)
                .collect();
            if ser.len() < 2 {
                continue;
            }
            let t_last = ser
                .iter()
                .map(|(_, s)| *s.0.last().unwrap())
                .fold(f64::INFINITY, f64::min);
            let (t_end, grid) = window_grid(probe, &cs[0].scene, t_last);
            let finest = &ser[0].1;
            let range = range_on(&grid, finest);
            if range.is_nan() || range <= 0.0 {
                continue;
            }
            let diff_to_finest: Vec<(f64, f64)> = ser[1..]
                .iter()
                .map(|(dr, s)| (*dr, rms_diff(&grid, s, finest) / range * 100.0))
                .collect();
            let (dr, e): (Vec<f64>, Vec<f64>) = diff_to_finest.iter().copied().unzip();
            let slope = loglog_slope(&dr, &e).map(|(s, _, r2)| (s, r2));
            let mean = |s: &Series| {
                let v: Vec<f64> = grid.iter().filter_map(|t| interp(&s.0, &s.1, *t)).collect();
                v.iter().sum::<f64>() / v.len().max(1) as f64
            };
            let (mut order3, mut rich, mut mean_gci) = (None, None, None);
            if ser.len() >= 3 {
                let (h1, f1) = (&ser[0].0, &ser[0].1);
                let (h2, f2) = (&ser[1].0, &ser[1].1);
                let (h3, f3) = (&ser[2].0, &ser[2].1);
                let e21 = rms_diff(&grid, f2, f1);
                let e32 = rms_diff(&grid, f3, f2);
                // Norms are positive: the GCI iteration on (0, e21, e21 + e32)
                // solves the same equation for p as on the differences.
                let g = gci([*h1, *h2, *h3], [0.0, e21, e21 + e32]);
                order3 = Some(g.map(|g| g.order));
                if let Ok(g) = g {
                    let a = g.r21.powf(g.order);
                    rich = Some(e21 / (a - 1.0) / range * 100.0);
                }
                mean_gci = Some(gci([*h1, *h2, *h3], [mean(f1), mean(f2), mean(f3)]));
            }
            out.push(SelfConvergence {
                experiment: exp.key.clone(),
                variant: variant.clone(),
                kernel: kernel.clone(),
                probe: probe.name.clone(),
                t_end_s: t_end,
                finest_m: ser[0].0,
                diff_to_finest,
                slope,
                order_three_finest: order3,
                richardson_error_pct: rich,
                mean_gci,
            });
        }
    }
    out
}

/// What interpolated sampling changes in one probe of one case (issue 29):
/// the run that lands on every sample time against its twin that
/// interpolates, each difference as an RMS over the probe's window, in % of
/// the range of the interpolating run's series; beside it the difference
/// between this spacing and the next finer one (both interpolating), which
/// the sampling change must stay far below.
#[derive(Clone, Debug)]
pub struct SamplingEffect {
    pub experiment: String,
    /// The variant without its `numerics.sampling` part.
    pub variant: String,
    pub kernel: String,
    pub spacing_m: f64,
    pub probe: String,
    pub sampling_pct: f64,
    /// Largest |land - interpolate| over the window, in the probe's unit.
    pub sampling_max: f64,
    /// The first sample time at which |land - interpolate| exceeds 1 % of
    /// the range (None: never): where two runs part, the flow's own
    /// sensitivity to its step sequence takes over.
    pub parts_at_s: Option<f64>,
    /// (next finer spacing, RMS difference to it in % of the range).
    pub next_spacing_pct: Option<(f64, f64)>,
    pub steps_land: usize,
    pub steps_interpolate: usize,
}

impl SamplingEffect {
    /// The sampling change over the next spacing's difference.
    pub fn ratio(&self) -> Option<f64> {
        self.next_spacing_pct
            .map(|(_, pct)| self.sampling_pct / pct)
    }
}

/// Every pair of cases that differ only in `numerics.sampling` ("land"
/// against "interpolate", as the preset resolves it), probe by probe.
pub fn sampling_effects(
    study: &Study,
    cases: &[Case],
    data: &BTreeMap<String, CaseData>,
) -> Vec<SamplingEffect> {
    use isph_solver::scene::Sampling;
    let sampling = |c: &Case| isph_solver::scheme::Scheme::of(&c.scene.numerics).sampling;
    let rest = |c: &Case| -> String {
        c.overrides
            .iter()
            .filter(|(k, _)| k != "numerics.sampling")
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ")
    };
    let twin = |c: &Case, want: Sampling, dr: f64| {
        cases.iter().find(|o| {
            o.experiment == c.experiment
                && o.kernel == c.kernel
                && o.spacing_m == dr
                && sampling(o) == want
                && rest(o) == rest(c)
                && data.contains_key(&o.id)
        })
    };
    let mut out = Vec::new();
    for land in cases.iter().filter(|c| sampling(c) == Sampling::Land) {
        let (Some(ld), Some(interp_case)) = (
            data.get(&land.id),
            twin(land, Sampling::Interpolate, land.spacing_m),
        ) else {
            continue;
        };
        let id = &data[&interp_case.id];
        // the next finer spacing of the same interpolating variant
        let finer = cases
            .iter()
            .filter(|o| o.experiment == land.experiment && o.spacing_m < land.spacing_m)
            .map(|o| o.spacing_m)
            .fold(None, |m: Option<f64>, dr| Some(m.map_or(dr, |m| m.max(dr))))
            .and_then(|dr| twin(land, Sampling::Interpolate, dr));
        let exp: &Experiment = &study.experiments[land.experiment];
        for probe in &exp.probes {
            let (Some(a), Some(b)) = (series(ld, &probe.name), series(id, &probe.name)) else {
                continue;
            };
            if a.0.len() < 2 || b.0.len() < 2 {
                continue;
            }
            let t_last = a.0.last().unwrap().min(*b.0.last().unwrap());
            let (_, grid) = window_grid(probe, &land.scene, t_last);
            let range = range_on(&grid, &b);
            if range.is_nan() || range <= 0.0 {
                continue;
            }
            let sampling_max = grid
                .iter()
                .filter_map(|t| Some((interp(&a.0, &a.1, *t)? - interp(&b.0, &b.1, *t)?).abs()))
                .fold(0.0, f64::max);
            let parts_at_s = grid.iter().copied().find(|t| {
                match (interp(&a.0, &a.1, *t), interp(&b.0, &b.1, *t)) {
                    (Some(x), Some(y)) => (x - y).abs() > 0.01 * range,
                    _ => false,
                }
            });
            let next_spacing_pct = finer.and_then(|f| {
                let fs = series(&data[&f.id], &probe.name)?;
                Some((f.spacing_m, rms_diff(&grid, &b, &fs) / range * 100.0))
            });
            out.push(SamplingEffect {
                experiment: exp.key.clone(),
                variant: rest(land),
                kernel: land.kernel.name().to_string(),
                spacing_m: land.spacing_m,
                probe: probe.name.clone(),
                sampling_pct: rms_diff(&grid, &a, &b) / range * 100.0,
                sampling_max,
                parts_at_s,
                next_spacing_pct,
                steps_land: ld.summary.steps,
                steps_interpolate: id.summary.steps,
            });
        }
    }
    out
}
