//! The numeric parts of the bench and the efficiency report: medians, the
//! per-particle-step cost, the front error (docs/method.md eq. 20), Pareto fronts
//! and the comparison with a baseline. Pure functions, unit-tested.

/// Median of the finite values; NaN if there is none. An even count takes
/// the mean of the two middle values.
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| x.is_finite()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(|a, b| a.total_cmp(b));
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// Smallest and largest finite value (NaN, NaN if none).
pub fn min_max(values: &[f64]) -> (f64, f64) {
    values
        .iter()
        .filter(|x| x.is_finite())
        .fold((f64::NAN, f64::NAN), |(lo, hi), &x| {
            (
                if lo.is_nan() { x } else { lo.min(x) },
                if hi.is_nan() { x } else { hi.max(x) },
            )
        })
}

/// Microseconds of wall time per particle per step: wall / (particles * steps).
pub fn us_per_particle_step(wall_s: f64, particles: usize, steps: usize) -> f64 {
    if particles == 0 || steps == 0 {
        return f64::NAN;
    }
    wall_s * 1e6 / (particles as f64 * steps as f64)
}

pub use isph_harness::metrics::{interp, mre_pct};

/// Root-mean-square difference of two series on the times of `b` where both
/// are defined and `keep(t, b)` holds, over the range of `b` on those times,
/// in percent; NaN if fewer than two times or a zero range.
pub fn nrms_diff_pct(
    a_t: &[f64],
    a_v: &[f64],
    b_t: &[f64],
    b_v: &[f64],
    keep: impl Fn(f64, f64) -> bool,
) -> f64 {
    let pairs: Vec<(f64, f64)> = b_t
        .iter()
        .zip(b_v)
        .filter(|(t, v)| t.is_finite() && v.is_finite() && keep(**t, **v))
        .filter_map(|(&t, &v)| interp(a_t, a_v, t).map(|a| (a, v)))
        .filter(|(a, _)| a.is_finite())
        .collect();
    if pairs.len() < 2 {
        return f64::NAN;
    }
    let (lo, hi) = min_max(&pairs.iter().map(|p| p.1).collect::<Vec<_>>());
    if hi <= lo {
        return f64::NAN;
    }
    let ms = pairs.iter().map(|(a, b)| (a - b) * (a - b)).sum::<f64>() / pairs.len() as f64;
    ms.sqrt() / (hi - lo) * 100.0
}

/// For points (cost, error): true where no other point is at least as good
/// in both and strictly better in one (lower is better in both). Points with
/// a non-finite coordinate are never on the front and dominate nothing.
pub fn pareto_front(points: &[(f64, f64)]) -> Vec<bool> {
    let ok = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
    points
        .iter()
        .map(|p| {
            ok(p)
                && !points
                    .iter()
                    .any(|q| ok(q) && q.0 <= p.0 && q.1 <= p.1 && (q.0 < p.0 || q.1 < p.1))
        })
        .collect()
}

/// Index of the cheapest point whose error is within `rel` (0.1 = 10 %) of
/// the best error, or within `floor` (absolute) of it where that is wider
/// (a best error near zero); None if no point has finite cost and error.
pub fn cheapest_within(points: &[(f64, f64)], rel: f64, floor: f64) -> Option<usize> {
    let best = points
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    if !best.is_finite() {
        return None;
    }
    let limit = best + (rel * best.abs()).max(floor);
    points
        .iter()
        .enumerate()
        .filter(|(_, p)| p.0.is_finite() && p.1.is_finite() && p.1 <= limit)
        .min_by(|a, b| a.1 .0.total_cmp(&b.1 .0))
        .map(|(i, _)| i)
}

/// Thresholds of the comparison with the baseline.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Thresholds {
    /// Relative slowdown of the median wall time that is flagged (0.10 = 10 %).
    pub slowdown: f64,
    /// Increase of the front MRE that is flagged, in percentage points.
    pub mre_points: f64,
}

pub const THRESHOLDS: Thresholds = Thresholds {
    slowdown: 0.10,
    mre_points: 0.5,
};

/// One case compared with its baseline figures.
#[derive(Clone, Debug, PartialEq)]
pub struct Comparison {
    /// Current median wall over the baseline's (1.25 = 25 % slower).
    pub wall_ratio: f64,
    /// Current MRE minus the baseline's, percentage points.
    pub mre_change_points: f64,
    pub slower: bool,
    pub less_accurate: bool,
    /// The reference ran on another CPU (its model): `slower` not judged.
    pub other_cpu: Option<String>,
    /// The two MREs were scored over different numbers of reference points
    /// (this run's, the reference's; a scoring rule changed between them):
    /// `less_accurate` not judged.
    pub other_points: Option<(usize, usize)>,
}

/// Compare (wall, MRE) with the baseline's (wall, MRE).
pub fn compare(current: (f64, f64), baseline: (f64, f64), th: Thresholds) -> Comparison {
    let wall_ratio = current.0 / baseline.0;
    let mre_change_points = current.1 - baseline.1;
    Comparison {
        wall_ratio,
        mre_change_points,
        slower: wall_ratio.is_finite() && wall_ratio > 1.0 + th.slowdown,
        // an MRE that became undefined is flagged too
        less_accurate: (mre_change_points.is_finite() && mre_change_points > th.mre_points)
            || (baseline.1.is_finite() && !current.1.is_finite()),
        other_cpu: None,
        other_points: None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn medians_of_odd_even_and_empty_sets() {
        assert_eq!(median(&[3.0, 1.0, 2.0]), 2.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(median(&[5.0]), 5.0);
        assert!(median(&[]).is_nan());
        // non-finite values are ignored
        assert_eq!(median(&[f64::NAN, 7.0, 1.0, 4.0]), 4.0);
        assert_eq!(min_max(&[2.0, -1.0, 5.0]), (-1.0, 5.0));
    }

    #[test]
    fn microseconds_per_particle_step() {
        // 2 s for 1000 particles x 500 steps = 2e6 us / 5e5 = 4 us
        assert!((us_per_particle_step(2.0, 1000, 500) - 4.0).abs() < 1e-12);
        assert!(us_per_particle_step(1.0, 0, 10).is_nan());
    }

    #[test]
    fn mre_on_a_hand_computed_series() {
        // model: v = 2 t on t = 0..4; reference at t = 1, 2, 3 with values
        // 2.2, 4.0, 5.0 -> model 2, 4, 6 -> relative errors
        // 0.2/2.2, 0, 1/5 -> mean = (0.0909091 + 0 + 0.2) / 3 = 9.69697 %
        let mt = [0.0, 2.0, 4.0];
        let mv = [0.0, 4.0, 8.0];
        let (mre, n) = mre_pct(&mt, &mv, &[1.0, 2.0, 3.0], &[2.2, 4.0, 5.0]);
        assert_eq!(n, 3);
        let expect = (0.2 / 2.2 + 0.0 + 0.2) / 3.0 * 100.0;
        assert!((mre - expect).abs() < 1e-12, "{mre} vs {expect}");
        // outside the model's span and zero references are not used
        let (mre2, n2) = mre_pct(&mt, &mv, &[1.0, 5.0, 2.0], &[2.2, 10.0, 0.0]);
        assert_eq!(n2, 1);
        assert!((mre2 - 0.2 / 2.2 * 100.0).abs() < 1e-12);
        assert!(mre_pct(&mt, &mv, &[9.0], &[1.0]).0.is_nan());
    }

    #[test]
    fn nrms_difference_of_two_series() {
        // b = t on 0..4, a = t + 0.4: RMS 0.4 over range 4 -> 10 %
        let t = [0.0, 1.0, 2.0, 3.0, 4.0];
        let a: Vec<f64> = t.iter().map(|x| x + 0.4).collect();
        let d = nrms_diff_pct(&t, &a, &t, &t, |_, _| true);
        assert!((d - 10.0).abs() < 1e-12, "{d}");
        // the window drops the times where b >= 2: range 1, RMS 0.4 -> 40 %
        let d2 = nrms_diff_pct(&t, &a, &t, &t, |_, v| v < 2.0);
        assert!((d2 - 40.0).abs() < 1e-12, "{d2}");
    }

    #[test]
    fn pareto_front_of_a_hand_made_set() {
        // (cost, error)
        let pts = [
            (1.0, 10.0),     // 0: cheapest -> front
            (2.0, 5.0),      // 1: front
            (3.0, 6.0),      // 2: dominated by 1
            (4.0, 2.0),      // 3: front
            (4.0, 3.0),      // 4: same cost as 3, worse error -> dominated
            (8.0, 2.0),      // 5: same error as 3, dearer -> dominated
            (9.0, 1.0),      // 6: most accurate -> front
            (f64::NAN, 0.5), // 7: undefined cost -> never on the front
        ];
        assert_eq!(
            pareto_front(&pts),
            vec![true, true, false, true, false, false, true, false]
        );
        // best error 1.0; within 10 %: only point 6
        assert_eq!(cheapest_within(&pts, 0.1, 0.0), Some(6));
        // within 100 % (error <= 2): points 3, 5, 6 -> cheapest is 3
        assert_eq!(cheapest_within(&pts, 1.0, 0.0), Some(3));
        // an absolute floor of 1.5 widens 10 % of 1.0: error <= 2.5 -> point 3
        assert_eq!(cheapest_within(&pts, 0.1, 1.5), Some(3));
        // a zero best error with a floor
        assert_eq!(
            cheapest_within(&[(5.0, 0.0), (1.0, 0.05), (0.5, 0.2)], 0.1, 0.1),
            Some(1)
        );
        // identical points both stay on the front
        assert_eq!(pareto_front(&[(1.0, 1.0), (1.0, 1.0)]), vec![true, true]);
        assert_eq!(cheapest_within(&[(f64::NAN, 1.0)], 0.1, 0.0), None);
    }

    #[test]
    fn baseline_comparison_flags_20_percent_not_5() {
        let base = (10.0, 9.0);
        let slow = compare((12.0, 9.0), base, THRESHOLDS);
        assert!(slow.slower && !slow.less_accurate, "{slow:?}");
        assert!((slow.wall_ratio - 1.2).abs() < 1e-12);
        let noise = compare((10.5, 9.0), base, THRESHOLDS);
        assert!(!noise.slower && !noise.less_accurate, "{noise:?}");
        let faster = compare((5.0, 9.0), base, THRESHOLDS);
        assert!(!faster.slower);
        // MRE: +0.6 points flagged, +0.3 not
        assert!(compare((10.0, 9.6), base, THRESHOLDS).less_accurate);
        assert!(!compare((10.0, 9.3), base, THRESHOLDS).less_accurate);
        assert!(compare((10.0, f64::NAN), base, THRESHOLDS).less_accurate);
    }
}
