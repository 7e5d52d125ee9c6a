//! Error measures of docs/method.md eq. 20-21, on a model series linearly
//! interpolated onto the reference times: the study's MRE/NRMSE table, the
//! bench's front error and the stabilisation report's share this code.

/// Linear interpolation of (t, v) at `x`; None outside [t_first, t_last].
/// `t` must increase (non-strictly; repeated times take the later value).
pub fn interp(t: &[f64], v: &[f64], x: f64) -> Option<f64> {
    if t.is_empty() || !x.is_finite() || x < t[0] || x > t[t.len() - 1] {
        return None;
    }
    let k = t.partition_point(|&ti| ti <= x);
    if k == 0 {
        return Some(v[0]);
    }
    if k >= t.len() {
        return Some(v[t.len() - 1]);
    }
    let (t0, t1, v0, v1) = (t[k - 1], t[k], v[k - 1], v[k]);
    if t1 == t0 {
        return Some(v1);
    }
    let w = (x - t0) / (t1 - t0);
    Some(v0 + w * (v1 - v0))
}

/// The error of a model series against reference points.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ErrorMetrics {
    /// Mean relative error, percent (eq. 20); NaN if no point is used.
    pub mre_pct: f64,
    /// RMSE over (exp_max - exp_min), percent (eq. 21); NaN if fewer than two
    /// points or if the reference range is zero.
    pub nrmse_pct: f64,
    pub rmse: f64,
    /// Reference points used (inside the window and the model's time span).
    pub n_points: usize,
}

/// Pairs (exp, num) of the reference points at which the model is defined.
pub fn paired(model_t: &[f64], model_v: &[f64], ref_t: &[f64], ref_v: &[f64]) -> Vec<(f64, f64)> {
    ref_t
        .iter()
        .zip(ref_v)
        .filter_map(|(&t, &e)| interp(model_t, model_v, t).map(|n| (e, n)))
        .filter(|(e, n)| e.is_finite() && n.is_finite())
        .collect()
}

/// MRE% and NRMSE% of docs/method.md over pairs (exp_i, num_i). Points with
/// exp_i = 0 are left out of the MRE (its relative error is undefined) but
/// kept in the RMSE.
pub fn error_metrics(pairs: &[(f64, f64)]) -> ErrorMetrics {
    let n = pairs.len();
    if n == 0 {
        return ErrorMetrics {
            mre_pct: f64::NAN,
            nrmse_pct: f64::NAN,
            rmse: f64::NAN,
            n_points: 0,
        };
    }
    let rel: Vec<f64> = pairs
        .iter()
        .filter(|(e, _)| *e != 0.0)
        .map(|(e, m)| (e - m).abs() / e.abs())
        .collect();
    let mre_pct = if rel.is_empty() {
        f64::NAN
    } else {
        rel.iter().sum::<f64>() / rel.len() as f64 * 100.0
    };
    let rmse = (pairs.iter().map(|(e, m)| (e - m) * (e - m)).sum::<f64>() / n as f64).sqrt();
    let (lo, hi) = pairs
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), (e, _)| {
            (lo.min(*e), hi.max(*e))
        });
    let nrmse_pct = if n >= 2 && hi > lo {
        rmse / (hi - lo) * 100.0
    } else {
        f64::NAN
    };
    ErrorMetrics {
        mre_pct,
        nrmse_pct,
        rmse,
        n_points: n,
    }
}

/// Mean relative error in percent (eq. 20) of a model series against
/// reference points, and the points it used: the model interpolated
/// linearly onto the reference times; reference points outside the model's
/// time span, not finite, or equal to 0 left out. (NaN, 0) if none is left.
pub fn mre_pct(model_t: &[f64], model_v: &[f64], ref_t: &[f64], ref_v: &[f64]) -> (f64, usize) {
    let rel: Vec<f64> = paired(model_t, model_v, ref_t, ref_v)
        .iter()
        .filter(|(e, _)| *e != 0.0)
        .map(|(e, m)| (e - m).abs() / e.abs())
        .filter(|r| r.is_finite())
        .collect();
    if rel.is_empty() {
        return (f64::NAN, 0);
    }
    (
        rel.iter().sum::<f64>() / rel.len() as f64 * 100.0,
        rel.len(),
    )
}

/// [`mre_pct`] of series given as (t, v) points.
pub fn mre_pct_of_points(model: &[(f64, f64)], reference: &[(f64, f64)]) -> (f64, usize) {
    let (mt, mv): (Vec<f64>, Vec<f64>) = model.iter().copied().unzip();
    let (rt, rv): (Vec<f64>, Vec<f64>) = reference.iter().copied().unzip();
    mre_pct(&mt, &mv, &rt, &rv)
}

/// Least-squares slope (and intercept, and R^2) of ln E against ln dr (any
/// ln y against ln x) over points with x > 0 and finite E > 0. None with fewer than two usable points.
pub fn loglog_slope(dr: &[f64], e: &[f64]) -> Option<(f64, f64, f64)> {
    let pts: Vec<(f64, f64)> = dr
        .iter()
        .zip(e)
        .filter(|(d, e)| **d > 0.0 && **e > 0.0 && e.is_finite())
        .map(|(d, e)| (d.ln(), e.ln()))
        .collect();
    if pts.len() < 2 {
        return None;
    }
    let n = pts.len() as f64;
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let syy: f64 = pts.iter().map(|p| (p.1 - my).powi(2)).sum();
    if sxx == 0.0 {
        return None;
    }
    let slope = sxy / sxx;
    let r2 = if syy > 0.0 {
        sxy * sxy / (sxx * syy)
    } else {
        1.0
    };
    Some((slope, my - slope * mx, r2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn mre_of_a_hand_computed_series() {
        // model v = t on [0, 2]; reference (0.5, 1.0) -> 50 %, (1, 1) -> 0,
        // (1.5, 0) left out (zero), (3, 1) outside the model
        let (m, n) = mre_pct(
            &[0.0, 2.0],
            &[0.0, 2.0],
            &[0.5, 1.0, 1.5, 3.0],
            &[1.0, 1.0, 0.0, 1.0],
        );
        assert_eq!(n, 2);
        assert!((m - 25.0).abs() < 1e-12, "{m}");
        let (m, n) = mre_pct_of_points(&[(0.0, 0.0), (2.0, 2.0)], &[(0.5, 1.0), (1.0, 1.0)]);
        assert_eq!(n, 2);
        assert!((m - 25.0).abs() < 1e-12, "{m}");
        assert!(mre_pct(&[], &[], &[1.0], &[1.0]).0.is_nan());
    }

    #[test]
    fn interpolation_is_linear_and_bounded() {
        let t = [0.0, 1.0, 3.0];
        let v = [0.0, 10.0, 30.0 - 10.0];
        assert_eq!(interp(&t, &v, 0.5), Some(5.0));
        assert_eq!(interp(&t, &v, 2.0), Some(15.0));
        assert_eq!(interp(&t, &v, 3.0), Some(20.0));
        assert_eq!(interp(&t, &v, 0.0), Some(0.0));
        assert_eq!(interp(&t, &v, -0.1), None);
        assert_eq!(interp(&t, &v, 3.1), None);
        assert_eq!(interp(&[], &[], 0.0), None);
    }

    #[test]
    fn hand_computed_mre_and_nrmse() {
        // exp = 1, 2, 4; num = 1.1, 1.8, 5.0
        // relative errors 0.1, 0.1, 0.25 -> MRE = 0.45 / 3 = 15 %
        // squared errors 0.01, 0.04, 1.0 -> RMSE = sqrt(1.05 / 3) = 0.591608
        // range 4 - 1 = 3 -> NRMSE = 19.7203 %
        let m = error_metrics(&[(1.0, 1.1), (2.0, 1.8), (4.0, 5.0)]);
        assert!((m.mre_pct - 15.0).abs() < 1e-9, "{m:?}");
        assert!((m.rmse - (1.05f64 / 3.0).sqrt()).abs() < 1e-12);
        assert!((m.nrmse_pct - 19.720265943665385).abs() < 1e-9, "{m:?}");
        assert_eq!(m.n_points, 3);
    }

    #[test]
    fn metrics_through_interpolation() {
        // model v = 2 t on a fine grid; reference 1 at t = 1 (model 2) and
        // 4 at t = 2 (model 4); t = 5 is outside the model's span.
        let mt: Vec<f64> = (0..=30).map(|k| k as f64 * 0.1).collect();
        let mv: Vec<f64> = mt.iter().map(|t| 2.0 * t).collect();
        let pairs = paired(&mt, &mv, &[1.0, 2.0, 5.0], &[1.0, 4.0, 9.0]);
        assert_eq!(pairs.len(), 2);
        let m = error_metrics(&pairs);
        // relative errors 1.0 and 0.0 -> 50 %; RMSE sqrt(1/2); range 3
        assert!((m.mre_pct - 50.0).abs() < 1e-9);
        assert!((m.nrmse_pct - (0.5f64).sqrt() / 3.0 * 100.0).abs() < 1e-9);
        assert_eq!(m.n_points, 2);
    }

    #[test]
    fn degenerate_inputs() {
        let m = error_metrics(&[]);
        assert!(m.mre_pct.is_nan() && m.nrmse_pct.is_nan());
        assert_eq!(m.n_points, 0);
        let m = error_metrics(&[(2.0, 1.0)]);
        assert!((m.mre_pct - 50.0).abs() < 1e-12);
        assert!(m.nrmse_pct.is_nan(), "one point has no range");
        let m = error_metrics(&[(0.0, 1.0), (2.0, 2.0)]);
        assert!(m.mre_pct.abs() < 1e-12, "exp = 0 is left out of the MRE");
        assert!((m.rmse - (0.5f64).sqrt()).abs() < 1e-12);
    }
}
