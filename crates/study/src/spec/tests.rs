//! Tests of study files: the shipped ones, and one error each.

use super::*;

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A study text in studies/ (so that relative paths resolve), parsed.
fn parse(text: &str) -> Result<Study, StudyErrors> {
    let root = repo();
    Study::parse(&root.join("studies/test.toml"), text, &root)
}

const GOOD: &str = r#"
name = "t"
spacings_m = [0.006, 0.008]
kernels = ["cubic"]

[[experiment]]
key = "exp1"
title = "x"
scene = "scenes/koshizuka_oka_1996.toml"

[[experiment.probe]]
name = "front_x_m"
label = "front"

[[experiment.probe.reference]]
name = "ko"
file = "../reference_data/koshizuka_oka_1996_front_exp.csv"
time_column = "T"
time_unit = "sqrt(L/2g)"
value_column = "Z"
value_unit = "L"
role = "primary"
window = { below_right_wall = true }
"#;

fn one_error(text: &str) -> StudyError {
    let errs = parse(text).unwrap_err().0;
    assert!(!errs.is_empty());
    errs[0].clone()
}

#[test]
fn the_shipped_study_parses() {
    let root = repo();
    let s = Study::load(&root.join("studies/convergence.toml"), &root).unwrap();
    assert_eq!(s.spacings_m, [0.003, 0.004, 0.006, 0.008]);
    assert_eq!(s.quick_spacings_m, [0.006, 0.008]);
    assert_eq!(
        s.kernels,
        [KernelKind::Cubic, KernelKind::Beta, KernelKind::Quintic]
    );
    assert_eq!(s.experiments.len(), 2);
    let front = &s.experiments[0].probes[0];
    assert_eq!(front.primary().unwrap().name, "koshizuka_oka_exp");
    // Martin & Moyce's front only while Z < 0.584 / 0.146 = 4
    let mm = front
        .references
        .iter()
        .find(|r| r.name == "martin_moyce_front")
        .unwrap();
    let (t, z) = mm.window_points(&s.experiments[0].scene);
    assert_eq!(z.last().copied(), Some(3.89));
    assert_eq!(t.len(), 14);
    // the left-wall height only until tau = 4.4
    let h = &s.experiments[0].probes[2].references[0];
    let (t, _) = h.window_points(&s.experiments[0].scene);
    assert_eq!(t.last().copied(), Some(4.2));
    // Cruchaga: the 0.3 s reading is at the wall (0.42 m) and is excluded
    let c = &s.experiments[1].probes[0].references[0];
    // and its t = 0 reading is the initial column, fixed by construction
    let (t, _) = c.window_points(&s.experiments[1].scene);
    assert_eq!(t, [0.1, 0.2]);
    assert_eq!(
        c.initial_condition_points(&s.experiments[1].scene),
        [(0.0, 0.114)]
    );
}

#[test]
fn points_fixed_by_the_initial_condition_are_left_out() {
    let root = repo();
    let s = Study::load(&root.join("studies/convergence.toml"), &root).unwrap();
    let exp = &s.experiments[0];
    let ko = exp.probes[0].primary().unwrap();
    // Koshizuka & Oka: 9 points, (T = 0, Z = 1) is the initial column
    assert_eq!(ko.t.len(), 9);
    let (t, z) = ko.window_points(&exp.scene);
    assert_eq!(t.len(), 8);
    assert!(t.iter().all(|t| *t > 0.0) && z[0] > 1.0, "{t:?}");
    assert_eq!(ko.initial_condition_points(&exp.scene), [(0.0, 1.0)]);
    // The rule follows the model's time origin: with a time shift of
    // 0.05 s (T = 0.58), the point at T = 0.381 is before the model's
    // start too, and the one at T = 0.769 is not.
    let mut shifted = exp.scene.clone();
    shifted.numerics.time_shift_s = 0.05;
    let (t, _) = ko.window_points(&shifted);
    assert_eq!(t.len(), 7);
    assert_eq!(t[0], 0.769);
    // Martin & Moyce's front starts at T = 0.41: nothing left out
    let mm = &exp.probes[0].references[2];
    assert!(mm.initial_condition_points(&exp.scene).is_empty());
}

#[test]
fn the_validation_study_scores_pressure_in_its_own_units() {
    let root = repo();
    let s = Study::load(&root.join("studies/validation.toml"), &root).unwrap();
    let exp = &s.experiments[0];
    let r = exp.probes[0].primary().unwrap();
    assert_eq!(r.time_unit, TimeUnit::SqrtHOverG);
    assert_eq!(r.value_unit, ValueUnit::RhoGH);
    // H = 0.3 m, g = 9.81: t sqrt(g/H) = 7 at 1.2241 s, the scene's end
    let ft = r.time_unit.factor(&exp.scene);
    assert!((ft - (9.81f64 / 0.3).sqrt()).abs() < 1e-12);
    assert!((exp.scene.end_time_s * ft - 7.0).abs() < 1e-3);
    // p / (rho g H) with rho g H = 1000 * 9.81 * 0.3 = 2943 Pa
    assert!((1.0 / r.value_unit.factor(&exp.scene) - 2943.0).abs() < 1e-9);
    // repeated times of the digitised impact front are kept
    assert_eq!(r.t.len(), 61);
    assert!(r.t.windows(2).any(|w| w[0] == w[1]));
    let set = r
        .pressure
        .as_ref()
        .unwrap()
        .settings(r.value_unit, &exp.scene);
    assert_eq!(set.arrival_threshold, 0.5);
    assert_eq!(set.plateau, [3.5, 5.5]);
    // a threshold in Pa is the same fraction of rho g H
    let pa = r
        .pressure
        .as_ref()
        .unwrap()
        .settings(ValueUnit::Pascal, &exp.scene);
    assert!((pa.arrival_threshold - 0.5 * 2943.0).abs() < 1e-9);
}

const PRESSURE: &str = r#"
name = "t"
spacings_m = [0.006]
kernels = ["cubic"]

[[experiment]]
key = "lob"
title = "x"
scene = "scenes/lobovsky_2014_h300.toml"

[[experiment.probe]]
name = "pressure_s1_y0.003_pa"
label = "p"

[[experiment.probe.reference]]
name = "lob"
file = "../reference_data/lobovsky_2014_h300_sensor1.csv"
time_column = "t_sqrt_g_over_H"
time_unit = "sqrt(H/g)"
value_column = "p_over_rho_g_H"
value_unit = "rho g H"
role = "primary"
pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] }
"#;

#[test]
fn pressure_units_and_measures_are_checked() {
    assert!(parse(PRESSURE).is_ok());
    // a length unit for a pressure probe
    let e = one_error(&PRESSURE.replace("value_unit = \"rho g H\"", "value_unit = \"L\""));
    assert_eq!(
        e.field.as_deref(),
        Some("experiment[0].probe[0].reference[0].value_unit"),
        "{e}"
    );
    assert!(e.message.contains("records a pressure"), "{e}");
    // a pressure unit for a length probe
    let e = one_error(&GOOD.replace("value_unit = \"L\"", "value_unit = \"Pa\""));
    assert!(e.message.contains("records a length"), "{e}");
    // the measures are required, and checked
    let e = one_error(&PRESSURE.replace(
        "pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] }",
        "",
    ));
    assert_eq!(
        e.field.as_deref(),
        Some("experiment[0].probe[0].reference[0].pressure"),
        "{e}"
    );
    assert!(e.message.contains("MRE is undefined"), "{e}");
    let e = one_error(&PRESSURE.replace("plateau = [3.5, 5.5]", "plateau = [5.5, 3.5]"));
    assert_eq!(
        e.field.as_deref(),
        Some("experiment[0].probe[0].reference[0].pressure.plateau"),
        "{e}"
    );
    assert_eq!(e.line, Some(23), "{e}");
    let e = one_error(&PRESSURE.replace("filter_width = 0.1", "filter_width = 0.0"));
    assert!(
        e.field
            .as_deref()
            .unwrap()
            .ends_with("pressure.filter_width"),
        "{e}"
    );
    let e = one_error(&PRESSURE.replace("filter_width = 0.1", "filter_wdth = 0.1"));
    assert!(e.message.contains("filter_wdth"), "{e}");
    // a length reference may not repeat a time; the message says who may
    let e = one_error(
        &GOOD
            .replace(
                "koshizuka_oka_1996_front_exp.csv",
                "lobovsky_2014_h300_sensor1.csv",
            )
            .replace("time_column = \"T\"", "time_column = \"t_sqrt_g_over_H\"")
            .replace("value_column = \"Z\"", "value_column = \"p_over_rho_g_H\""),
    );
    assert!(
        e.message.contains("only a pressure reference may repeat"),
        "{e}"
    );
    // the new time unit is listed among the allowed ones
    let e = one_error(&GOOD.replace("time_unit = \"sqrt(L/2g)\"", "time_unit = \"T\""));
    assert!(e.message.contains("sqrt(H/g)"), "{e}");
}

#[test]
fn every_shipped_study_parses_and_plans() {
    let root = repo();
    let mut n = 0;
    for e in std::fs::read_dir(root.join("studies")).unwrap().flatten() {
        let p = e.path();
        let stem = p.file_stem().unwrap().to_string_lossy().to_string();
        if p.extension().is_some_and(|x| x == "toml")
            && !crate::NOT_STUDIES.contains(&stem.as_str())
        {
            let s = Study::load(&p, &root).unwrap_or_else(|e| panic!("{e}"));
            assert_eq!(
                s.name,
                stem,
                "{}: name differs from the file name",
                p.display()
            );
            let cases = crate::case::plan(&s, false).unwrap_or_else(|e| panic!("{e}"));
            let quick = crate::case::plan(&s, true).unwrap_or_else(|e| panic!("{e}"));
            assert!(!cases.is_empty() && quick.len() <= cases.len());
            n += 1;
        }
    }
    assert!(n >= 1);
}

#[test]
fn auto_end_time_is_the_last_valid_reference_point_plus_a_sample() {
    let s = parse(&GOOD.replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\"]\nend_time_s = \"auto\"",
    ))
    .unwrap();
    assert_eq!(s.end_time_s, Some(EndTime::Auto));
    let exp = &s.experiments[0];
    let scene = &exp.scene;
    let r = &exp.probes[0].references[0];
    let (t, z) = r.window_points(scene);
    // The last Koshizuka & Oka point short of the right wall, in s.
    assert!(*z.last().unwrap() < 4.0);
    let t_last = t.last().unwrap() / (2.0 * scene.fluid.gravity_m_s2 / scene.column.width_m).sqrt();
    let end = exp.end_time_s(&s, scene).unwrap();
    assert!(
        (end - (t_last + scene.probes.sample_interval_s)).abs() < 1e-12,
        "{end} vs {t_last}"
    );
    assert!(end < scene.end_time_s);
    // A time shift moves the simulated end by as much.
    let mut shifted = scene.clone();
    shifted.numerics.time_shift_s = 0.05;
    let e2 = exp.end_time_s(&s, &shifted).unwrap();
    assert!((end - e2 - 0.05).abs() < 1e-12);
    // The scene's snapshots after the auto end are dropped, not an error.
    let cases = crate::case::plan(&s, false).unwrap();
    assert!(cases.iter().all(|c| (c.end_time_s - end).abs() < 1e-12));
    assert!(cases[0].scene.snapshots.times_s.iter().all(|t| *t <= end));
    // An experiment's number overrides the study's "auto".
    let s = parse(
        &GOOD
            .replace(
                "kernels = [\"cubic\"]",
                "kernels = [\"cubic\"]\nend_time_s = \"auto\"",
            )
            .replace("title = \"x\"", "title = \"x\"\nend_time_s = 0.5"),
    )
    .unwrap();
    assert_eq!(
        s.experiments[0].end_time_s(&s, &s.experiments[0].scene),
        Some(0.5)
    );
}

#[test]
fn a_bad_end_time_names_the_field_and_what_is_allowed() {
    for bad in ["\"soon\"", "-1.0", "[1]"] {
        let e = one_error(&GOOD.replace(
            "kernels = [\"cubic\"]",
            &format!("kernels = [\"cubic\"]\nend_time_s = {bad}"),
        ));
        assert_eq!(e.field.as_deref(), Some("end_time_s"), "{e}");
        assert!(e.to_string().contains("\"auto\""), "{e}");
    }
}

#[test]
fn good_minimal_study() {
    let s = parse(GOOD).unwrap();
    assert_eq!(s.experiments[0].probes[0].references[0].t.len(), 9);
}

#[test]
fn unknown_kernel_names_line_and_field() {
    let e = one_error(&GOOD.replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\", \"gaussian\"]",
    ));
    assert_eq!(e.line, Some(4));
    assert_eq!(e.field.as_deref(), Some("kernels[1]"));
    assert!(e.message.contains("unknown kernel 'gaussian'"), "{e}");
    assert!(e.to_string().contains("test.toml:4"), "{e}");
}

#[test]
fn unknown_probe_lists_the_scenes_probes() {
    let e = one_error(&GOOD.replace("name = \"front_x_m\"", "name = \"front_y_m\""));
    assert_eq!(e.line, Some(12));
    assert_eq!(e.field.as_deref(), Some("experiment[0].probe[0].name"));
    assert!(
        e.message.contains("unknown probe 'front_y_m'")
            && e.message.contains("gauge_x0.300_height_m"),
        "{e}"
    );
}

#[test]
fn toml_syntax_and_unknown_fields_have_lines() {
    let e = one_error(&GOOD.replace("spacings_m = [0.006, 0.008]", "spacings_m = [0.006, 0.008"));
    assert!(e.line.is_some(), "{e}");
    let e = one_error(&GOOD.replace("title = \"x\"", "title = \"x\"\ntitel = \"y\""));
    assert_eq!(e.line, Some(9), "{e}");
    assert!(e.message.contains("titel"), "{e}");
    let e = one_error(&GOOD.replace("spacings_m = [0.006, 0.008]", "spacings_m = \"fine\""));
    assert_eq!(e.line, Some(3), "{e}");
}

#[test]
fn bad_spacings_units_and_roles() {
    let e = one_error(&GOOD.replace("[0.006, 0.008]", "[0.006, -0.008]"));
    assert_eq!(e.field.as_deref(), Some("spacings_m[1]"));
    let e = one_error(&GOOD.replace("time_unit = \"sqrt(L/2g)\"", "time_unit = \"T\""));
    assert_eq!(e.line, Some(19));
    assert!(
        e.message.contains("sqrt(L/g)"),
        "allowed values are listed: {e}"
    );
    let e = one_error(&GOOD.replace("role = \"primary\"", "role = \"main\""));
    assert_eq!(
        e.field.as_deref(),
        Some("experiment[0].probe[0].reference[0].role")
    );
}

#[test]
fn missing_reference_file_and_column() {
    let e = one_error(&GOOD.replace("koshizuka_oka_1996_front_exp.csv", "nope.csv"));
    assert!(e.file.ends_with("nope.csv"), "{e}");
    assert!(
        e.message.contains("cannot read") && e.message.contains("test.toml:17"),
        "{e}"
    );
    let e = one_error(&GOOD.replace("value_column = \"Z\"", "value_column = \"X\""));
    assert!(e.file.ends_with("koshizuka_oka_1996_front_exp.csv"));
    assert_eq!(e.line, Some(7), "the CSV's header line: {e}");
    assert_eq!(e.field.as_deref(), Some("X"));
}

#[test]
fn malformed_reference_csv_is_reported_before_anything_runs() {
    let dir = std::env::temp_dir().join(format!("isph-spec-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let bad = dir.join("bad.csv");
    std::fs::write(&bad, "# provenance\nT,Z\n0,1\n0.5,1.2\n0.4,1.3\n").unwrap();
    let text = GOOD.replace(
        "../reference_data/koshizuka_oka_1996_front_exp.csv",
        bad.to_str().unwrap(),
    );
    let e = one_error(&text);
    assert_eq!(e.line, Some(5));
    assert!(e.message.contains("does not increase"), "{e}");
    std::fs::write(&bad, "# provenance only\n").unwrap();
    let e = one_error(&text);
    assert!(e.message.contains("no header"), "{e}");
    std::fs::write(&bad, "T,Z\n0,1\n0.1,x1\n").unwrap();
    let e = one_error(&text);
    assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("Z")), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn overrides_are_checked_against_the_scene() {
    let e = one_error(&format!("{GOOD}\n").replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfl\" = [0.2, 1.5]",
    ));
    assert_eq!(e.field.as_deref(), Some("overrides.numerics.cfl[1]"), "{e}");
    assert!(e.message.contains("numerics.cfl"), "{e}");
    assert_eq!(e.line, Some(6));
    let e = one_error(&GOOD.replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfll\" = [0.2]",
    ));
    assert!(e.message.contains("cfll"), "{e}");
    let s = parse(&GOOD.replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfl\" = [0.1, 0.3]",
    ))
    .unwrap();
    assert_eq!(s.sweeps.len(), 1);
    let cases = crate::case::plan(&s, false).unwrap();
    assert_eq!(cases.len(), 4);
    assert!(cases
        .iter()
        .any(|c| c.scene.numerics.cfl == Some(0.3) && c.variant == "numerics.cfl=0.3"));
}

#[test]
fn case_ids_are_stable_and_depend_on_the_configuration() {
    let s = parse(GOOD).unwrap();
    let a = crate::case::plan(&s, false).unwrap();
    let b = crate::case::plan(&s, false).unwrap();
    assert_eq!(a.len(), 2);
    assert_eq!(a[0].id, b[0].id);
    assert_ne!(a[0].id, a[1].id);
    let s2 = parse(&GOOD.replace(
        "kernels = [\"cubic\"]",
        "kernels = [\"cubic\"]\nend_time_s = 0.5",
    ))
    .unwrap();
    let c = crate::case::plan(&s2, false).unwrap();
    assert_ne!(a[0].id, c[0].id, "the end time is part of the id");
    assert!(a[0].config_json.contains(isph_solver::SOLVER_VERSION));
    // a spacing too coarse for the column is caught before anything runs
    let e = crate::case::plan(
        &parse(&GOOD.replace("[0.006, 0.008]", "[0.05]")).unwrap(),
        false,
    )
    .unwrap_err();
    assert!(e.0[0].message.contains("too coarse"), "{}", e);
}
