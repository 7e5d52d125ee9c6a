//! Numbers in report tables, one way for every report (study, verification,
//! stress, stabilisation, bench): fixed decimals, three significant digits
//! or scientific notation, and [`NO_VALUE`] wherever there is no finite value.

/// The cell of a number that is not there (NaN, an infinity, `None`).
pub const NO_VALUE: &str = "–";

/// `v` with `prec` decimals; [`NO_VALUE`] for NaN or an infinity.
pub fn fixed(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        NO_VALUE.into()
    }
}

/// Three significant digits in scientific notation ("1.23e-4").
pub fn sci3(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        NO_VALUE.into()
    }
}

/// Three significant digits, plain between 0.001 and 1e5 ("0.0123", "123",
/// "1.23e5" beyond).
pub fn sig3(v: f64) -> String {
    if !v.is_finite() {
        return NO_VALUE.into();
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return sci3(v);
    }
    let digits = (2 - a.log10().floor() as i64).max(0) as usize;
    format!("{v:.digits$}")
}

/// `prec` decimals, or `prec` decimals of scientific notation where fixed
/// ones would hide the value (|v| < 1e-3 or >= 1e5).
pub fn fixed_or_sci(v: Option<f64>, prec: usize) -> String {
    match v {
        Some(v) if v.is_finite() => {
            if v != 0.0 && (v.abs() < 1e-3 || v.abs() >= 1e5) {
                format!("{v:.prec$e}")
            } else {
                format!("{v:.prec$}")
            }
        }
        _ => NO_VALUE.into(),
    }
}

/// A fraction as a percentage with three decimals ("1.234 %"; "1.2e-3 %"
/// below 0.01 %).
pub fn percent(fraction: Option<f64>) -> String {
    match fraction {
        Some(v) if v.is_finite() => {
            let p = 100.0 * v;
            if p.abs() < 0.01 && p != 0.0 {
                format!("{p:.1e} %")
            } else {
                format!("{p:.3} %")
            }
        }
        _ => NO_VALUE.into(),
    }
}

/// As [`fixed`], without the sign of a value that rounds to zero ("0.00",
/// not "-0.00").
pub fn fixed_unsigned_zero(v: f64, prec: usize) -> String {
    let s = fixed(v, prec);
    match s.strip_prefix('-') {
        Some(rest) if rest.chars().all(|c| c == '0' || c == '.') => rest.to_string(),
        _ => s,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fixed_decimals_and_a_dash_for_no_value() {
        assert_eq!(fixed(1.23456, 2), "1.23");
        assert_eq!(fixed(-0.001, 2), "-0.00");
        assert_eq!(fixed(f64::NAN, 2), "–");
        assert_eq!(fixed(f64::INFINITY, 1), "–");
        assert_eq!(fixed_unsigned_zero(-0.001, 2), "0.00");
        assert_eq!(fixed_unsigned_zero(-0.5, 2), "-0.50");
        assert_eq!(fixed_unsigned_zero(f64::NAN, 2), "–");
    }

    #[test]
    fn significant_digits_scientific_and_percent() {
        assert_eq!(sig3(0.012345), "0.0123");
        assert_eq!(sig3(123.45), "123");
        assert_eq!(sig3(1.5), "1.50");
        assert_eq!(sig3(0.0), "0");
        assert_eq!(sig3(123456.0), "1.23e5");
        assert_eq!(sig3(f64::NAN), NO_VALUE);
        assert_eq!(sci3(0.000123456), "1.23e-4");
        assert_eq!(sci3(f64::INFINITY), NO_VALUE);
        assert_eq!(fixed_or_sci(Some(0.5), 3), "0.500");
        assert_eq!(fixed_or_sci(Some(2.5e-4), 2), "2.50e-4");
        assert_eq!(fixed_or_sci(None, 2), NO_VALUE);
        assert_eq!(percent(Some(0.01234)), "1.234 %");
        assert_eq!(percent(Some(2e-5)), "2.0e-3 %");
        assert_eq!(percent(Some(f64::NAN)), NO_VALUE);
    }
}
