//! UTC dates without a date library (Howard Hinnant's civil_from_days).

use std::time::{SystemTime, UNIX_EPOCH};

/// Seconds since 1970-01-01 UTC, now.
pub fn now_s() -> u64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .unwrap_or_default()
        .as_secs()
}

/// (year, month, day, hour, minute, second) of seconds since 1970 (UTC).
pub fn civil(unix_s: u64) -> (i64, i64, i64, u64, u64, u64) {
    let days = (unix_s / 86_400) as i64;
    let secs = unix_s % 86_400;
    let z = days + 719_468;
    let era = z.div_euclid(146_097);
    let doe = z - era * 146_097;
    let yoe = (doe - doe / 1460 + doe / 36_524 - doe / 146_096) / 365;
    let doy = doe - (365 * yoe + yoe / 4 - yoe / 100);
    let mp = (5 * doy + 2) / 153;
    let d = doy - (153 * mp + 2) / 5 + 1;
    let m = if mp < 10 { mp + 3 } else { mp - 9 };
    let y = yoe + era * 400 + i64::from(m <= 2);
    (y, m, d, secs / 3600, (secs / 60) % 60, secs % 60)
}

/// `YYYY-MM-DD HH:MM:SS` of seconds since 1970 (UTC).
pub fn utc(unix_s: u64) -> String {
    let (y, m, d, hh, mm, ss) = civil(unix_s);
    format!("{y:04}-{m:02}-{d:02} {hh:02}:{mm:02}:{ss:02}")
}

/// `YYYY-MM-DD HH:MM:SS UTC`, now.
pub fn utc_now() -> String {
    format!("{} UTC", utc(now_s()))
}

/// `YYYY-MM-DD HH:MM UTC`, now (to the minute).
pub fn utc_now_minutes() -> String {
    let (y, m, d, hh, mm, _) = civil(now_s());
    format!("{y:04}-{m:02}-{d:02} {hh:02}:{mm:02} UTC")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn utc_dates() {
        assert_eq!(utc(0), "1970-01-01 00:00:00");
        assert_eq!(utc(951_782_400), "2000-02-29 00:00:00");
        assert_eq!(utc(1_781_222_401), "2026-06-12 00:00:01");
        let s = utc_now_minutes();
        assert_eq!(s.len(), "2026-01-01 00:00 UTC".len(), "{s}");
        assert!(s.starts_with("20") && s.ends_with(" UTC"), "{s}");
        assert!(utc_now().ends_with(" UTC"));
    }
}
