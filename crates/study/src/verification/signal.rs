//! Measures of one series: zero crossings, a damped-cosine fit, smoothing,
//! the energy decay rate and the Taylor-Green L2 velocity error of a
//! snapshot.

use isph_solver::Scene;
use std::f64::consts::PI;
use std::path::Path;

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
            fit.map_or(isph_harness::format::NO_VALUE.into(), |f| format!(
                "{:.5}",
                2.0 * PI / f.0
            ))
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
