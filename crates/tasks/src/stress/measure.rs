//! Measures of a run shared by the sections: means, slopes, noise, the
//! energy budget, front deviation, free-surface tops.

use super::*;

// ---------------------------------------------------------------------------
// Measures.

/// Mean of the values; NaN for none.
pub(crate) fn mean(v: &[f64]) -> f64 {
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

/// Mean of the y of the points with x in [a, b].
pub(crate) fn mean_in(pts: &[(f64, f64)], a: f64, b: f64) -> f64 {
    let v: Vec<f64> = pts
        .iter()
        .filter(|(t, _)| *t >= a && *t <= b)
        .map(|p| p.1)
        .collect();
    mean(&v)
}

pub(crate) fn std_of(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Least-squares slope of y over x.
pub(crate) fn slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// RMS of a series about its centred moving average over `half` samples
/// either side: the high-frequency part, i.e. the noise.
pub fn noise_rms(v: &[f64], half: usize) -> f64 {
    if v.len() < 2 * half + 1 {
        return f64::NAN;
    }
    let mut sum2 = 0.0;
    let mut n = 0;
    for i in half..v.len() - half {
        let avg = v[i - half..=i + half].iter().sum::<f64>() / (2 * half + 1) as f64;
        sum2 += (v[i] - avg).powi(2);
        n += 1;
    }
    (sum2 / n as f64).sqrt()
}

/// Total mechanical energy over time: (t, kinetic, potential, removed).
pub(super) fn energy(d: &Done) -> Vec<(f64, f64, f64, f64)> {
    let ke = d.series("kinetic_energy_j_per_m");
    let pe = d.series("potential_energy_j_per_m");
    let mut out = Vec::new();
    let mut k = 0;
    for ((t, kv), (_, pv)) in ke.iter().zip(&pe) {
        while k + 1 < d.stats.len() && d.stats[k + 1].t_s <= t + 1e-9 {
            k += 1;
        }
        let removed = d
            .stats
            .get(k)
            .filter(|s| s.t_s <= t + 1e-9)
            .map_or(0.0, |s| s.removed_energy);
        out.push((*t, *kv, *pv, removed));
    }
    out
}

/// Largest growth of total energy (KE + PE + removed) over the initial (fraction).
pub(super) fn max_growth(e: &[(f64, f64, f64, f64)]) -> f64 {
    let Some(first) = e.first() else {
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    // After the initial sample (where the growth is 0 by definition).
    e.iter()
        .skip(1)
        .map(|(_, k, p, r)| (k + p + r - e0) / e0)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Largest rise of the total energy over any interval, E(t) - min_{s<t} E(s),
/// over E0 (fraction): a local gain that the growth over E0 can hide.
pub(super) fn max_rise(e: &[(f64, f64, f64, f64)]) -> f64 {
    let Some(first) = e.first() else {
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    let mut low = f64::INFINITY;
    let mut rise: f64 = 0.0;
    for (_, k, p, r) in e {
        let total = k + p + r;
        low = low.min(total);
        rise = rise.max(total - low);
    }
    rise / e0
}

/// Largest |front - reference front| over samples at the same times, while
/// the reference front is short of the right wall.
pub(super) fn front_deviation(
    a: &[(f64, f64)],
    reference: &[(f64, f64)],
    wall_x: f64,
    dr: f64,
) -> f64 {
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for ((ta, fa), (tb, fb)) in a.iter().zip(reference) {
        if (ta - tb).abs() > 1e-9 || *fb >= wall_x - 2.0 * dr {
            continue;
        }
        worst = worst.max((fa - fb).abs());
        n += 1;
    }
    if a.len() < reference.len() {
        // A run that stopped early has not followed the reference.
        return f64::INFINITY;
    }
    if n == 0 {
        f64::NAN
    } else {
        worst
    }
}

/// Top of the water in columns of width 2 dr across the tank (away from the
/// walls): (x centre, highest fluid y).
pub(super) fn surface_tops(s: &Snapshot, length: f64, dr: f64) -> Vec<(f64, f64)> {
    let w = 2.0 * dr;
    let nb = (length / w).floor() as usize;
    let mut top = vec![f64::NEG_INFINITY; nb];
    for i in 0..s.x.len() {
        if s.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let b = (s.x[i] / w).floor();
        if b >= 0.0 && (b as usize) < nb {
            let b = b as usize;
            top[b] = top[b].max(s.y[i]);
        }
    }
    (0..nb)
        .map(|b| ((b as f64 + 0.5) * w, top[b]))
        .filter(|(x, y)| y.is_finite() && *x > 4.0 * dr && *x < length - 4.0 * dr)
        .collect()
}

pub(super) fn all_finite(out: &RunOutput) -> bool {
    out.samples
        .iter()
        .all(|s| s.t_s.is_finite() && s.values.iter().all(|v| v.is_finite()))
}
