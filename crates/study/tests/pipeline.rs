//! The whole pipeline (study file -> cases -> runs -> case folders ->
//! metrics -> results.csv/.parquet -> figures -> README) on a synthetic
//! solver whose error is known: its front is the reference curve plus an
//! error of C dr^2, so the study must find an observed order near 2.

use isph_solver::{
    Observer, ParticleKind, RunFault, RunOutput, RunSettings, Sample, Scene, SceneError, Snapshot,
};
use isph_study::runner::Outcome;
use isph_study::StudyOptions;

mod common;
use std::path::PathBuf;

/// Koshizuka & Oka's front points, as a piecewise-linear Z(T).
fn ko_front(t_dimless: f64) -> f64 {
    let t = [0.0, 0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719, 3.096];
    let z = [1.0, 1.111, 1.252, 1.505, 1.892, 2.241, 2.615, 3.003, 3.624];
    if t_dimless >= t[8] {
        return z[8] + (t_dimless - t[8]) * 1.6;
    }
    let k = t.partition_point(|x| *x <= t_dimless).max(1);
    z[k - 1] + (t_dimless - t[k - 1]) / (t[k] - t[k - 1]) * (z[k] - z[k - 1])
}

fn synthetic(
    scene: &Scene,
    s: &RunSettings,
    obs: &mut dyn Observer,
) -> Result<RunOutput, Vec<SceneError>> {
    if s.kernel == isph_solver::KernelKind::Quintic && s.spacing_m > 0.0075 {
        panic!("synthetic blow-up");
    }
    let l = scene.column.width_m;
    let g = scene.fluid.gravity_m_s2;
    let end = s.end_time_s.unwrap_or(scene.end_time_s);
    let dt = scene.probes.sample_interval_s;
    let n = (end / dt).round() as usize;
    let err = 2.0e3 * s.spacing_m * s.spacing_m; // relative error ~ dr^2
    let names = scene.probe_names();
    let mut samples = Vec::new();
    let mut steps = Vec::new();
    let fault_at = if s.kernel == isph_solver::KernelKind::Beta && s.spacing_m > 0.0075 {
        Some(n / 2)
    } else {
        None
    };
    // The sample grid plus Koshizuka & Oka's times, so that interpolation
    // at the reference points is exact.
    let ko_t = [0.0, 0.381, 0.769, 1.153, 1.537, 1.935, 2.323, 2.719, 3.096];
    let mut times: Vec<f64> = (0..=n).map(|k| k as f64 * dt).collect();
    times.extend(
        ko_t.iter()
            .map(|tt| tt / (2.0 * g / l).sqrt())
            .filter(|t| *t <= end),
    );
    times.sort_by(f64::total_cmp);
    times.dedup();
    for (k, &t) in times.iter().enumerate() {
        if fault_at.is_some_and(|f| t > f as f64 * dt) {
            break;
        }
        let big_t = t * (2.0 * g / l).sqrt();
        let front = (ko_front(big_t) * (1.0 - err) * l).min(scene.tank.length_m);
        let values = names
            .iter()
            .map(|p| match p.as_str() {
                "front_x_m" => front,
                "left_wall_height_m" => 2.0 * l * (1.0 - 0.15 * big_t).max(0.1) * (1.0 + err),
                p if p.starts_with("gauge") => 0.02 * (1.0 + (big_t - 3.0).tanh()) * (1.0 + err),
                _ => 1000.0 * g * 0.01,
            })
            .collect();
        let sample = Sample { t_s: t, values };
        obs.on_sample(&sample);
        samples.push(sample);
        let rec = common::step(k, t, dt);
        obs.on_step(&rec, end);
        steps.push(rec);
        if scene
            .snapshots
            .times_s
            .iter()
            .any(|ts| (ts - t).abs() < dt / 2.0)
        {
            let m = 50;
            let mut snap = Snapshot {
                t_s: t,
                ..Default::default()
            };
            for i in 0..m {
                snap.id.push(i as u32);
                snap.kind.push(if i < 40 {
                    ParticleKind::Fluid
                } else {
                    ParticleKind::Wall
                });
                snap.x.push(front * i as f64 / m as f64);
                snap.y.push(0.01 * (i % 5) as f64);
                snap.vx.push(0.0);
                snap.vy.push(0.0);
                snap.pressure.push(100.0 * (i % 5) as f64);
                snap.density.push(1000.0);
                snap.free_surface.push(false);
            }
            obs.on_snapshot(&snap);
        }
    }
    let t_reached = samples.last().map(|s| s.t_s).unwrap_or(0.0);
    Ok(RunOutput {
        probe_names: names,
        summary: common::summary(scene, s, steps.len(), dt, t_reached),
        fault: fault_at.map(|_| RunFault {
            step: steps.len(),
            t_s: t_reached,
            particle: Some(7),
            cause: "synthetic NaN".into(),
        }),
        samples,
        steps,
    })
}

fn setup(tag: &str) -> PathBuf {
    common::synthetic_study(&format!("isph-study-pipeline-{tag}"), "convergence")
}

#[test]
fn synthetic_study_end_to_end() {
    let root = setup("e2e");
    let opts = common::options(&root);
    let out = isph_study::run_study_with(&opts, &synthetic).unwrap();
    assert_eq!(out.planned, 24);
    // quintic at 0.008 panics (failed, no folder); beta at 0.008 faults (kept)
    let failed: Vec<_> = out
        .cases
        .iter()
        .filter(|c| matches!(c.outcome, Outcome::Failed(_)))
        .collect();
    assert_eq!(failed.len(), 2, "{failed:?}");
    assert!(matches!(&failed[0].outcome, Outcome::Failed(m) if m.contains("synthetic blow-up")));
    let faults = out
        .cases
        .iter()
        .filter(|c| matches!(&c.outcome, Outcome::Ran { fault: Some(_), .. }))
        .count();
    assert_eq!(faults, 2);
    let dir = root.join("reports/synthetic");
    for f in [
        "README.md",
        "results.csv",
        "results.parquet",
        "figures/front_exp1.png",
        "figures/heights_exp1.png",
        "figures/kernels_exp2.png",
        "figures/error_bars_exp1.png",
        "figures/time_vs_error.png",
        "figures/snapshots_exp1.png",
    ] {
        let p = dir.join(f);
        assert!(
            p.is_file() && std::fs::metadata(&p).unwrap().len() > 1000,
            "{} missing or tiny",
            p.display()
        );
    }
    // the front error of the cubic runs against K&O: the synthetic model is
    // K&O's curve times (1 - 2e3 dr^2), so MRE = 2e3 dr^2 (as %) exactly: the
    // synthetic solver samples at the reference times too.
    let row = out
        .rows
        .iter()
        .find(|r| {
            r.experiment == "exp1"
                && r.kernel == "cubic"
                && r.spacing_m == 0.006
                && r.reference == "koshizuka_oka_exp"
        })
        .unwrap();
    // 8 of the 9 points: (T = 0, Z = 1) is fixed by the initial condition
    // and left out
    assert_eq!(row.n_points, 8);
    assert!(
        (row.mre_pct - 2.0e3 * 0.006 * 0.006 * 100.0).abs() < 1e-6,
        "{row:?}"
    );
    // no published reference for the gauges: a row with no metrics
    let g = out
        .rows
        .iter()
        .find(|r| r.probe == "gauge_x0.300_height_m" && r.kernel == "cubic")
        .unwrap();
    assert_eq!(g.reference, "none");
    assert!(g.mre_pct.is_nan() && g.model_max > 0.0);
    let readme = std::fs::read_to_string(dir.join("README.md")).unwrap();
    for s in [
        "## Table 1",
        "## Table 2",
        "## Table 3",
        "## Table 4",
        "## Table 5",
        "## Convergence",
        "no published reference",
        "our interpretation",
        "synthetic blow-up",
        "synthetic NaN",
        "(15.13)",
        "Koshizuka & Oka (1996) NSE 123:421",
        // the initial-condition rule, the point it drops and the points used
        "Reference points that the initial condition fixes are left out",
        "`koshizuka_oka_exp` drops (T = 0, Z = 1)",
        ", n = 8",
    ] {
        assert!(readme.contains(s), "README lacks {s:?}");
    }
    // observed order 2 of the synthetic error, from the GCI of the cubic front MRE
    let ec = readme
        .lines()
        .find(|l| {
            l.starts_with("| exp1 | default | cubic | front_x_m | koshizuka_oka_exp | mre_pct")
        })
        .expect("convergence row");
    let cells: Vec<&str> = ec.split('|').map(str::trim).collect();
    assert_eq!(cells[10], "2.00", "order from the three finest: {ec}");
    assert_eq!(cells[11], "2.00", "order from the three coarsest: {ec}");
    assert_eq!(cells[12], "0.00", "Richardson: E -> 0 as dr -> 0: {ec}");
    // results.csv: one row per (experiment, kernel, spacing, probe, reference)
    let csv = std::fs::read_to_string(dir.join("results.csv")).unwrap();
    assert_eq!(csv.lines().count() - 1, out.rows.len());
    // a re-run reuses every finished case and retries the failed ones
    let again = isph_study::run_study_with(&opts, &synthetic).unwrap();
    assert_eq!(
        again
            .cases
            .iter()
            .filter(|c| c.outcome == Outcome::Cached)
            .count(),
        22
    );
    // shard 1/2 with --force recomputes half the cases
    let o2 = StudyOptions {
        force: true,
        shard: Some((1, 2)),
        ..opts.clone()
    };
    let third = isph_study::run_study_with(&o2, &synthetic).unwrap();
    assert_eq!(third.cases.len(), 12);
    assert!(third.cases.iter().all(|c| c.outcome != Outcome::Cached));
    // no temporary folder is left behind
    let tmp = std::fs::read_dir(root.join("reports/cases"))
        .unwrap()
        .flatten()
        .filter(|e| {
            e.file_name().to_string_lossy().ends_with(".partial")
                || e.file_name().to_string_lossy().ends_with(".old")
        })
        .count();
    assert_eq!(tmp, 0);
    // Case folders kept in the study's own `cases/` (before reports/cases/
    // was shared) are moved there, not computed again: move every one back
    // (as an older checkout has them), and a re-run computes nothing.
    let shared = root.join("reports/cases");
    let own = dir.join("cases");
    std::fs::create_dir_all(&own).unwrap();
    let mut moved = 0;
    for e in std::fs::read_dir(&shared).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if !name.contains('.') {
            std::fs::rename(e.path(), own.join(&name)).unwrap();
            moved += 1;
        }
    }
    assert_eq!(moved, 22);
    let fourth = isph_study::run_study_with(&opts, &synthetic).unwrap();
    let cached = fourth
        .cases
        .iter()
        .filter(|c| c.outcome == Outcome::Cached)
        .count();
    assert_eq!(cached, 22, "the study's own case folders were not adopted");
    assert!(!own.exists(), "the emptied study folder `cases/` stays");
    // The quick run plans a subset of the same cases: it reads their folders.
    let quick = StudyOptions {
        quick: true,
        ..opts.clone()
    };
    let q = isph_study::run_study_with(&quick, &synthetic).unwrap();
    assert!(q.planned > 0 && q.planned < 24, "{}", q.planned);
    assert!(
        q.cases
            .iter()
            .all(|c| !matches!(c.outcome, Outcome::Ran { .. })),
        "the quick run recomputed a case of the full one: {:?}",
        q.cases
    );
    // ISPH_STUDY_KEEP=1 keeps the synthetic report for a look.
    if std::env::var_os("ISPH_STUDY_KEEP").is_none() {
        std::fs::remove_dir_all(&root).unwrap();
    } else {
        eprintln!("kept {}", root.display());
    }
}

#[test]
fn a_bad_study_fails_before_any_case_runs() {
    let root = setup("bad");
    let p = root.join("studies/synthetic.toml");
    let text = std::fs::read_to_string(&p).unwrap().replace(
        "kernels = [\"cubic\", \"beta\", \"quintic\"]",
        "kernels = [\"cubic\", \"betta\"]",
    );
    std::fs::write(&p, text).unwrap();
    let opts = StudyOptions {
        root: root.clone(),
        name: "synthetic".into(),
        quick: true,
        force: false,
        shard: None,
        jobs: 1,
        progress: false,
        run_cases: true,
        write_report: true,
        threads: None,
    };
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let counting = |s: &Scene, r: &RunSettings, o: &mut dyn Observer| {
        ran.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        synthetic(s, r, o)
    };
    let err = isph_study::run_study_with(&opts, &counting)
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("synthetic.toml:") && err.contains("kernels[1]") && err.contains("betta"),
        "{err}"
    );
    assert_eq!(ran.load(std::sync::atomic::Ordering::SeqCst), 0);
    assert!(!root.join("reports/synthetic-quick").exists());
    let err = isph_study::run_study_with(
        &StudyOptions {
            name: "nope".into(),
            ..opts
        },
        &counting,
    )
    .unwrap_err()
    .to_string();
    assert!(
        err.contains("no such study 'nope'") && err.contains("synthetic"),
        "{err}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// Shards run as Slurm array tasks do (`--no-report`: cases only), then the
/// report job (`--report-only`: no case runs) lists the cases no shard
/// finished, and once the missing shard has run, none.
#[test]
fn shards_without_report_then_report_only_lists_unfinished_cases() {
    let root = setup("report-only");
    let ran = std::sync::atomic::AtomicUsize::new(0);
    let counting = |s: &Scene, r: &RunSettings, o: &mut dyn Observer| {
        ran.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
        synthetic(s, r, o)
    };
    let base = StudyOptions {
        quick: true,
        jobs: 2,
        progress: false,
        ..StudyOptions::new(&root, "synthetic")
    };
    let dir = root.join("reports/synthetic-quick");
    // shard 1/2, no report
    let task = StudyOptions {
        shard: Some((1, 2)),
        write_report: false,
        ..base.clone()
    };
    let o = isph_study::run_study_with(&task, &counting).unwrap();
    assert!(o.report.is_none());
    assert!(!dir.join("README.md").exists() && !dir.join("results.csv").exists());
    let first = ran.load(std::sync::atomic::Ordering::SeqCst);
    assert_eq!(first, o.planned / 2, "shard 1/2 ran half the cases");
    // the report job: no case runs; the other shard's cases are listed
    let report = StudyOptions {
        run_cases: false,
        ..base.clone()
    };
    let r = isph_study::run_study_with(&report, &counting).unwrap();
    assert_eq!(ran.load(std::sync::atomic::Ordering::SeqCst), first);
    assert!(r.cases.is_empty());
    let md = std::fs::read_to_string(r.report.unwrap()).unwrap();
    let listed = md
        .split("## Cases not finished")
        .nth(1)
        .unwrap_or_else(|| panic!("no 'Cases not finished' section:\n{md}"))
        .lines()
        .skip_while(|l| !l.starts_with("- `"))
        .take_while(|l| l.starts_with("- `"))
        .count();
    // the synthetic solver panics on quintic at 0.008 (no folder): such a
    // case of shard 1 is missing too
    let failed_in_first = o
        .cases
        .iter()
        .filter(|c| matches!(c.outcome, Outcome::Failed(_)))
        .count();
    let missing = o.planned - (first - failed_in_first);
    assert_eq!(listed, missing, "{md}");
    assert!(
        md.contains(&format!(
            "{missing} of {} planned cases have no case folder",
            o.planned
        )),
        "{md}"
    );
    assert!(md.contains("no run finished it"), "{md}");
    // shard 2 runs; now only the two panicking cases are missing
    let task2 = StudyOptions {
        shard: Some((2, 2)),
        write_report: false,
        ..base.clone()
    };
    isph_study::run_study_with(&task2, &counting).unwrap();
    assert_eq!(
        ran.load(std::sync::atomic::Ordering::SeqCst),
        o.planned,
        "every case ran exactly once over the two shards"
    );
    let r = isph_study::run_study_with(&report, &counting).unwrap();
    let md = std::fs::read_to_string(r.report.unwrap()).unwrap();
    let rest = md
        .split("## Cases not finished")
        .nth(1)
        .unwrap_or_else(|| panic!("no 'Cases not finished' section:\n{md}"));
    let listed: Vec<&str> = rest
        .lines()
        .skip_while(|l| !l.starts_with("- `"))
        .take_while(|l| l.starts_with("- `"))
        .collect();
    assert_eq!(listed.len(), 2, "{listed:?}");
    assert!(
        listed.iter().all(|l| l.contains("quintic dr=0.008")),
        "{listed:?}"
    );
    std::fs::remove_dir_all(&root).unwrap();
}
