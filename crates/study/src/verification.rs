//! Verification against exact solutions (docs/verification.md): the
//! measures of an experiment with an `exact = { kind = ... }` entry, their
//! errors against the exact values at every spacing, observed orders
//! (least-squares slope, GCI of the three finest with its asymptotic-range
//! check, `crate::convergence`), log-log figures and the Markdown report.
//!
//! Cases:
//! - `standing_wave`: a small-amplitude standing wave in a closed tank; the
//!   period from the zero crossings of a wall-height probe, the amplitude
//!   decay rate from its extrema;
//! - `taylor_green`: the Taylor-Green vortex in a periodic box; the kinetic
//!   energy decay rate and the L2 velocity error at the end time (from the
//!   last snapshot);
//! - `hydrostatic`: still water; the time-mean bottom pressure over a window
//!   against rho0 g H.

use crate::case::Case;
use crate::convergence::{gci, in_asymptotic_range, loglog_slope, pairwise_order, GciFailure};
use crate::plots::{color, register_fonts};
use crate::runner::{CaseResult, Outcome};
use crate::spec::{Experiment, Study};
use crate::store::CaseData;
use isph_solver::{InitialVelocity, Scene, Surface};
use plotters::prelude::*;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::f64::consts::PI;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The exact solution an experiment is verified against.
#[derive(Clone, Debug, Deserialize, Serialize, PartialEq)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Exact {
    /// Standing wave: `probe` is a wall-height column of the time series
    /// (e.g. `left_wall_height_m`, at x = 0, where eta = a cos(k x) starts
    /// at its crest).
    StandingWave { probe: String },
    /// Taylor-Green vortex (the scene's `[column.velocity]`).
    TaylorGreen,
    /// Still water: `probe` a bottom pressure column, averaged over
    /// `window_s` = [t0, t1], against rho0 g H (H the column height).
    Hydrostatic { probe: String, window_s: [f64; 2] },
}

/// One measure of one case against its exact value.
#[derive(Clone, Debug, PartialEq)]
pub struct Measured {
    pub value: Option<f64>,
    /// |value / exact - 1| (or |value| for an error measure, exact 0).
    pub error: Option<f64>,
    /// Why there is no value, or what limited it.
    pub note: String,
}

/// A measure's definition and exact value (from the scene).
#[derive(Clone, Debug)]
pub struct MeasureDef {
    pub key: &'static str,
    pub label: &'static str,
    pub unit: &'static str,
    /// None: the measure is itself an error (exact 0).
    pub exact: Option<f64>,
}

// ---------------------------------------------------------------------------
// Exact values

/// Standing wave constants from the scene: (k, d, L, a, omega0, gamma).
pub struct WaveExact {
    pub k: f64,
    pub depth: f64,
    pub length: f64,
    pub amplitude: f64,
    pub omega: f64,
    pub period: f64,
    pub gamma_bulk: f64,
    pub gamma_bottom: f64,
    pub gamma_walls: f64,
}

impl WaveExact {
    pub fn of(scene: &Scene) -> WaveExact {
        let (d, l) = (scene.column.height_m, scene.tank.length_m);
        let (a, wavelength) = match &scene.column.surface {
            Some(Surface::Cosine {
                amplitude_m,
                wavelength_m,
            }) => (*amplitude_m, *wavelength_m),
            _ => (0.0, 2.0 * l),
        };
        let k = 2.0 * PI / wavelength;
        let g = scene.fluid.gravity_m_s2;
        let nu = scene.fluid.kinematic_viscosity_m2_s;
        let omega = (g * k * (k * d).tanh()).sqrt();
        let stokes = (nu * omega / 2.0).sqrt();
        let s2 = (2.0 * k * d).sinh();
        WaveExact {
            k,
            depth: d,
            length: l,
            amplitude: a,
            omega,
            period: 2.0 * PI / omega,
            gamma_bulk: 2.0 * nu * k * k,
            gamma_bottom: stokes * k / s2,
            gamma_walls: stokes * (1.0 - 2.0 * k * d / s2) / l,
        }
    }
    pub fn gamma(&self) -> f64 {
        self.gamma_bulk + self.gamma_bottom + self.gamma_walls
    }
}

/// Taylor-Green constants: (U, L, nu) and the energy decay rate 16 pi^2 nu / L^2.
pub fn taylor_green_of(scene: &Scene) -> Option<(f64, f64, f64)> {
    match &scene.column.velocity {
        Some(InitialVelocity::TaylorGreen {
            speed_m_s,
            wavelength_m,
        }) => Some((
            *speed_m_s,
            *wavelength_m,
            scene.fluid.kinematic_viscosity_m2_s,
        )),
        _ => None,
    }
}

pub fn measure_defs(exact: &Exact, scene: &Scene) -> Vec<MeasureDef> {
    match exact {
        Exact::StandingWave { .. } => {
            let w = WaveExact::of(scene);
            vec![
                MeasureDef {
                    key: "period",
                    label: "period T (zero crossings)",
                    unit: "s",
                    exact: Some(w.period),
                },
                MeasureDef {
                    key: "decay",
                    label: "amplitude decay rate gamma",
                    unit: "1/s",
                    exact: Some(w.gamma()),
                },
            ]
        }
        Exact::TaylorGreen => {
            let (_, l, nu) = taylor_green_of(scene).unwrap_or((1.0, 1.0, 0.0));
            vec![
                MeasureDef {
                    key: "ke_decay",
                    label: "kinetic-energy decay rate",
                    unit: "1/s",
                    exact: Some(16.0 * PI * PI * nu / (l * l)),
                },
                MeasureDef {
                    key: "l2_velocity",
                    label: "relative L2 velocity error at the end time",
                    unit: "-",
                    exact: None,
                },
            ]
        }
        Exact::Hydrostatic { .. } => vec![MeasureDef {
            key: "bottom_pressure",
            label: "time-mean bottom pressure",
            unit: "Pa",
            exact: Some(
                scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * scene.column.height_m,
            ),
        }],
    }
}

// ---------------------------------------------------------------------------
// Measures of a series

/// Times where the signal crosses `level`, linearly interpolated.
pub fn zero_crossings(t: &[f64], v: &[f64], level: f64) -> Vec<f64> {
    let mut out = Vec::new();
    for k in 1..t.len().min(v.len()) {
        let (a, b) = (v[k - 1] - level, v[k] - level);
        if !(a.is_finite() && b.is_finite()) {
            break;
        }
        if (a > 0.0 && b <= 0.0) || (a < 0.0 && b >= 0.0) {
            let s = if a == b { 0.0 } else { a / (a - b) };
            out.push(t[k - 1] + s * (t[k] - t[k - 1]));
        }
    }
    out
}

/// The standing wave's period and decay rate from a wall elevation record
/// h(t): the level is the mean over whole periods (from the first crossing
/// to the last one in the same direction, iterated twice), the period
/// 2 (t_m - t_0) / m over those m half periods, all on the record smoothed
/// over T0 / 10; the decay rate from a least-squares damped-cosine fit of
/// the raw record. Crossings closer than a quarter of `period_guess` are
/// one crossing (particle noise), the first kept.
pub fn wave_measures(
    t: &[f64],
    h: &[f64],
    period_guess: f64,
) -> (Option<f64>, Option<f64>, String) {
    let n = t.len().min(h.len());
    if n < 10 {
        return (None, None, "too few samples".into());
    }
    // Particle noise off first: a centred moving average of width T0 / 10
    // (it scales a sinusoid by sinc(pi / 10) = 0.98 and shifts no crossing).
    let raw = h;
    let hs = smooth(&t[..n], &h[..n], 0.1 * period_guess);
    let h = hs.as_slice();
    let dedup = |c: Vec<f64>| {
        let mut out: Vec<f64> = Vec::new();
        for x in c {
            if out.last().is_none_or(|l| x - l > 0.25 * period_guess) {
                out.push(x);
            }
        }
        out
    };
    let mean_of = |a: f64, b: f64| {
        let (mut s, mut m) = (0.0, 0);
        for k in 0..n {
            if t[k] >= a && t[k] <= b && h[k].is_finite() {
                s += h[k];
                m += 1;
            }
        }
        (m > 0).then(|| s / m as f64)
    };
    let Some(mut level) = mean_of(t[0], t[n - 1]) else {
        return (None, None, "no finite samples".into());
    };
    // Whole periods only: the first crossing and the last one in the same
    // direction (an even number of half periods), so that a level slightly
    // off shifts both alike.
    let whole = |c: &[f64]| (c.len().saturating_sub(1) / 2) * 2;
    let mut c = dedup(zero_crossings(&t[..n], &h[..n], level));
    for _ in 0..2 {
        let m = whole(&c);
        if m < 2 {
            break;
        }
        if let Some(l) = mean_of(c[0], c[m]) {
            level = l;
            c = dedup(zero_crossings(&t[..n], &h[..n], level));
        }
    }
    let m = whole(&c);
    if m < 2 {
        return (None, None, format!("{} zero crossings (3 needed)", c.len()));
    }
    let period = 2.0 * (c[m] - c[0]) / m as f64;
    // The decay rate: a least-squares fit of c + A exp(-gamma t) cos(omega t
    // + phi) to the raw record (extrema of a noisy record are biased up).
    let fit = fit_damped_cosine(&t[..n], &raw[..n], 2.0 * PI / period_guess);
    (
        Some(period),
        fit.map(|f| f.1),
        format!(
            "{} crossings; fit: T {} s",
            c.len(),
            fit.map_or("-".into(), |f| format!("{:.5}", 2.0 * PI / f.0))
        ),
    )
}

/// Centred moving average over the samples within width / 2 of each.
pub fn smooth(t: &[f64], v: &[f64], width: f64) -> Vec<f64> {
    let n = t.len().min(v.len());
    let (mut lo, mut hi, mut sum) = (0usize, 0usize, 0.0);
    let mut out = Vec::with_capacity(n);
    for k in 0..n {
        while hi < n && t[hi] <= t[k] + 0.5 * width {
            sum += v[hi];
            hi += 1;
        }
        while t[lo] < t[k] - 0.5 * width {
            sum -= v[lo];
            lo += 1;
        }
        out.push(sum / (hi - lo) as f64);
    }
    out
}

/// Least-squares fit of c + exp(-gamma t) (a cos(omega t) + b sin(omega t))
/// over omega in 0.5 .. 1.5 omega_guess and gamma in -2 .. 8 1/s (a grid,
/// then four refinements around the best); returns (omega, gamma).
pub fn fit_damped_cosine(t: &[f64], v: &[f64], omega_guess: f64) -> Option<(f64, f64)> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(v)
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .map(|(t, v)| (*t, *v))
        .collect();
    if pts.len() < 10 {
        return None;
    }
    let residual = |omega: f64, gamma: f64| -> f64 {
        // Normal equations of the three basis functions.
        let mut m = [[0.0f64; 3]; 3];
        let mut r = [0.0f64; 3];
        for &(t, v) in &pts {
            let e = (-gamma * t).exp();
            let b = [1.0, e * (omega * t).cos(), e * (omega * t).sin()];
            for i in 0..3 {
                r[i] += b[i] * v;
                for j in 0..3 {
                    m[i][j] += b[i] * b[j];
                }
            }
        }
        let Some(x) = solve3(m, r) else {
            return f64::INFINITY;
        };
        pts.iter()
            .map(|&(t, v)| {
                let e = (-gamma * t).exp();
                let f = x[0] + e * (x[1] * (omega * t).cos() + x[2] * (omega * t).sin());
                (v - f).powi(2)
            })
            .sum()
    };
    let (mut w0, mut w1, mut g0, mut g1) = (0.5 * omega_guess, 1.5 * omega_guess, -2.0, 8.0);
    let mut best = (f64::INFINITY, omega_guess, 0.0);
    for _ in 0..5 {
        let (nw, ng) = (60, 40);
        for a in 0..=nw {
            let w = w0 + (w1 - w0) * a as f64 / nw as f64;
            for b in 0..=ng {
                let g = g0 + (g1 - g0) * b as f64 / ng as f64;
                let r = residual(w, g);
                if r < best.0 {
                    best = (r, w, g);
                }
            }
        }
        let (dw, dg) = (2.0 * (w1 - w0) / nw as f64, 2.0 * (g1 - g0) / ng as f64);
        (w0, w1, g0, g1) = (best.1 - dw, best.1 + dw, best.2 - dg, best.2 + dg);
    }
    best.0.is_finite().then_some((best.1, best.2))
}

fn solve3(mut m: [[f64; 3]; 3], mut r: [f64; 3]) -> Option<[f64; 3]> {
    for c in 0..3 {
        let p = (c..3).max_by(|&a, &b| m[a][c].abs().total_cmp(&m[b][c].abs()))?;
        if m[p][c].abs() < 1e-300 {
            return None;
        }
        m.swap(c, p);
        r.swap(c, p);
        for k in c + 1..3 {
            let f = m[k][c] / m[c][c];
            let pivot = m[c];
            for (a, b) in m[k].iter_mut().zip(pivot).skip(c) {
                *a -= f * b;
            }
            r[k] -= f * r[c];
        }
    }
    let mut x = [0.0; 3];
    for c in (0..3).rev() {
        let s: f64 = (c + 1..3).map(|j| m[c][j] * x[j]).sum();
        x[c] = (r[c] - s) / m[c][c];
    }
    Some(x)
}

/// Decay rate of the kinetic energy: minus the least-squares slope of ln E
/// over the samples in [0, t_end].
pub fn energy_decay_rate(t: &[f64], e: &[f64], t_end: f64) -> Option<f64> {
    let pts: Vec<(f64, f64)> = t
        .iter()
        .zip(e)
        .filter(|(t, e)| **t <= t_end + 1e-12 && **e > 0.0 && e.is_finite())
        .map(|(t, e)| (*t, e.ln()))
        .collect();
    if pts.len() < 3 {
        return None;
    }
    let m = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / m;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / m;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    (sxx > 0.0).then(|| -sxy / sxx)
}

/// Relative L2 velocity error of a snapshot CSV against the Taylor-Green
/// solution at the snapshot's time: sqrt(sum |u - u_ex|^2 / sum |u_ex|^2)
/// over the fluid particles (equal volumes). Returns (time, error).
pub fn taylor_green_l2(path: &Path, scene: &Scene) -> std::io::Result<(f64, f64)> {
    let bad = |m: String| std::io::Error::new(std::io::ErrorKind::InvalidData, m);
    let field = scene
        .column
        .velocity
        .clone()
        .ok_or_else(|| bad("the scene has no [column.velocity]".into()))?;
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| bad(format!("{}: no column {n}", path.display())))
    };
    let (ck, cx, cy, cu, cv) = (col("kind")?, col("x")?, col("y")?, col("vx")?, col("vy")?);
    let t = path
        .file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.rsplit("_t").next())
        .and_then(|s| s.parse::<f64>().ok())
        .ok_or_else(|| bad(format!("{}: no time in the name", path.display())))?;
    let (nu, rho) = (
        scene.fluid.kinematic_viscosity_m2_s,
        scene.fluid.density_kg_m3,
    );
    let (mut num, mut den) = (0.0, 0.0);
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        if c.len() != header.len() || c[ck] != "fluid" {
            continue;
        }
        let v = |k: usize| c[k].parse::<f64>().unwrap_or(f64::NAN);
        let (ue, ve, _) = field.exact(v(cx), v(cy), t, nu, rho);
        num += (v(cu) - ue).powi(2) + (v(cv) - ve).powi(2);
        den += ue * ue + ve * ve;
    }
    Ok((t, (num / den).sqrt()))
}

/// Every measure of one case.
pub fn measure_case(exact: &Exact, case: &Case, data: &CaseData) -> Vec<Measured> {
    let defs = measure_defs(exact, &case.scene);
    let err = |v: Option<f64>, d: &MeasureDef| -> Option<f64> {
        v.map(|v| match d.exact {
            Some(e) => (v / e - 1.0).abs(),
            None => v.abs(),
        })
    };
    let fault = data.record.fault.as_ref().map(|_| data.summary.t_reached_s);
    let fault_note = fault
        .map(|t| format!("fault at t = {t:.3} s"))
        .unwrap_or_default();
    match exact {
        Exact::StandingWave { probe } => {
            let Some(h) = data.probe(probe) else {
                return defs
                    .iter()
                    .map(|_| Measured {
                        value: None,
                        error: None,
                        note: format!("no probe {probe}"),
                    })
                    .collect();
            };
            let w = WaveExact::of(&case.scene);
            let (period, decay, note) = wave_measures(&data.t, h, w.period);
            let note = [note, fault_note].join(" ").trim().to_string();
            vec![
                Measured {
                    value: period,
                    error: err(period, &defs[0]),
                    note: note.clone(),
                },
                Measured {
                    value: decay,
                    error: err(decay, &defs[1]),
                    note,
                },
            ]
        }
        Exact::TaylorGreen => {
            let e = data.probe("kinetic_energy_j_per_m");
            // A faulted run: fitted up to 0.05 s before the fault.
            let t_end = fault.map_or(case.end_time_s, |t| (t - 0.05).max(0.0));
            let rate = e.and_then(|e| energy_decay_rate(&data.t, e, t_end));
            let l2 = if fault.is_some() {
                Err(fault_note.clone())
            } else {
                match data.snapshots.last() {
                    Some(p) => match taylor_green_l2(p, &case.scene) {
                        Ok((t, v)) if (t - case.end_time_s).abs() < 1e-3 => Ok(v),
                        Ok((t, _)) => Err(format!("last snapshot at t = {t} s")),
                        Err(e) => Err(e.to_string()),
                    },
                    None => Err("no snapshot".into()),
                }
            };
            vec![
                Measured {
                    value: rate,
                    error: err(rate, &defs[0]),
                    note: if fault.is_some() {
                        format!("{fault_note}; fitted over 0 .. {t_end:.2} s")
                    } else {
                        format!("fitted over 0 .. {t_end:.2} s")
                    },
                },
                match l2 {
                    Ok(v) => Measured {
                        value: Some(v),
                        error: Some(v),
                        note: String::new(),
                    },
                    Err(n) => Measured {
                        value: None,
                        error: None,
                        note: n,
                    },
                },
            ]
        }
        Exact::Hydrostatic { probe, window_s } => {
            let v = data.probe(probe).and_then(|p| {
                let s: Vec<f64> = data
                    .t
                    .iter()
                    .zip(p)
                    .filter(|(t, v)| **t >= window_s[0] && **t <= window_s[1] && v.is_finite())
                    .map(|(_, v)| *v)
                    .collect();
                (!s.is_empty()).then(|| s.iter().sum::<f64>() / s.len() as f64)
            });
            vec![Measured {
                value: v,
                error: err(v, &defs[0]),
                note: fault_note,
            }]
        }
    }
}

// ---------------------------------------------------------------------------
// Convergence of one series (a variant x kernel of one measure)

/// One spacing's point of a series.
#[derive(Clone, Debug)]
pub struct Point {
    pub dr: f64,
    /// Spacings per reference length (d/dr, L/dr, H/dr).
    pub resolution: f64,
    pub m: Measured,
    pub wall_s: Option<f64>,
    pub case_id: String,
}

/// Observed orders of a series.
#[derive(Clone, Debug)]
pub struct Orders {
    /// Least-squares slope of ln error on ln dr over every spacing, and R^2.
    pub slope: Option<(f64, f64)>,
    /// Least-squares slope over the three finest errors.
    pub slope_fine3: Option<f64>,
    /// Pairwise orders of the error, coarse pair first.
    pub pairwise: Vec<Option<f64>>,
    /// GCI of the three finest solutions (the measure's values).
    pub gci: Result<crate::convergence::Gci, GciFailure>,
    pub asymptotic: bool,
}

pub fn orders(points: &[Point], tol: f64, band: [f64; 2]) -> Orders {
    let mut p: Vec<&Point> = points.iter().collect();
    p.sort_by(|a, b| b.dr.total_cmp(&a.dr)); // coarse first
    let dr: Vec<f64> = p.iter().map(|q| q.dr).collect();
    let e: Vec<f64> = p.iter().map(|q| q.m.error.unwrap_or(f64::NAN)).collect();
    let slope = loglog_slope(&dr, &e).map(|(s, _, r2)| (s, r2));
    let k = dr.len().saturating_sub(3);
    let slope_fine3 = if dr.len() >= 3 {
        loglog_slope(&dr[k..], &e[k..]).map(|s| s.0)
    } else {
        None
    };
    let pairwise = (1..dr.len())
        .map(|i| pairwise_order(dr[i - 1], e[i - 1], dr[i], e[i]))
        .collect();
    let gci = if dr.len() >= 3 {
        let n = dr.len();
        let vals: Vec<f64> = p.iter().map(|q| q.m.value.unwrap_or(f64::NAN)).collect();
        gci(
            [dr[n - 1], dr[n - 2], dr[n - 3]],
            [vals[n - 1], vals[n - 2], vals[n - 3]],
        )
    } else {
        Err(GciFailure::Degenerate)
    };
    let asymptotic = match &gci {
        Ok(g) => {
            in_asymptotic_range(g.asymptotic_ratio, tol) && g.order >= band[0] && g.order <= band[1]
        }
        Err(_) => false,
    };
    Orders {
        slope,
        slope_fine3,
        pairwise,
        gci,
        asymptotic,
    }
}

/// A plain sentence on a series' order.
pub fn verdict(points: &[Point], o: &Orders) -> String {
    let mut p: Vec<&Point> = points.iter().collect();
    p.sort_by(|a, b| b.dr.total_cmp(&a.dr));
    let missing = p.iter().filter(|q| q.m.error.is_none()).count();
    if missing == p.len() {
        return "no value at any spacing".into();
    }
    let Some((slope, _)) = o.slope else {
        return "too few values for an order".into();
    };
    let last = o.pairwise.last().copied().flatten();
    let best_earlier = o.pairwise[..o.pairwise.len().saturating_sub(1)]
        .iter()
        .flatten()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let mut s = if slope > 0.3 {
        format!("converges, order {slope:.2} overall")
    } else if slope < -0.3 {
        format!("diverges (error grows as dr^{slope:.2})")
    } else {
        format!("does not converge (slope {slope:.2})")
    };
    if let Some(l) = last {
        if l < 0.3 && best_earlier > 0.7 {
            let fine = p[p.len() - 2].resolution;
            let _ = write!(
                s,
                "; convergence stops below {fine:.0} spacings (finest pair's order {l:.2})"
            );
        } else {
            let _ = write!(s, "; finest pair's order {l:.2}");
        }
    }
    if o.asymptotic {
        s.push_str("; in the asymptotic range (GCI check)");
    }
    if missing > 0 {
        let _ = write!(s, "; {missing} spacing(s) without a value");
    }
    s
}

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
    exp: &Experiment,
    exact: &Exact,
    mi: usize,
) -> BTreeMap<SeriesKey, Vec<Point>> {
    let mut out: BTreeMap<SeriesKey, Vec<Point>> = BTreeMap::new();
    for c in inp.cases.iter().filter(|c| c.experiment == ei) {
        let (len, _) = reference_length(exact, &c.scene);
        let m = match inp.data.get(&c.id) {
            Some(d) => measure_case(exact, c, d).swap_remove(mi),
            None => Measured {
                value: None,
                error: None,
                note: inp
                    .failures
                    .get(&c.id)
                    .cloned()
                    .unwrap_or_else(|| "not run".into()),
            },
        };
        let wall = inp.data.get(&c.id).map(|d| d.record.wall_s);
        let _ = exp;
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

/// Log-log figure of error against dr, one line per series, with reference
/// slopes 1 and 2 through the finest point of the first series.
fn figure(
    path: &Path,
    title: &str,
    series: &BTreeMap<SeriesKey, Vec<Point>>,
) -> Result<(), String> {
    register_fonts();
    let pts: Vec<(f64, f64)> = series
        .values()
        .flatten()
        .filter_map(|p| p.m.error.map(|e| (p.dr, e)))
        .filter(|(d, e)| *d > 0.0 && *e > 0.0 && e.is_finite())
        .collect();
    let root = BitMapBackend::new(path, (900, 620)).into_drawing_area();
    let e = |err: DrawingAreaErrorKind<_>| format!("{}: {err}", path.display());
    root.fill(&WHITE).map_err(e)?;
    let (mut x0, mut x1, mut y0, mut y1) = (f64::INFINITY, 0.0f64, f64::INFINITY, 0.0f64);
    for (x, y) in &pts {
        x0 = x0.min(*x);
        x1 = x1.max(*x);
        y0 = y0.min(*y);
        y1 = y1.max(*y);
    }
    if pts.is_empty() {
        (x0, x1, y0, y1) = (1e-3, 1e-2, 1e-3, 1e-1);
    }
    // Reference slopes anchored at the geometric middle of the errors at the
    // finest spacing.
    let fine: Vec<f64> = pts
        .iter()
        .filter(|(d, _)| (*d - x0).abs() < 1e-12 * x0.max(1e-300))
        .map(|p| p.1.ln())
        .collect();
    let anchor = if fine.is_empty() {
        (y0 * y1).sqrt()
    } else {
        (fine.iter().sum::<f64>() / fine.len() as f64).exp()
    };
    let refs: Vec<(f64, Vec<(f64, f64)>)> = [1.0, 2.0]
        .iter()
        .map(|&p| {
            let line = vec![(x0, anchor), (x1, anchor * (x1 / x0).powf(p))];
            (p, line)
        })
        .collect();
    for (_, l) in &refs {
        for (_, y) in l {
            y0 = y0.min(*y);
            y1 = y1.max(*y);
        }
    }
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 19))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(70)
        .build_cartesian_2d(
            (x0 / 1.3..x1 * 1.3).log_scale(),
            (y0 / 2.0..y1 * 2.0).log_scale(),
        )
        .map_err(e)?;
    chart
        .configure_mesh()
        .x_desc("dr (m)")
        .y_desc("error against the exact value")
        .x_labels(12)
        .y_labels(12)
        .y_label_formatter(&|v| format!("{v:.0e}"))
        .x_label_formatter(&|v| format!("{v:.1e}"))
        .label_style(("sans-serif", 13))
        .axis_desc_style(("sans-serif", 15))
        .draw()
        .map_err(e)?;
    for (p, line) in &refs {
        let style = ShapeStyle::from(&BLACK.mix(0.45)).stroke_width(1);
        chart
            .draw_series(DashedLineSeries::new(line.clone(), 6, 4, style))
            .map_err(e)?
            .label(format!("slope {p:.0}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 18, y)], BLACK.mix(0.45).stroke_width(1))
            });
    }
    for (k, ((variant, kernel), s)) in series.iter().enumerate() {
        let c = color(k);
        let line: Vec<(f64, f64)> = s
            .iter()
            .filter_map(|p| p.m.error.map(|e| (p.dr, e)))
            .filter(|(_, e)| *e > 0.0 && e.is_finite())
            .collect();
        chart
            .draw_series(LineSeries::new(line.clone(), c.stroke_width(2)))
            .map_err(e)?
            .label(format!("{} {kernel}", short_variant(variant)))
            .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2)));
        chart
            .draw_series(line.iter().map(|&p| Circle::new(p, 4, c.filled())))
            .map_err(e)?;
    }
    chart
        .configure_series_labels()
        .position(SeriesLabelPosition::LowerRight)
        .label_font(("sans-serif", 13))
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .draw()
        .map_err(e)?;
    root.present().map_err(e)?;
    Ok(())
}

/// Write reports/<study>/README.md, results.csv and the figures.
pub fn write_report(inp: &VerificationInput, out_dir: &Path) -> Result<PathBuf, String> {
    let study = inp.study;
    let tol = study.convergence.asymptotic_tolerance;
    let band = study.convergence.order_band;
    let fig_dir = out_dir.join("figures");
    std::fs::create_dir_all(&fig_dir).map_err(|e| format!("{}: {e}", fig_dir.display()))?;
    let mut md = String::new();
    let mut csv = String::from(
        "experiment,measure,variant,kernel,spacing_m,resolution,value,exact,error,wall_s,note,case_id\n",
    );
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
    let _ = writeln!(md, "| machine | |\n|---|---|");
    for (k, v) in crate::report::machine_facts(&study.root) {
        let _ = writeln!(md, "| {k} | {v} |");
    }
    md.push('\n');
    let mut summary = String::from(
        "| case | measure | variant | kernel | LS slope (all) | LS slope (3 finest) | GCI order p | GCI_fine | asymptotic | verdict |\n|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let mut body = String::new();
    for (ei, exp) in study.experiments.iter().enumerate() {
        let Some(exact) = &exp.exact else { continue };
        let scene = &exp.scene;
        let (len, res_name) = reference_length(exact, scene);
        let _ = writeln!(body, "## {}\n", exp.title);
        let _ = writeln!(body, "{}\n", exact_text(exact, scene));
        let defs = measure_defs(exact, scene);
        for (mi, d) in defs.iter().enumerate() {
            let series = series_of(inp, ei, exp, exact, mi);
            let _ = writeln!(body, "### {}: {}\n", exp.key, d.label);
            match d.exact {
                Some(x) => {
                    let _ = writeln!(body, "Exact: {} {}.\n", fmt(Some(x), 5), d.unit);
                }
                None => {
                    let _ = writeln!(body, "Exact: 0 (the measure is an error).\n");
                }
            }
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
        let _ = writeln!(body, "{}\n", case_paragraph(inp, ei, exp, exact, len));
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
fn case_paragraph(
    inp: &VerificationInput,
    ei: usize,
    exp: &Experiment,
    exact: &Exact,
    _len: f64,
) -> String {
    let defs = measure_defs(exact, &exp.scene);
    let (tol, band) = (
        inp.study.convergence.asymptotic_tolerance,
        inp.study.convergence.order_band,
    );
    let mut s = format!("**{}, in short.** ", exp.key);
    for (mi, d) in defs.iter().enumerate() {
        let series = series_of(inp, ei, exp, exact, mi);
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_damped_cosine_gives_its_period_and_decay() {
        let (period, gamma) = (0.5, 0.2);
        let t: Vec<f64> = (0..2000).map(|k| k as f64 * 0.001).collect();
        let h: Vec<f64> = t
            .iter()
            .map(|t| 0.1 + 0.005 * (-gamma * t).exp() * (2.0 * PI * t / period).cos())
            .collect();
        let (p, g, _) = wave_measures(&t, &h, period);
        assert!((p.unwrap() / period - 1.0).abs() < 2e-3, "{p:?}");
        assert!((g.unwrap() / gamma - 1.0).abs() < 0.05, "{g:?}");
    }

    #[test]
    fn energy_decay_rate_of_an_exponential() {
        let t: Vec<f64> = (0..101).map(|k| k as f64 * 0.01).collect();
        let e: Vec<f64> = t.iter().map(|t| 250.0 * (-1.579 * t).exp()).collect();
        assert!((energy_decay_rate(&t, &e, 1.0).unwrap() - 1.579).abs() < 1e-9);
    }

    #[test]
    fn standing_wave_exact_values() {
        let text = std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../studies/scenes/standing_wave.toml"
        ))
        .unwrap();
        let scene: Scene = toml::from_str(&text).unwrap();
        let w = WaveExact::of(&scene);
        // k = pi / 0.2, k d = pi / 2: T0 = 2 pi / sqrt(9.81 k tanh(pi / 2)).
        assert!((w.k - PI / 0.2).abs() < 1e-12);
        assert!((w.period - 0.52852).abs() < 1e-4, "{}", w.period);
        assert!((w.gamma_bulk - 2e-5 * (PI / 0.2).powi(2)).abs() < 1e-12);
    }
}
