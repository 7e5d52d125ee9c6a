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

mod report;
mod signal;

pub use report::{write_report, VerificationInput};
pub use signal::*;

use crate::case::Case;
use crate::convergence::{gci, in_asymptotic_range, loglog_slope, pairwise_order, GciFailure};
use crate::store::CaseData;
use isph_solver::{InitialVelocity, Scene, Surface};
use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt::Write as _;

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

impl Measured {
    /// No value, for the reason `note`.
    pub fn missing(note: String) -> Measured {
        Measured {
            value: None,
            error: None,
            note,
        }
    }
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
                let missing = |_| Measured::missing(format!("no probe {probe}"));
                return defs.iter().map(missing).collect();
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
                    Err(n) => Measured::missing(n),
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
