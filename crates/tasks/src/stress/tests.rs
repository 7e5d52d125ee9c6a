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

/// One job as the pin below records it: section, label, spacing, end time,
/// snapshot interval, swept value, disorder measured, scene file, scene
/// read, case hash.
type Pinned = (
    Section,
    &'static str,
    f64,
    Option<f64>,
    Option<f64>,
    Option<(&'static str, f64)>,
    bool,
    Option<&'static str>,
    bool,
    u64,
);

/// A job as `Pinned` (its Debug text: a `String` prints as a `&str`).
fn pinned(j: &Job) -> String {
    format!(
        "{:?}",
        (
            j.section,
            &j.label,
            j.settings.spacing_m,
            j.settings.end_time_s,
            j.snapshot_interval,
            &j.param,
            j.disorder,
            j.file
                .as_ref()
                .map(|f| f.file_name().unwrap().to_string_lossy().to_string()),
            j.scene.is_ok(),
            case_hash(j),
        )
    )
}

/// The paper preset's jobs of the previous hard-coded plan (`Plan::new`
/// and `jobs()` in plan.rs before the plan moved to studies/stress.toml),
/// computed by that code: the case hashes cover the scene after every
/// override (a scene file edit changes them). Hashes re-pinned when
/// `numerics.shifting_max_dr` became optional (unset: the shift kind's own
/// cap), which left it out of the serialised scenes; every other field is
/// the old plan's.
const OLD_FULL: &[Pinned] = &[
    (
        Section::Hydro,
        "still water",
        0.004,
        Some(10.0),
        Some(0.1),
        None,
        true,
        None,
        true,
        0xea99280fa79a9d9e,
    ),
    (
        Section::Long,
        "experiment 1 to the end",
        0.006,
        Some(5.0),
        Some(0.005),
        None,
        false,
        None,
        true,
        0x9338a3656212dff4,
    ),
    (
        Section::Energy,
        "closed tank (walls 0.6 m)",
        0.006,
        Some(2.0),
        Some(0.005),
        None,
        false,
        None,
        true,
        0x9ae7bbbba5b93777,
    ),
    (
        Section::Cfl,
        "cfl 0.05",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.05)),
        false,
        None,
        true,
        0x7b6af71f1f52d8f,
    ),
    (
        Section::Cfl,
        "cfl 0.1",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.1)),
        false,
        None,
        true,
        0x72fcaf4efb7d40ad,
    ),
    (
        Section::Cfl,
        "cfl 0.2",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.2)),
        false,
        None,
        true,
        0xd0ba300377191e86,
    ),
    (
        Section::Cfl,
        "cfl 0.3",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.3)),
        false,
        None,
        true,
        0x98640ccedc11953,
    ),
    (
        Section::Cfl,
        "cfl 0.4",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.4)),
        false,
        None,
        true,
        0x198ec48a0d66dc14,
    ),
    (
        Section::Cfl,
        "cfl 0.5",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.5)),
        false,
        None,
        true,
        0x662d436d1d23af99,
    ),
    (
        Section::Cfl,
        "cfl 0.6",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.6)),
        false,
        None,
        true,
        0xdb56ed7efc5516c2,
    ),
    (
        Section::Cfl,
        "cfl 0.8",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 0.8)),
        false,
        None,
        true,
        0x3627f9f374305390,
    ),
    (
        Section::Cfl,
        "cfl 1",
        0.006,
        Some(1.0),
        Some(0.005),
        Some(("cfl", 1.0)),
        false,
        None,
        true,
        0x54ead89b43d87911,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.01",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.01)),
        false,
        None,
        true,
        0x10b2b50e2ccfddb6,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.001",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.001)),
        false,
        None,
        true,
        0x1de2c5e1f2294a22,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.0001",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.0001)),
        false,
        None,
        true,
        0xff050f052f8326c6,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.000001",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 1e-6)),
        false,
        None,
        true,
        0xa558f9120e0c822,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.00000001",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 1e-8)),
        false,
        None,
        true,
        0xa8823d286726bcdc,
    ),
    (
        Section::Sweep,
        "numerics.free_surface_beta = 0.9",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.9)),
        false,
        None,
        true,
        0xd4924e479b4e7590,
    ),
    (
        Section::Sweep,
        "numerics.free_surface_beta = 0.95",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.95)),
        false,
        None,
        true,
        0xd0312536513cda99,
    ),
    (
        Section::Sweep,
        "numerics.free_surface_beta = 0.99",
        0.006,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.99)),
        false,
        None,
        true,
        0x5a50ba75449af905,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.01",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.01)),
        false,
        None,
        true,
        0x6d17b0e2fa48beed,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.001",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.001)),
        false,
        None,
        true,
        0x9159feffadb0f1cb,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.0001",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 0.0001)),
        false,
        None,
        true,
        0xc5d212d9a621d4a5,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.000001",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 1e-6)),
        false,
        None,
        true,
        0x6445f2000643bec9,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.00000001",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.ppe_tolerance", 1e-8)),
        false,
        None,
        true,
        0x66cd6749406115cb,
    ),
    (
        Section::HydroSweep,
        "numerics.free_surface_beta = 0.9",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.9)),
        false,
        None,
        true,
        0xb6b1c16da4610219,
    ),
    (
        Section::HydroSweep,
        "numerics.free_surface_beta = 0.95",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.95)),
        false,
        None,
        true,
        0x763872c717db55de,
    ),
    (
        Section::HydroSweep,
        "numerics.free_surface_beta = 0.99",
        0.004,
        Some(1.0),
        None,
        Some(("numerics.free_surface_beta", 0.99)),
        false,
        None,
        true,
        0xf4d68ec7d438b172,
    ),
    (
        Section::Harder,
        "tall_column",
        0.006,
        Some(1.0),
        Some(0.005),
        None,
        false,
        Some("tall_column.toml"),
        true,
        0x7810606c3f338d5f,
    ),
    (
        Section::Harder,
        "fast_gate",
        0.006,
        Some(0.8),
        Some(0.005),
        None,
        false,
        Some("fast_gate.toml"),
        true,
        0xe134f04a9b95704f,
    ),
    (
        Section::Harder,
        "obstacle",
        0.006,
        Some(1.0),
        Some(0.005),
        None,
        false,
        Some("obstacle.toml"),
        true,
        0x3410b06506965c36,
    ),
    (
        Section::Harder,
        "fine_column",
        0.00075,
        Some(0.1),
        Some(0.005),
        None,
        false,
        Some("fine_column.toml"),
        true,
        0x2130dd40ac693da0,
    ),
];

/// The same for `--quick`.
const OLD_QUICK: &[Pinned] = &[
    (
        Section::Hydro,
        "still water",
        0.004,
        Some(1.0),
        Some(0.05),
        None,
        true,
        None,
        true,
        0x57435ef8bf992c3c,
    ),
    (
        Section::Long,
        "experiment 1 to the end",
        0.006,
        Some(1.0),
        Some(0.005),
        None,
        false,
        None,
        true,
        0xf8b5916509f050a0,
    ),
    (
        Section::Energy,
        "closed tank (walls 0.6 m)",
        0.006,
        Some(0.5),
        Some(0.005),
        None,
        false,
        None,
        true,
        0x2b4a2b944ca8b9e8,
    ),
    (
        Section::Cfl,
        "cfl 0.05",
        0.006,
        Some(0.35),
        Some(0.005),
        Some(("cfl", 0.05)),
        false,
        None,
        true,
        0x1a8a493cb3c7e860,
    ),
    (
        Section::Cfl,
        "cfl 0.2",
        0.006,
        Some(0.35),
        Some(0.005),
        Some(("cfl", 0.2)),
        false,
        None,
        true,
        0x192419af71ad765f,
    ),
    (
        Section::Cfl,
        "cfl 0.5",
        0.006,
        Some(0.35),
        Some(0.005),
        Some(("cfl", 0.5)),
        false,
        None,
        true,
        0xe125f874b6a43e82,
    ),
    (
        Section::Cfl,
        "cfl 1",
        0.006,
        Some(0.35),
        Some(0.005),
        Some(("cfl", 1.0)),
        false,
        None,
        true,
        0x4250a7d020d7c20a,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.001",
        0.006,
        Some(0.4),
        None,
        Some(("numerics.ppe_tolerance", 0.001)),
        false,
        None,
        true,
        0x78565e44363ad979,
    ),
    (
        Section::Sweep,
        "numerics.ppe_tolerance = 0.000001",
        0.006,
        Some(0.4),
        None,
        Some(("numerics.ppe_tolerance", 1e-6)),
        false,
        None,
        true,
        0x64c927f364f25779,
    ),
    (
        Section::Sweep,
        "numerics.free_surface_beta = 0.95",
        0.006,
        Some(0.4),
        None,
        Some(("numerics.free_surface_beta", 0.95)),
        false,
        None,
        true,
        0xf5f4936c65a5eb6a,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.001",
        0.004,
        Some(0.5),
        None,
        Some(("numerics.ppe_tolerance", 0.001)),
        false,
        None,
        true,
        0x3d892107af0c34a3,
    ),
    (
        Section::HydroSweep,
        "numerics.ppe_tolerance = 0.000001",
        0.004,
        Some(0.5),
        None,
        Some(("numerics.ppe_tolerance", 1e-6)),
        false,
        None,
        true,
        0x8fa8a5d2b920c929,
    ),
    (
        Section::HydroSweep,
        "numerics.free_surface_beta = 0.95",
        0.004,
        Some(0.5),
        None,
        Some(("numerics.free_surface_beta", 0.95)),
        false,
        None,
        true,
        0x4581c74a9abadc7e,
    ),
    (
        Section::Harder,
        "tall_column",
        0.006,
        Some(0.2),
        Some(0.005),
        None,
        false,
        Some("tall_column.toml"),
        true,
        0xe99f5bcded836ca0,
    ),
    (
        Section::Harder,
        "fast_gate",
        0.006,
        Some(0.2),
        Some(0.005),
        None,
        false,
        Some("fast_gate.toml"),
        true,
        0xd9d7d2e03b5ca5b5,
    ),
    (
        Section::Harder,
        "obstacle",
        0.006,
        Some(0.2),
        Some(0.005),
        None,
        false,
        Some("obstacle.toml"),
        true,
        0x8c3da5cbf50a4821,
    ),
    (
        Section::Harder,
        "fine_column",
        0.00075,
        Some(0.005),
        Some(0.005),
        None,
        false,
        Some("fine_column.toml"),
        true,
        0x7eadf3e1a5003364,
    ),
];

/// FNV-1a of every stabilised-preset job's case hash (`{:x},` each), by the old code.
const OLD_STABILISED: [(bool, u64); 2] = [(false, 0x8abc58fc80c791e4), (true, 0x28683c427e6eeffd)];

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

#[test]
fn stress_toml_gives_the_jobs_of_the_old_hard_coded_plan() {
    let root = repo();
    for (quick, old) in [(false, OLD_FULL), (true, OLD_QUICK)] {
        let plan = Plan::load(&root, quick).unwrap();
        let got: Vec<_> = jobs(&root, &plan, "paper").iter().map(pinned).collect();
        assert_eq!(got.len(), old.len(), "quick = {quick}");
        for (g, o) in got.iter().zip(old.iter()) {
            assert_eq!(g, &format!("{o:?}"), "quick = {quick}");
        }
        let all: String = jobs(&root, &plan, "stabilised")
            .iter()
            .map(|j| format!("{:x},", case_hash(j)))
            .collect();
        let want = OLD_STABILISED.iter().find(|p| p.0 == quick).unwrap().1;
        assert_eq!(
            isph_harness::hash::fnv1a64(all.as_bytes()),
            want,
            "quick = {quick}"
        );
    }
    // The report quotes these: as the old constants were.
    let p = Plan::load(&root, false).unwrap();
    assert_eq!(
        (p.hydro_settle, p.cfl_dt_floor, p.harder_cap),
        (0.5, 5e-6, None)
    );
    assert_eq!(
        p.fine().map(|c| (c.spacing_m, c.end_s)),
        Some((0.00075, Some(0.1)))
    );
    let q = Plan::load(&root, true).unwrap();
    assert_eq!((q.hydro_settle, q.harder_cap), (0.3, Some(0.2)));
}

/// The shipped file with `from` replaced by `to`, read: the error.
fn bad(quick: bool, from: &str, to: &str) -> String {
    let root = repo();
    let text = std::fs::read_to_string(root.join(STRESS_FILE)).unwrap();
    assert!(text.contains(from), "{from}");
    match Plan::parse(&root, &text.replacen(from, to, 1), quick) {
        Ok(_) => panic!("{from} -> {to}: no error"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn stress_toml_errors_name_the_file_the_field_and_what_is_allowed() {
    assert_eq!(
        bad(
            true,
            "quick = [0.05, 0.2, 0.5, 1.0]",
            "quick = [0.05, 0.2, 1.5]"
        ),
        "studies/stress.toml: field `cfl.values.quick[2]`: must be in (0, 1], got 1.5"
    );
    // The full plan does not read the quick list.
    let root = repo();
    let text = std::fs::read_to_string(root.join(STRESS_FILE)).unwrap();
    let t = text.replacen(
        "quick = [0.05, 0.2, 0.5, 1.0]",
        "quick = [0.05, 0.2, 1.5]",
        1,
    );
    assert!(Plan::parse(&root, &t, false).is_ok());
    let e = bad(
        false,
        "scenes/stress/obstacle.toml",
        "scenes/stress/nope.toml",
    );
    assert_eq!(
        e,
        "studies/stress.toml: field `harder.scene[2].file`: no scene file \
         'scenes/stress/nope.toml' (studies/scenes/stress/nope.toml); allowed: a file, \
         relative to this file"
    );
    let e = bad(false, "label = \"closed tank (walls 0.6 m)\"\n", "");
    assert_eq!(
        e,
        "studies/stress.toml: field `energy.label`: is missing; allowed: the case's name in the report"
    );
    let e = bad(false, "dt_floor_s = 5e-6\n", "");
    assert!(e.starts_with("studies/stress.toml:"), "{e}");
    assert!(e.contains("missing field `dt_floor_s`"), "{e}");
    let e = bad(false, "spacing_m = 0.00075", "spacing_m = 0.0");
    assert_eq!(
        e,
        "studies/stress.toml: field `harder.scene[3].spacing_m`: is 0; allowed: a spacing in m, 0 < dr < 1"
    );
    let e = bad(
        false,
        "end_time_s = { full = 5.0, quick = 1.0 }",
        "end_time_s = { full = -5.0, quick = 1.0 }",
    );
    assert_eq!(
        e,
        "studies/stress.toml: field `long_run.end_time_s.full`: must be > 0, got -5"
    );
    let e = bad(false, "\"tank.height_m=0.6\"", "\"tank height 0.6\"");
    assert!(
        e.starts_with(
            "studies/stress.toml: field `energy.overrides[1]`: is \"tank height 0.6\"; allowed:"
        ),
        "{e}"
    );
    let e = bad(
        false,
        "default_beta = 0.98",
        "default_beta = 0.98\nbeta = 1",
    );
    assert!(e.contains("unknown field `beta`"), "{e}");
    let e = bad(
        false,
        "settle_s = { full = 0.5, quick = 0.3 }",
        "settle_s = { full = 0.5 }",
    );
    assert!(e.contains("full = .., quick = .."), "{e}");
}

#[test]
fn a_measure_table_writes_every_row_and_only_keyed_values_to_the_csv() {
    let (mut md, mut csv) = (String::new(), Csv::default());
    let rows: Vec<MeasureRow> = vec![
        ("outcome", "ran".into(), "", f64::NAN),
        ("drift", "0.50 points".into(), "drift_pct", 0.5),
    ];
    measure_table(&mut md, &mut csv, "still_water", "tank", rows);
    assert_eq!(
        md,
        "| measure | value |\n|---|---|\n| outcome | ran |\n| drift | 0.50 points |\n"
    );
    assert_eq!(
        csv.text(),
        "section,case,metric,value\nstill_water,tank,drift_pct,0.5\n"
    );
}

/// A dam-break job small enough for a test (dr 0.012 m to 0.06 s).
fn small_job(disorder: bool) -> Job {
    let repo = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    Job {
        section: Section::Study,
        label: format!("dam break, disorder {disorder}"),
        param: None,
        scene: load(&repo.join("studies"), "scenes/koshizuka_oka_1996.toml", &[]),
        settings: settings(0.012, 0.06),
        snapshot_interval: Some(0.02),
        disorder,
        file: None,
        keep_snapshots: true,
        preset: Some("paper"),
    }
}

/// A case that another live run has claimed is waited for, then computed
/// here once that claim is released without the case written.
#[test]
fn a_case_claimed_by_another_run_is_waited_for() {
    use isph_study::claim::{acquire, Acquired, Heartbeat};
    let root = isph_harness::testing::temp("stress-claimed");
    let job = small_job(false);
    let case = case_of(&job, scene_of(&job).unwrap());
    let cases_root = isph_study::cases_root(&root);
    std::fs::create_dir_all(&cases_root).unwrap();
    let Acquired::Mine(held) = acquire(&cases_root, &case.id, &Heartbeat::default()).unwrap()
    else {
        panic!("a fresh folder has no claim");
    };
    let start = Instant::now();
    let release = std::thread::spawn(move || {
        std::thread::sleep(std::time::Duration::from_secs(3));
        drop(held);
    });
    let done = run_cached(&root, vec![job], (1, 1), CaseRun::default());
    release.join().unwrap();
    assert!(done[0].ok().is_some(), "{:?}", done[0].out.as_ref().err());
    assert!(
        start.elapsed().as_secs_f64() >= 3.0,
        "did not wait for the claim"
    );
    std::fs::remove_dir_all(&root).unwrap();
}

/// A job read back from its case folder (the study pipeline's cache) is
/// the job run live, number for number: samples, steps, fault, the
/// snapshot statistics and the snapshots kept; a second run reuses it.
#[test]
fn a_cached_job_reads_back_as_the_live_run() {
    let root = isph_harness::testing::temp("stress-cached");
    let job = small_job;
    let live = run_job(job(true));
    let text = |d: &Done| {
        let o = d.ok().expect("the run is accepted");
        format!(
            "{:?} {:?} {:?} {:?} {:?} {:?} {:?}",
            o.probe_names, o.samples, o.steps, o.fault, d.stats, d.snapshots, d.last
        )
    };
    assert!(live.stats.len() == 4 && live.snapshots.len() == 4);
    assert!(live.stats.iter().all(|s| s.nn_mean.is_finite()));
    for pass in 0..2 {
        let cached = run_cached(&root, vec![job(true)], (1, 1), CaseRun::default());
        assert_eq!(text(&cached[0]), text(&live), "pass {pass}");
        assert_eq!(
            cached[0].ok().unwrap().summary.steps,
            live.ok().unwrap().summary.steps
        );
        assert!(cached[0].rss_added_mb.is_none());
    }
    let folders = std::fs::read_dir(isph_study::cases_root(&root))
        .unwrap()
        .count();
    assert_eq!(folders, 1, "the second pass computed the case again");
    // The watcher's settings are not the case's: the same folder serves a
    // job that measures no disorder.
    let other = run_cached(&root, vec![job(false)], (1, 1), CaseRun::default());
    assert!(other[0].stats.iter().all(|s| s.nn_mean.is_nan()));
    assert_eq!(other[0].stats.len(), 4);
    // A shard runs every N-th case from the K-th; the others are left.
    let mut later = job(true);
    later.settings = settings(0.012, 0.04);
    let shard = CaseRun {
        force: false,
        shard: Some((2, 2)),
    };
    let r = run_cached(&root, vec![job(true), later], (1, 1), shard);
    assert_eq!(r[0].out.as_ref().unwrap_err(), "in another shard");
    assert!((r[1].ok().unwrap().samples.last().unwrap().t_s - 0.04).abs() < 1e-9);
    // A refused scene is refused, not run.
    let mut bad = job(true);
    bad.scene = Err("no such scene".into());
    let r = run_cached(&root, vec![bad], (1, 1), CaseRun::default());
    assert_eq!(r[0].out.as_ref().unwrap_err(), "no such scene");
    std::fs::remove_dir_all(&root).unwrap();
}
