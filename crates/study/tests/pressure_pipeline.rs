//! The pressure pipeline end to end (validation study file -> cases ->
//! pressure measures -> results.csv -> report) on a synthetic solver whose
//! wall pressure is known: zero, a linear rise over 0.02 t sqrt(g/H) to
//! 2.8 rho g H, a linear fall over 0.48 to a plateau of 0.6 + 100 dr^2 (dr
//! in m) rho g H; the rise starts at t sqrt(g/H) = 2.4 + 10 dr. So the
//! measures have known values and the plateau mean converges at order 2.

use isph_solver::{Observer, RunOutput, RunSettings, Sample, Scene, SceneError};

mod common;

fn start(dr: f64) -> f64 {
    2.4 + 10.0 * dr
}

/// The synthetic signal in p / (rho g H) against t sqrt(g/H).
fn signal(ts: f64, dr: f64) -> f64 {
    let s = start(dr);
    let plateau = 0.6 + 100.0 * dr * dr;
    if ts < s {
        0.0
    } else if ts < s + 0.02 {
        2.8 * (ts - s) / 0.02
    } else if ts < s + 0.5 {
        2.8 + (plateau - 2.8) * (ts - s - 0.02) / 0.48
    } else {
        plateau
    }
}

fn synthetic(
    scene: &Scene,
    s: &RunSettings,
    obs: &mut dyn Observer,
) -> Result<RunOutput, Vec<SceneError>> {
    let g = scene.fluid.gravity_m_s2;
    let h = scene.column.height_m;
    let rho_g_h = scene.fluid.density_kg_m3 * g * h;
    let k = (g / h).sqrt();
    let end = s.end_time_s.unwrap_or(scene.end_time_s);
    let dt = scene.probes.sample_interval_s;
    let n = (end / dt).round() as usize;
    let names = scene.probe_names();
    // The sample grid plus the start and the top of the rise, so that the
    // raw peak is sampled exactly.
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    times.push(start(s.spacing_m) / k);
    times.push((start(s.spacing_m) + 0.02) / k);
    times.sort_by(f64::total_cmp);
    let mut samples = Vec::new();
    let mut steps = Vec::new();
    for (i, &t) in times.iter().enumerate() {
        let values = names
            .iter()
            .map(|p| {
                if p.ends_with("_pa") {
                    signal(t * k, s.spacing_m) * rho_g_h
                } else {
                    0.6
                }
            })
            .collect();
        let sample = Sample { t_s: t, values };
        obs.on_sample(&sample);
        samples.push(sample);
        let rec = common::step(i, t, dt);
        obs.on_step(&rec, end);
        steps.push(rec);
    }
    let t_reached = samples.last().map(|s| s.t_s).unwrap_or(0.0);
    Ok(RunOutput {
        probe_names: names,
        summary: common::summary(scene, s, steps.len(), dt, t_reached),
        fault: None,
        samples,
        steps,
    })
}

#[test]
fn synthetic_pressure_study_end_to_end() {
    let root = common::synthetic_study("isph-study-pressure", "validation");
    let opts = common::options(&root);
    let out = isph_study::run_study_with(&opts, &synthetic).unwrap();
    assert_eq!(out.planned, 6);
    let row = |kernel: &str, dr: f64| {
        out.rows
            .iter()
            .find(|r| r.kernel == kernel && r.spacing_m == dr && r.reference == "lobovsky_sensor1")
            .unwrap()
    };
    for dr in [0.003, 0.004, 0.006] {
        let r = row("cubic", dr);
        let (m, reference) = r.pressure.unwrap();
        // arrival: 0.5 of 2.8 over a rise of 0.02 after the start
        let arrival = start(dr) + 0.5 / 2.8 * 0.02;
        assert!((m.arrival_t - arrival).abs() < 1e-9, "{dr}: {m:?}");
        assert!((m.peak_raw - 2.8).abs() < 1e-9, "{dr}: {m:?}");
        assert!(
            (m.peak_raw_t - (start(dr) + 0.02)).abs() < 1e-9,
            "{dr}: {m:?}"
        );
        let plateau = 0.6 + 100.0 * dr * dr;
        assert!((m.plateau_mean - plateau).abs() < 1e-9, "{dr}: {m:?}");
        assert!(m.peak_filtered < m.peak_raw && m.peak_filtered > plateau);
        assert!(r.mre_pct.is_nan(), "no MRE for a pressure signal");
        assert!(r.nrmse_pct.is_finite() && r.n_points == 61);
        // the reference's own first peak, read off the file: 2.843 at 2.450
        assert_eq!((reference.peak_raw, reference.peak_raw_t), (2.843, 2.45));
        // its arrival: between (2.427, 0.364) and (2.435, 1.612)
        let ra = 2.427 + (0.5 - 0.364) / (1.612 - 0.364) * 0.008;
        assert!((reference.arrival_t - ra).abs() < 1e-9, "{reference:?}");
    }
    let dir = root.join("reports/synthetic");
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    let header = csv.lines().next().unwrap();
    for c in [
        "p_arrival",
        "p_peak_filtered_t",
        "p_noise_rms",
        "ref_p_plateau_mean",
    ] {
        assert!(
            header.split(',').any(|h| h == c),
            "{c} missing from {header}"
        );
    }
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for s in [
        "## Wall pressure",
        "| **measured** (`lobovsky_sensor1`) | – | – | – | **2.428** | **2.843** (2.450)",
        "The **MRE is not given**",
        "Does the peak pressure converge under refinement?",
    ] {
        assert!(readme.contains(s), "README lacks {s:?}");
    }
    // the plateau mean 0.6 + 100 dr^2: order 2, Richardson value 0.6
    let line = readme
        .lines()
        .find(|l| l.starts_with("| as in the scene | cubic | plateau mean |"))
        .expect("plateau convergence row");
    let cells: Vec<&str> = line.split('|').map(str::trim).collect();
    assert_eq!(cells[6], "2.00", "{line}");
    assert_eq!(cells[7], "0.600", "{line}");
    // the raw peak is the same at every spacing: no order, and said so
    assert!(
        readme.contains("the first peak, raw (0.006: 2.800, 0.004: 2.800, 0.003: 2.800; measured 2.843) is the same at the three finest spacings"),
        "{readme}"
    );
    for k in ["cubic", "wendland"] {
        let p = dir.join(format!(
            "figures/pressure_lobovsky_lobovsky_sensor1_{k}.png"
        ));
        assert!(p.is_file() && std::fs::metadata(&p).unwrap().len() > 1000);
    }
    // ISPH_KEEP_TEST_OUTPUT=1 keeps the synthetic report to look at.
    if std::env::var_os("ISPH_KEEP_TEST_OUTPUT").is_none() {
        std::fs::remove_dir_all(&root).unwrap();
    }
}
