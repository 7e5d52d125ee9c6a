//! Smoothing kernels in 2D, statically dispatched (one monomorphised solver
//! per kernel, in the manner of the salva crate's `Kernel` trait).
//!
//! Every kernel is written as `W(r, h) = alpha_d f(q)`, `q = r / h`, with its
//! 2D normalisation `alpha_d = c / (pi h^2)`.

use serde::{Deserialize, Serialize};
use std::f64::consts::PI;
use std::fmt;
use std::str::FromStr;

/// A radially symmetric 2D smoothing kernel.
pub trait Kernel: Copy + Send + Sync + 'static {
    /// Support radius in units of h.
    const SUPPORT: f64;
    /// `c` in alpha_d = c / (pi h^2).
    const NORM: f64;
    /// Dimensionless shape f(q) (zero for q >= SUPPORT).
    fn shape(q: f64) -> f64;
    /// df/dq.
    fn shape_derivative(q: f64) -> f64;

    #[inline(always)]
    fn alpha(h: f64) -> f64 {
        Self::NORM / (PI * h * h)
    }
    /// W(r, h).
    #[inline(always)]
    fn w(r: f64, h: f64) -> f64 {
        Self::alpha(h) * Self::shape(r / h)
    }
    /// dW/dr.
    #[inline(always)]
    fn dw_dr(r: f64, h: f64) -> f64 {
        Self::alpha(h) * Self::shape_derivative(r / h) / h
    }
    /// W(r, h) and (dW/dr) / r for r > 0, given 1/h and alpha_d = alpha(h):
    /// the pair loop's form, with one division where `w` and `dw_dr` take four.
    #[inline(always)]
    fn w_and_gradient_factor(r: f64, inv_h: f64, alpha: f64) -> (f64, f64) {
        let q = r * inv_h;
        (
            alpha * Self::shape(q),
            alpha * inv_h * Self::shape_derivative(q) / r,
        )
    }
}

/// Cubic B-spline M4 (paper eq. 3, Monaghan & Lattanzio 1985), support 2h.
#[derive(Clone, Copy, Debug)]
pub struct CubicSpline;

impl Kernel for CubicSpline {
    const SUPPORT: f64 = 2.0;
    const NORM: f64 = 10.0 / 7.0;
    #[inline(always)]
    fn shape(q: f64) -> f64 {
        if q < 1.0 {
            1.0 - 1.5 * q * q + 0.75 * q * q * q
        } else if q < 2.0 {
            let a = 2.0 - q;
            0.25 * a * a * a
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn shape_derivative(q: f64) -> f64 {
        if q < 1.0 {
            -3.0 * q + 2.25 * q * q
        } else if q < 2.0 {
            let a = 2.0 - q;
            -0.75 * a * a
        } else {
            0.0
        }
    }
}

/// Quartic B-spline M5, our reading of the paper's "beta spline" (eq. 18,
/// lost in the extracted text), support 2.5h.
#[derive(Clone, Copy, Debug)]
pub struct QuarticSpline;

impl Kernel for QuarticSpline {
    const SUPPORT: f64 = 2.5;
    const NORM: f64 = 96.0 / 1199.0;
    #[inline(always)]
    fn shape(q: f64) -> f64 {
        let p4 = |a: f64| {
            let a2 = a * a;
            a2 * a2
        };
        if q < 0.5 {
            p4(2.5 - q) - 5.0 * p4(1.5 - q) + 10.0 * p4(0.5 - q)
        } else if q < 1.5 {
            p4(2.5 - q) - 5.0 * p4(1.5 - q)
        } else if q < 2.5 {
            p4(2.5 - q)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn shape_derivative(q: f64) -> f64 {
        let d4 = |a: f64| -4.0 * a * a * a;
        if q < 0.5 {
            d4(2.5 - q) - 5.0 * d4(1.5 - q) + 10.0 * d4(0.5 - q)
        } else if q < 1.5 {
            d4(2.5 - q) - 5.0 * d4(1.5 - q)
        } else if q < 2.5 {
            d4(2.5 - q)
        } else {
            0.0
        }
    }
}

/// Quintic B-spline M6 (paper eq. 19, Morris et al. 1997), support 3h.
#[derive(Clone, Copy, Debug)]
pub struct QuinticSpline;

impl Kernel for QuinticSpline {
    const SUPPORT: f64 = 3.0;
    const NORM: f64 = 7.0 / 478.0;
    #[inline(always)]
    fn shape(q: f64) -> f64 {
        let p5 = |a: f64| {
            let a2 = a * a;
            a2 * a2 * a
        };
        if q < 1.0 {
            p5(3.0 - q) - 6.0 * p5(2.0 - q) + 15.0 * p5(1.0 - q)
        } else if q < 2.0 {
            p5(3.0 - q) - 6.0 * p5(2.0 - q)
        } else if q < 3.0 {
            p5(3.0 - q)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn shape_derivative(q: f64) -> f64 {
        let d5 = |a: f64| {
            let a2 = a * a;
            -5.0 * a2 * a2
        };
        if q < 1.0 {
            d5(3.0 - q) - 6.0 * d5(2.0 - q) + 15.0 * d5(1.0 - q)
        } else if q < 2.0 {
            d5(3.0 - q) - 6.0 * d5(2.0 - q)
        } else if q < 3.0 {
            d5(3.0 - q)
        } else {
            0.0
        }
    }
}

/// Wendland C2 (Wendland 1995; Dehnen & Aly 2012 scaling), support 2h,
/// beyond the paper: W = 7/(4 pi h^2) (1 - q/2)^4 (1 + 2q).
#[derive(Clone, Copy, Debug)]
pub struct WendlandC2;

impl Kernel for WendlandC2 {
    const SUPPORT: f64 = 2.0;
    const NORM: f64 = 7.0 / 4.0;
    #[inline(always)]
    fn shape(q: f64) -> f64 {
        if q < 2.0 {
            let a = 1.0 - 0.5 * q;
            let a2 = a * a;
            a2 * a2 * (1.0 + 2.0 * q)
        } else {
            0.0
        }
    }
    #[inline(always)]
    fn shape_derivative(q: f64) -> f64 {
        if q < 2.0 {
            let a = 1.0 - 0.5 * q;
            -5.0 * q * a * a * a
        } else {
            0.0
        }
    }
}

/// The kernels a scene or study may name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum KernelKind {
    Cubic,
    Beta,
    Quintic,
    Wendland,
}

impl KernelKind {
    pub const ALL: [KernelKind; 4] = [
        KernelKind::Cubic,
        KernelKind::Beta,
        KernelKind::Quintic,
        KernelKind::Wendland,
    ];
    pub fn name(self) -> &'static str {
        match self {
            KernelKind::Cubic => "cubic",
            KernelKind::Beta => "beta",
            KernelKind::Quintic => "quintic",
            KernelKind::Wendland => "wendland",
        }
    }
    /// Support radius in units of h.
    pub fn support(self) -> f64 {
        match self {
            KernelKind::Cubic => CubicSpline::SUPPORT,
            KernelKind::Beta => QuarticSpline::SUPPORT,
            KernelKind::Quintic => QuinticSpline::SUPPORT,
            KernelKind::Wendland => WendlandC2::SUPPORT,
        }
    }
    /// W(r, h), dynamically dispatched (for probes and tests, not hot loops).
    pub fn w(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Cubic => CubicSpline::w(r, h),
            KernelKind::Beta => QuarticSpline::w(r, h),
            KernelKind::Quintic => QuinticSpline::w(r, h),
            KernelKind::Wendland => WendlandC2::w(r, h),
        }
    }
    pub fn dw_dr(self, r: f64, h: f64) -> f64 {
        match self {
            KernelKind::Cubic => CubicSpline::dw_dr(r, h),
            KernelKind::Beta => QuarticSpline::dw_dr(r, h),
            KernelKind::Quintic => QuinticSpline::dw_dr(r, h),
            KernelKind::Wendland => WendlandC2::dw_dr(r, h),
        }
    }
    pub fn description(self) -> &'static str {
        match self {
            KernelKind::Cubic => "cubic B-spline M4 (paper eq. 3), support 2h",
            KernelKind::Beta => {
                "\"beta spline\" read as the quartic B-spline M5 (interpretation: \
                 the paper's eq. 18 is lost in the extracted text), support 2.5h"
            }
            KernelKind::Quintic => "quintic B-spline M6 (paper eq. 19, Morris 1997), support 3h",
            KernelKind::Wendland => "Wendland C2 (beyond the paper), support 2h",
        }
    }
}

impl fmt::Display for KernelKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for KernelKind {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        KernelKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| {
                format!("unknown kernel '{s}': allowed are cubic, beta, quintic, wendland")
            })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Integral of W over the plane: 2 pi int_0^R W(r) r dr, composite
    /// Simpson on each smooth piece (breakpoints at multiples of h/2).
    fn integral_2d(kind: KernelKind, h: f64) -> f64 {
        let r_max = kind.support() * h;
        let pieces = (kind.support() * 2.0).round() as usize;
        let n = 2000; // even
        let mut total = 0.0;
        for p in 0..pieces {
            let (a, b) = (
                p as f64 * r_max / pieces as f64,
                (p + 1) as f64 * r_max / pieces as f64,
            );
            let dx = (b - a) / n as f64;
            let f = |r: f64| kind.w(r, h) * r;
            let mut s = f(a) + f(b - 1e-15);
            for i in 1..n {
                s += if i % 2 == 1 { 4.0 } else { 2.0 } * f(a + i as f64 * dx);
            }
            total += s * dx / 3.0;
        }
        2.0 * PI * total
    }

    #[test]
    fn every_kernel_integrates_to_one_in_2d() {
        for kind in KernelKind::ALL {
            for h in [0.0036, 0.01, 1.0] {
                let i = integral_2d(kind, h);
                assert!((i - 1.0).abs() < 1e-6, "{kind}: integral {i} at h = {h}");
            }
        }
    }

    #[test]
    fn gradient_matches_finite_difference() {
        let h = 0.0048;
        for kind in KernelKind::ALL {
            let mut r = 1e-4 * h;
            while r < kind.support() * h {
                let e = 1e-7 * h;
                let fd = (kind.w(r + e, h) - kind.w(r - e, h)) / (2.0 * e);
                let scale = kind.w(0.0, h) / h;
                let err = (fd - kind.dw_dr(r, h)).abs() / scale;
                assert!(err < 1e-6, "{kind}: dW/dr at r/h = {} off by {err}", r / h);
                r += 0.0137 * h;
            }
        }
    }

    fn pair_form_matches<K: Kernel>(name: &str) {
        let h = 0.0036;
        let mut r = 1e-3 * h;
        while r < K::SUPPORT * h * 1.01 {
            let (w, f) = K::w_and_gradient_factor(r, 1.0 / h, K::alpha(h));
            let (w_ref, f_ref) = (K::w(r, h), K::dw_dr(r, h) / r);
            let scale = K::w(0.0, h);
            assert!(
                (w - w_ref).abs() <= 1e-13 * scale,
                "{name}: W at r/h = {}",
                r / h
            );
            assert!(
                (f - f_ref).abs() <= 1e-12 * (scale / (h * h)),
                "{name}: (dW/dr)/r at r/h = {}: {f} vs {f_ref}",
                r / h
            );
            r += 0.0173 * h;
        }
    }

    #[test]
    fn pair_form_equals_w_and_dw_dr() {
        pair_form_matches::<CubicSpline>("cubic");
        pair_form_matches::<QuarticSpline>("beta");
        pair_form_matches::<QuinticSpline>("quintic");
        pair_form_matches::<WendlandC2>("wendland");
    }

    #[test]
    fn zero_outside_support_and_continuous_at_its_edge() {
        let h = 0.5;
        for kind in KernelKind::ALL {
            let rs = kind.support() * h;
            for r in [rs, rs * 1.0001, rs * 2.0, 1e3] {
                assert_eq!(kind.w(r, h), 0.0, "{kind} at r = {r}");
                assert_eq!(kind.dw_dr(r, h), 0.0, "{kind} at r = {r}");
            }
            assert!(kind.w(rs * 0.9999, h) < 1e-10 * kind.w(0.0, h));
            assert!(kind.w(0.0, h) > 0.0);
        }
    }

    #[test]
    fn kernels_decrease_monotonically() {
        for kind in KernelKind::ALL {
            let mut prev = kind.w(0.0, 1.0);
            let mut q = 0.01;
            while q < kind.support() {
                let w = kind.w(q, 1.0);
                assert!(w <= prev + 1e-15, "{kind} rises at q = {q}");
                assert!(kind.dw_dr(q, 1.0) <= 0.0);
                prev = w;
                q += 0.01;
            }
        }
    }

    #[test]
    fn names_round_trip_and_unknown_is_rejected() {
        for kind in KernelKind::ALL {
            assert_eq!(kind.name().parse::<KernelKind>().unwrap(), kind);
        }
        let err = "gaussian".parse::<KernelKind>().unwrap_err();
        assert!(err.contains("gaussian") && err.contains("cubic, beta, quintic, wendland"));
    }
}
