//! Measures of an impulsive wall-pressure signal that crosses zero, where a
//! mean relative error is undefined (it divides by the signal): impact
//! arrival, first peak (raw and after a moving average), the mean over a
//! post-impact window, NRMSE of the filtered signals and the noise left by
//! the filter. Every function works on (t, v) in one set of units (the
//! reference's: t sqrt(g/H) and p / (rho g H) for a dimensionless one).

use crate::metrics::{error_metrics, interp};

/// The declared settings, in the reference's units (time unit of its time
/// column; the arrival threshold already in its value unit).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureSettings {
    /// Impact arrival: the first time the signal exceeds this value.
    pub arrival_threshold: f64,
    /// The first peak is the largest value in [arrival, arrival + peak_window].
    pub peak_window: f64,
    /// Width of the centred moving average.
    pub filter_width: f64,
    /// Window of the post-impact mean.
    pub plateau: [f64; 2],
}

/// The measures of one signal. NaN where a measure does not exist (no
/// arrival: no peak, no noise).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PressureMeasures {
    pub arrival_t: f64,
    pub peak_raw: f64,
    pub peak_raw_t: f64,
    pub peak_filtered: f64,
    pub peak_filtered_t: f64,
    pub plateau_mean: f64,
    /// RMS of raw minus filtered over the samples after the peak window.
    pub noise_rms: f64,
}

/// First time `v` exceeds `threshold`, linearly interpolated between the
/// last sample at or below it and the first above (at a repeated time, that
/// time). None if it never does; `t[0]` if the first sample already does.
pub fn arrival(t: &[f64], v: &[f64], threshold: f64) -> Option<f64> {
    let k = v.iter().position(|x| *x > threshold)?;
    if k == 0 {
        return Some(t[0]);
    }
    let (t0, t1, v0, v1) = (t[k - 1], t[k], v[k - 1], v[k]);
    if t1 == t0 {
        return Some(t1);
    }
    Some(t0 + (threshold - v0) / (v1 - v0) * (t1 - t0))
}

/// Integral of the piecewise-linear interpolant of (t, v) over [a, b]
/// clipped to [t_first, t_last], and the clipped length. Repeated times
/// (a vertical segment of a digitised curve) have zero width.
fn integral(t: &[f64], v: &[f64], a: f64, b: f64) -> (f64, f64) {
    let n = t.len();
    if n == 0 {
        return (0.0, 0.0);
    }
    let (a, b) = (a.max(t[0]), b.min(t[n - 1]));
    if b <= a {
        return (0.0, 0.0);
    }
    let mut s = 0.0;
    // First segment whose end is after a.
    let mut k = t.partition_point(|x| *x <= a).max(1);
    while k < n && t[k - 1] < b {
        let (t0, t1) = (t[k - 1], t[k]);
        if t1 > t0 {
            let (lo, hi) = (t0.max(a), t1.min(b));
            if hi > lo {
                let at = |x: f64| v[k - 1] + (v[k] - v[k - 1]) * (x - t0) / (t1 - t0);
                s += 0.5 * (at(lo) + at(hi)) * (hi - lo);
            }
        }
        k += 1;
    }
    (s, b - a)
}

/// Mean of the piecewise-linear interpolant over [a, b] (clipped to the
/// data); NaN if nothing of the window is covered.
pub fn window_mean(t: &[f64], v: &[f64], a: f64, b: f64) -> f64 {
    let (s, len) = integral(t, v, a, b);
    if len > 0.0 {
        s / len
    } else {
        f64::NAN
    }
}

/// Centred moving average of width `w` of the piecewise-linear interpolant
/// of (t, v), at `x`: its mean over [x - w/2, x + w/2] clipped to the data
/// (near the ends of the record the window is the part inside it). The
/// same operator on any sampling, regular (a model) or not (a digitised
/// curve with a vertical impact front).
pub fn moving_average(t: &[f64], v: &[f64], w: f64, x: f64) -> f64 {
    window_mean(t, v, x - 0.5 * w, x + 0.5 * w)
}

/// The filtered signal on a uniform grid of step w / 50 over the record.
pub fn filtered_grid(t: &[f64], v: &[f64], w: f64) -> (Vec<f64>, Vec<f64>) {
    if t.len() < 2 || w.is_nan() || w <= 0.0 {
        return (Vec::new(), Vec::new());
    }
    let (t0, t1) = (t[0], t[t.len() - 1]);
    let step = w / 50.0;
    let n = ((t1 - t0) / step).floor() as usize;
    (0..=n)
        .map(|k| {
            let x = t0 + k as f64 * step;
            (x, moving_average(t, v, w, x))
        })
        .unzip()
}

/// The largest value of (t, v) with a in [lo, hi] (the earliest of equal
/// maxima), as (value, time); None if no sample is inside.
fn max_in(t: &[f64], v: &[f64], lo: f64, hi: f64) -> Option<(f64, f64)> {
    t.iter()
        .zip(v)
        .filter(|(x, y)| **x >= lo && **x <= hi && y.is_finite())
        .fold(None, |acc: Option<(f64, f64)>, (x, y)| match acc {
            Some((best, _)) if *y <= best => acc,
            _ => Some((*y, *x)),
        })
}

/// Every measure of one signal (t increasing, repeats allowed).
/// The raw first peak is the largest sample in [arrival, arrival +
/// peak_window]; the filtered one the largest value of the filtered signal
/// (on its grid) in [arrival - w/2, arrival + peak_window + w/2], since the
/// filter spreads the peak by half its width each way; the noise is the RMS
/// of raw minus filtered at the signal's own samples after the impact, from
/// the end of the peak window (arrival + peak_window) to `noise_end` (the
/// end of the scored window).
pub fn measures(t: &[f64], v: &[f64], s: &PressureSettings, noise_end: f64) -> PressureMeasures {
    let nan = f64::NAN;
    let w = s.filter_width;
    let plateau_mean = window_mean(t, v, s.plateau[0], s.plateau[1]);
    let Some(ta) = arrival(t, v, s.arrival_threshold) else {
        return PressureMeasures {
            arrival_t: nan,
            peak_raw: nan,
            peak_raw_t: nan,
            peak_filtered: nan,
            peak_filtered_t: nan,
            plateau_mean,
            noise_rms: nan,
        };
    };
    let (peak_raw, peak_raw_t) = max_in(t, v, ta, ta + s.peak_window).unwrap_or((nan, nan));
    let (ft, fv) = filtered_grid(t, v, w);
    let (peak_filtered, peak_filtered_t) =
        max_in(&ft, &fv, ta - 0.5 * w, ta + s.peak_window + 0.5 * w).unwrap_or((nan, nan));
    let d: Vec<f64> = t
        .iter()
        .zip(v)
        .filter(|(x, _)| **x >= ta + s.peak_window && **x <= noise_end)
        .map(|(x, y)| y - moving_average(t, v, w, *x))
        .collect();
    let noise_rms = if d.is_empty() {
        nan
    } else {
        (d.iter().map(|x| x * x).sum::<f64>() / d.len() as f64).sqrt()
    };
    PressureMeasures {
        arrival_t: ta,
        peak_raw,
        peak_raw_t,
        peak_filtered,
        peak_filtered_t,
        plateau_mean,
        noise_rms,
    }
}

/// NRMSE % (docs/method.md eq. 21) of the filtered model against the filtered
/// reference, both by the same moving average, at the reference's times
/// `at` (its window); and the number of points used. The MRE is not
/// computed: the signal crosses zero.
pub fn filtered_nrmse(
    model: (&[f64], &[f64]),
    reference: (&[f64], &[f64]),
    w: f64,
    at: &[f64],
) -> (f64, usize) {
    let (mt, mv) = model;
    let (rt, rv) = reference;
    let pairs: Vec<(f64, f64)> = at
        .iter()
        .filter(|x| interp(mt, mv, **x).is_some())
        .map(|x| (moving_average(rt, rv, w, *x), moving_average(mt, mv, w, *x)))
        .filter(|(e, m)| e.is_finite() && m.is_finite())
        .collect();
    let m = error_metrics(&pairs);
    (m.nrmse_pct, m.n_points)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settings() -> PressureSettings {
        PressureSettings {
            arrival_threshold: 0.5,
            peak_window: 0.5,
            filter_width: 0.2,
            plateau: [3.0, 4.0],
        }
    }

    /// A synthetic impact: 0 until t = 2, a linear rise to 3 at t = 2.1, a
    /// linear fall to 1 at t = 2.5, then 1; sampled every 0.001, with
    /// +/- 0.1 alternating on every sample after t = 2.5 (a noise whose RMS is
    /// 0.1 and whose moving average over many samples is 0).
    fn synthetic(noise: bool) -> (Vec<f64>, Vec<f64>) {
        let t: Vec<f64> = (0..=5000).map(|k| k as f64 * 0.001).collect();
        let v = t
            .iter()
            .enumerate()
            .map(|(k, &x)| {
                let base = if x < 2.0 {
                    0.0
                } else if x < 2.1 {
                    30.0 * (x - 2.0)
                } else if x < 2.5 {
                    3.0 - 5.0 * (x - 2.1)
                } else {
                    1.0
                };
                let n = if noise && x > 2.5 + 1e-9 {
                    if k % 2 == 0 {
                        0.1
                    } else {
                        -0.1
                    }
                } else {
                    0.0
                };
                base + n
            })
            .collect();
        (t, v)
    }

    #[test]
    fn arrival_interpolates_the_crossing() {
        // 0.5 is crossed on the rise 30 (t - 2): t = 2 + 0.5 / 30
        let (t, v) = synthetic(false);
        let a = arrival(&t, &v, 0.5).unwrap();
        assert!((a - (2.0 + 0.5 / 30.0)).abs() < 1e-9, "{a}");
        assert_eq!(arrival(&t, &v, 5.0), None);
        assert_eq!(arrival(&[0.0, 1.0], &[2.0, 3.0], 1.0), Some(0.0));
        // a vertical segment: the repeated time itself
        assert_eq!(
            arrival(&[1.0, 2.0, 2.0, 3.0], &[0.0, 0.1, 2.0, 1.0], 0.5),
            Some(2.0)
        );
    }

    #[test]
    fn moving_average_of_known_shapes() {
        // a linear function is its own centred average away from the ends
        let t = [0.0, 1.0, 2.0, 3.0];
        let v = [0.0, 1.0, 2.0, 3.0];
        assert!((moving_average(&t, &v, 1.0, 1.5) - 1.5).abs() < 1e-12);
        // at the end the window is clipped to [2.5, 3]: mean 2.75
        assert!((moving_average(&t, &v, 1.0, 3.0) - 2.75).abs() < 1e-12);
        // a triangle 0 -> 1 -> 0 over [0, 2], averaged over all of it: 0.5
        let m = moving_average(&[0.0, 1.0, 2.0], &[0.0, 1.0, 0.0], 2.0, 1.0);
        assert!((m - 0.5).abs() < 1e-12, "{m}");
        // a vertical segment carries no area: a step 0 | 2 at t = 1
        let m = moving_average(&[0.0, 1.0, 1.0, 2.0], &[0.0, 0.0, 2.0, 2.0], 1.0, 1.0);
        assert!((m - 1.0).abs() < 1e-12, "{m}");
    }

    #[test]
    fn synthetic_impact_has_its_known_measures() {
        let s = settings();
        let (t, v) = synthetic(true);
        let m = measures(&t, &v, &s, 5.0);
        assert!((m.arrival_t - (2.0 + 0.5 / 30.0)).abs() < 1e-9, "{m:?}");
        // raw peak 3 at t = 2.1 (a sample)
        assert!((m.peak_raw - 3.0).abs() < 1e-9, "{m:?}");
        assert!((m.peak_raw_t - 2.1).abs() < 1e-9, "{m:?}");
        // filtered, w = 0.2: the centred average is largest where both ends
        // of its window are at the same height on the rise (slope 30) and
        // the fall (slope -5): 30 (x - 2.1) = 13 - 5 (x + 0.1), x = 76/35,
        // height 15/7; the window's area is then (15/7 + 3)/2 * 0.2, so the
        // filtered peak is 18/7 = 2.5714 at t = 2.1714 (on a grid of step
        // 0.004 the sampled maximum is within 3e-5 of it)
        assert!((m.peak_filtered - 18.0 / 7.0).abs() < 1e-4, "{m:?}");
        assert!((m.peak_filtered_t - 76.0 / 35.0).abs() <= 0.002, "{m:?}");
        // the plateau mean over [3, 4]: 1, the alternating noise averages out
        assert!((m.plateau_mean - 1.0).abs() < 1e-3, "{m:?}");
        // noise, from the end of the peak window (2.0167 + 0.5) to 5: the
        // +/- 0.1 alternation, filtered to ~0, on every sample; the clean
        // signal is flat there (its last kink, at 2.5, is 0.017 before the
        // window, within half a filter width, so it leaves a trace)
        assert!((m.noise_rms - 0.1).abs() < 2e-3, "{m:?}");
        let (tc, vc) = synthetic(false);
        let clean = measures(&tc, &vc, &s, 5.0);
        assert!(clean.noise_rms < 0.01, "{clean:?}");
        assert_eq!(clean.peak_raw, m.peak_raw);
    }

    #[test]
    fn noise_of_an_alternating_signal_is_its_amplitude() {
        // 1 +/- 0.1 on alternate samples from the start: the arrival is the
        // first sample, the moving average over 200 samples is 1 to within
        // 5e-4, so raw minus filtered is +/- 0.1: RMS 0.1
        let t: Vec<f64> = (0..=2000).map(|k| k as f64 * 0.001).collect();
        let v: Vec<f64> = (0..=2000)
            .map(|k| if k % 2 == 0 { 1.1 } else { 0.9 })
            .collect();
        let m = measures(&t, &v, &settings(), 2.0);
        assert_eq!(m.arrival_t, 0.0);
        assert!((m.noise_rms - 0.1).abs() < 1e-3, "{m:?}");
        assert!(
            (m.peak_raw - 1.1).abs() < 1e-12 && m.peak_raw_t == 0.0,
            "{m:?}"
        );
    }

    #[test]
    fn filtered_peak_of_a_symmetric_triangle_is_exact() {
        // triangle 0 at 1, 2 at 2, 0 at 3, sampled every 0.001; a width-1
        // average centred on the apex covers [1.5, 2.5]: mean 1.5, at t = 2
        let t: Vec<f64> = (0..=4000).map(|k| k as f64 * 0.001).collect();
        let v: Vec<f64> = t
            .iter()
            .map(|x| (2.0 - 2.0 * (x - 2.0).abs()).max(0.0))
            .collect();
        let s = PressureSettings {
            arrival_threshold: 0.5,
            peak_window: 1.0,
            filter_width: 1.0,
            plateau: [3.5, 4.0],
        };
        let m = measures(&t, &v, &s, 4.0);
        assert!((m.peak_raw - 2.0).abs() < 1e-12 && (m.peak_raw_t - 2.0).abs() < 1e-9);
        assert!((m.peak_filtered - 1.5).abs() < 1e-6, "{m:?}");
        assert!((m.peak_filtered_t - 2.0).abs() < 1e-9, "{m:?}");
        assert!((m.arrival_t - 1.25).abs() < 1e-9, "{m:?}");
        assert!(m.plateau_mean.abs() < 1e-12);
    }

    #[test]
    fn no_impact_has_no_arrival_peak_or_noise_but_a_mean() {
        let t = [0.0, 1.0, 2.0, 5.0];
        let v = [0.0, 0.1, 0.2, 0.2];
        let m = measures(&t, &v, &settings(), 5.0);
        assert!(m.arrival_t.is_nan() && m.peak_raw.is_nan() && m.peak_filtered.is_nan());
        assert!(m.noise_rms.is_nan());
        assert!((m.plateau_mean - 0.2).abs() < 1e-12);
    }

    #[test]
    fn nrmse_of_a_shifted_copy() {
        // model = reference + 0.1 everywhere; filtered, both still differ
        // by 0.1, so RMSE 0.1 over the range of the filtered reference
        let t: Vec<f64> = (0..=1000).map(|k| k as f64 * 0.01).collect();
        let r: Vec<f64> = t.iter().map(|x| x / 10.0).collect();
        let m: Vec<f64> = r.iter().map(|x| x + 0.1).collect();
        let at = [2.0, 5.0, 8.0];
        let (nrmse, n) = filtered_nrmse((&t, &m), (&t, &r), 0.5, &at);
        assert_eq!(n, 3);
        // filtered reference at 2, 5, 8 (linear): 0.2, 0.5, 0.8 -> range 0.6
        assert!((nrmse - 0.1 / 0.6 * 100.0).abs() < 1e-9, "{nrmse}");
        // outside the model's span a point is not used
        let (_, n) = filtered_nrmse((&t[..300], &m[..300]), (&t, &r), 0.5, &at);
        assert_eq!(n, 1);
    }
}
