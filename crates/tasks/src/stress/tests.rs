//! Unit tests of the stress task's measures and report.

use super::*;

#[test]
fn noise_of_a_smooth_ramp_is_zero_and_of_alternation_is_its_amplitude() {
    let ramp: Vec<f64> = (0..50).map(|k| 3.0 * k as f64).collect();
    assert!(noise_rms(&ramp, 4) < 1e-9);
    let alt: Vec<f64> = (0..50)
        .map(|k| 100.0 + if k % 2 == 0 { 1.0 } else { -1.0 })
        .collect();
    // About the 9-point average (which is +-1/9), the residual is 8/9.
    let n = noise_rms(&alt, 4);
    assert!((n - 8.0 / 9.0).abs() < 1e-9, "{n}");
}

#[test]
fn local_rise_is_seen_below_the_initial_energy() {
    // Falls from 10 to 8, rises to 9: growth over E0 is -10 %, the rise 10 %.
    let e = vec![
        (0.0, 0.0, 10.0, 0.0),
        (1.0, 0.0, 8.0, 0.0),
        (2.0, 1.0, 8.0, 0.0),
    ];
    assert!((max_growth(&e) + 0.1).abs() < 1e-12);
    assert!((max_rise(&e) - 0.1).abs() < 1e-12);
}

#[test]
fn energy_growth_counts_removed_water() {
    // KE + PE falls by 2, the removed water carries 2: no loss, no growth.
    let e = vec![
        (0.0, 0.0, 10.0, 0.0),
        (1.0, 1.0, 7.0, 2.0),
        (2.0, 0.5, 7.6, 2.0),
    ];
    let g = max_growth(&e);
    assert!((g - 0.01).abs() < 1e-12, "{g}");
}

#[test]
fn front_deviation_ignores_the_wall_and_penalises_early_stops() {
    let r: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 0.1 * k as f64)).collect();
    let mut a = r.clone();
    a[3].1 += 0.05;
    a[9].1 += 1.0; // the reference is at the wall there: ignored
    assert!((front_deviation(&a, &r, 0.9, 0.01) - 0.05).abs() < 1e-12);
    assert!(front_deviation(&a[..5], &r, 0.9, 0.01).is_infinite());
}

#[test]
fn utc_date_is_formatted() {
    let s = utc_now();
    assert_eq!(s.len(), "2026-01-01 00:00 UTC".len(), "{s}");
    assert!(s.starts_with("20"), "{s}");
}
