//! Observed orders of convergence: the paper's pairwise ratios, a
//! least-squares slope of log E on log dr, Roache's grid convergence index
//! (in the generalised form of Celik et al. 2008 for non-constant refinement
//! ratios) and Richardson extrapolation.

/// ln(E1/E2) / ln(dr1/dr2): the order n of E proportional to dr^n between
/// two spacings. None where undefined (a non-positive error, equal spacings).
pub fn pairwise_order(dr1: f64, e1: f64, dr2: f64, e2: f64) -> Option<f64> {
    if !(e1 > 0.0 && e2 > 0.0 && dr1 > 0.0 && dr2 > 0.0) || dr1 == dr2 {
        return None;
    }
    let p = (e1 / e2).ln() / (dr1 / dr2).ln();
    p.is_finite().then_some(p)
}

/// Least-squares slope of ln E on ln dr: shared with the bench's scaling
/// report (`isph_harness::metrics`).
pub use isph_harness::metrics::loglog_slope;

/// Roache's grid convergence index from three solutions, finest first.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gci {
    /// Observed order p.
    pub order: f64,
    /// Refinement ratios r21 = dr2/dr1, r32 = dr3/dr2.
    pub r21: f64,
    pub r32: f64,
    /// Richardson extrapolation of the quantity to dr = 0.
    pub extrapolated: f64,
    /// GCI of the fine pair and the coarse pair (fractions, Fs = 1.25).
    pub gci_fine: f64,
    pub gci_coarse: f64,
    /// GCI_32 / (r21^p GCI_21): close to 1 in the asymptotic range.
    pub asymptotic_ratio: f64,
}

#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GciFailure {
    /// Successive differences change sign: oscillatory convergence.
    Oscillatory,
    /// Two solutions are equal, or the input is not three positive spacings.
    Degenerate,
    /// The fixed-point iteration for p did not settle.
    NoOrder,
}

impl std::fmt::Display for GciFailure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            GciFailure::Oscillatory => "oscillatory (differences change sign): no order",
            GciFailure::Degenerate => "degenerate (equal solutions or spacings)",
            GciFailure::NoOrder => "the order iteration did not converge",
        })
    }
}

/// GCI (Roache 1994; Celik et al. 2008 for r21 != r32) from the solutions
/// f1, f2, f3 at spacings dr1 < dr2 < dr3. Safety factor 1.25.
pub fn gci(dr: [f64; 3], f: [f64; 3]) -> Result<Gci, GciFailure> {
    let [h1, h2, h3] = dr;
    let [f1, f2, f3] = f;
    if !(h1 > 0.0 && h2 > h1 && h3 > h2 && f.iter().all(|v| v.is_finite())) {
        return Err(GciFailure::Degenerate);
    }
    let r21 = h2 / h1;
    let r32 = h3 / h2;
    let e21 = f2 - f1;
    let e32 = f3 - f2;
    if e21 == 0.0 || e32 == 0.0 {
        return Err(GciFailure::Degenerate);
    }
    let s = (e32 / e21).signum();
    if s < 0.0 {
        return Err(GciFailure::Oscillatory);
    }
    let ratio = (e32 / e21).abs().ln();
    // p = |ln|e32/e21| + q(p)| / ln r21, q(p) = ln((r21^p - s)/(r32^p - s))
    let mut p = (ratio / r21.ln()).abs().max(1e-3);
    let mut settled = false;
    for _ in 0..200 {
        let q = ((r21.powf(p) - s) / (r32.powf(p) - s)).ln();
        let next = ((ratio + q) / r21.ln()).abs();
        if !next.is_finite() {
            return Err(GciFailure::NoOrder);
        }
        if (next - p).abs() < 1e-12 * p.max(1.0) {
            p = next;
            settled = true;
            break;
        }
        p = 0.5 * (p + next);
    }
    if !settled || p <= 0.0 {
        return Err(GciFailure::NoOrder);
    }
    let a21 = r21.powf(p);
    let a32 = r32.powf(p);
    let extrapolated = (a21 * f1 - f2) / (a21 - 1.0);
    let rel = |e: f64, f: f64| if f != 0.0 { (e / f).abs() } else { f64::NAN };
    let gci_fine = 1.25 * rel(e21, f1) / (a21 - 1.0);
    let gci_coarse = 1.25 * rel(e32, f2) / (a32 - 1.0);
    Ok(Gci {
        order: p,
        r21,
        r32,
        extrapolated,
        gci_fine,
        gci_coarse,
        asymptotic_ratio: gci_coarse / (a21 * gci_fine),
    })
}

/// Whether a GCI asymptotic ratio is within `tol` of 1.
pub fn in_asymptotic_range(ratio: f64, tol: f64) -> bool {
    ratio.is_finite() && (ratio - 1.0).abs() <= tol
}

/// Richardson extrapolation of a fine and a medium solution with order p.
pub fn richardson(f1: f64, f2: f64, r21: f64, p: f64) -> f64 {
    let a = r21.powf(p);
    (a * f1 - f2) / (a - 1.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    const DR: [f64; 4] = [0.003, 0.004, 0.006, 0.008];

    #[test]
    fn pairwise_orders_of_a_second_order_series() {
        let e: Vec<f64> = DR.iter().map(|d| 7.0e4 * d * d).collect();
        for k in 0..3 {
            let p = pairwise_order(DR[k + 1], e[k + 1], DR[k], e[k]).unwrap();
            assert!((p - 2.0).abs() < 1e-12, "pair {k}: {p}");
        }
        // the paper's own example: ln(56.7/17.7)/ln(8/3) = 1.187
        let p = pairwise_order(0.008, 56.7, 0.003, 17.7).unwrap();
        assert!((p - 1.1867).abs() < 1e-3, "{p}");
        assert_eq!(pairwise_order(0.003, 0.0, 0.004, 1.0), None);
        assert_eq!(pairwise_order(0.003, 1.0, 0.003, 2.0), None);
    }

    #[test]
    fn least_squares_slope_recovers_the_order() {
        let e: Vec<f64> = DR.iter().map(|d| 3.0 * d.powf(1.5)).collect();
        let (slope, icpt, r2) = loglog_slope(&DR, &e).unwrap();
        assert!((slope - 1.5).abs() < 1e-12);
        assert!((icpt - 3.0f64.ln()).abs() < 1e-9);
        assert!((r2 - 1.0).abs() < 1e-12);
        // noisy: slope of points (ln dr, ln E) computed by hand for 2 points
        let (s, _, _) = loglog_slope(&[1.0, std::f64::consts::E], &[1.0, 1.0]).unwrap();
        assert!(s.abs() < 1e-12);
        assert!(loglog_slope(&[0.003], &[1.0]).is_none());
    }

    #[test]
    fn gci_recovers_p_two_with_unequal_ratios() {
        // f = f_exact + C dr^2 on 0.003, 0.004, 0.006 (r21 = 4/3, r32 = 3/2)
        let f_exact = 2.5;
        let f = |d: f64| f_exact + 40.0 * d * d;
        let g = gci([0.003, 0.004, 0.006], [f(0.003), f(0.004), f(0.006)]).unwrap();
        assert!((g.order - 2.0).abs() < 1e-8, "{g:?}");
        assert!((g.extrapolated - f_exact).abs() < 1e-9, "{g:?}");
        assert!((g.r21 - 4.0 / 3.0).abs() < 1e-12);
        // asymptotic ratio = f1/f2 for an exact power law
        assert!((g.asymptotic_ratio - f(0.003) / f(0.004)).abs() < 1e-9);
        assert!(in_asymptotic_range(g.asymptotic_ratio, 0.05));
        // GCI_fine = 1.25 |e21/f1| / (r21^2 - 1)
        let e21 = f(0.004) - f(0.003);
        let want = 1.25 * (e21 / f(0.003)).abs() / ((4.0f64 / 3.0).powi(2) - 1.0);
        assert!((g.gci_fine - want).abs() < 1e-12);
    }

    #[test]
    fn gci_of_an_error_series_going_to_zero() {
        let e: Vec<f64> = DR.iter().map(|d| 1.0e6 * d * d).collect();
        let g = gci([DR[0], DR[1], DR[2]], [e[0], e[1], e[2]]).unwrap();
        assert!((g.order - 2.0).abs() < 1e-8);
        assert!(g.extrapolated.abs() < 1e-9);
        let first = gci([0.003, 0.004, 0.006], [1.0, 1.1, 1.6]).unwrap();
        assert!(
            (first.order - 2.0).abs() > 0.1,
            "a different series gives a different order"
        );
    }

    #[test]
    fn gci_flags_oscillation_and_degeneracy() {
        assert_eq!(
            gci([0.003, 0.004, 0.006], [1.0, 1.2, 1.1]),
            Err(GciFailure::Oscillatory)
        );
        assert_eq!(
            gci([0.003, 0.004, 0.006], [1.0, 1.0, 1.1]),
            Err(GciFailure::Degenerate)
        );
        assert_eq!(
            gci([0.004, 0.003, 0.006], [1.0, 1.1, 1.3]),
            Err(GciFailure::Degenerate)
        );
    }

    #[test]
    fn richardson_of_first_order_data() {
        let f = |d: f64| 1.0 + 5.0 * d;
        let x = richardson(f(0.003), f(0.006), 2.0, 1.0);
        assert!((x - 1.0).abs() < 1e-12);
    }
}
