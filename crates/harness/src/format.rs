//! Numbers in report tables, one way for every report: a fixed number of
//! decimals, "–" where there is no finite value.

/// `v` with `prec` decimals; "–" for NaN or an infinity.
pub fn fixed(v: f64, prec: usize) -> String {
    if v.is_finite() {
        format!("{v:.prec$}")
    } else {
        "–".into()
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
}
