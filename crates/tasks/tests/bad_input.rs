//! Bad input, the cases of the issue's catalogue that `crates/cli/tests` and
//! the study crate's own tests do not cover end to end: each must give a
//! non-zero exit (2) and an error naming the file, the field and what is
//! allowed, before any case runs. Scenes go through the `isph` binary
//! (`isph check` / `isph run`), studies through the real study runner
//! (`xtask study`) in a temp copy of the repository layout.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const SCENE: &str = r#"name = "bad_input"
end_time_s = 0.5

[tank]
length_m = 0.584
height_m = 0.3

[column]
width_m = 0.146
height_m = 0.292

[probes]
gauges_x_m = [0.3]

[[probes.pressure]]
name = "right"
x_m = 0.584
y_m = 0.01

[numerics]
cfl = 0.2
"#;

struct SceneCase {
    name: &'static str,
    /// The scene text (None: `{scene}` is a folder, not a file).
    scene: Option<String>,
    /// `{scene}` and `{dir}` are replaced.
    args: &'static str,
    /// Each must appear in stderr, after replacing `{scene}`.
    says: Vec<String>,
}

fn edit(from: &str, to: &str) -> Option<String> {
    assert!(SCENE.contains(from), "{from}");
    Some(SCENE.replacen(from, to, 1))
}

fn with(extra: &str) -> Option<String> {
    Some(format!("{SCENE}\n{extra}\n"))
}

/// `{scene}:<line>: field `<field>`` where `<line>` is the line of `marker`
/// in `text`.
fn at(text: &Option<String>, marker: &str, field: &str) -> String {
    let text = text.as_ref().unwrap();
    let line = text
        .lines()
        .position(|l| l.contains(marker))
        .unwrap_or_else(|| panic!("{marker} not in the scene"))
        + 1;
    format!("{{scene}}:{line}: field `{field}`")
}

fn says(v: &[&str]) -> Vec<String> {
    v.iter().map(|s| s.to_string()).collect()
}

fn scene_cases() -> Vec<SceneCase> {
    let check = "check {scene} --spacing 0.008";
    let mut v = Vec::new();
    let mut case = |name,
                    scene: Option<String>,
                    args,
                    mut words: Vec<String>,
                    marker: Option<(&str, &str)>| {
        if let Some((m, field)) = marker {
            words.push(at(&scene, m, field));
        }
        v.push(SceneCase {
            name,
            scene,
            args,
            says: words,
        });
    };
    case(
        "sensor_outside_tank",
        edit("x_m = 0.584", "x_m = 0.7"),
        check,
        says(&[
            "field `probes.pressure[0]`",
            "(0.7, 0.01)",
            "allowed: inside the tank",
        ]),
        None,
    );
    case(
        "sensor_below_the_bottom",
        edit("y_m = 0.01", "y_m = -0.01"),
        check,
        says(&["field `probes.pressure[0]`", "allowed: inside the tank"]),
        None,
    );
    let s = with("[[obstacles]]\nx0_m = 0.1\ny0_m = 0.0\nwidth_m = 0.1\nheight_m = 0.05");
    case(
        "obstacle_over_the_column",
        s,
        check,
        says(&[
            "field `obstacles[0].x0_m`",
            "overlaps the water column",
            "disjoint bodies",
        ]),
        None,
    );
    case(
        "obstacle_outside_tank",
        with("[[obstacles]]\nx0_m = 0.55\ny0_m = 0.0\nwidth_m = 0.1\nheight_m = 0.05"),
        check,
        says(&[
            "field `obstacles[0].x0_m`",
            "0.55 .. 0.65",
            "inside the tank",
        ]),
        None,
    );
    case(
        "obstacle_of_zero_width",
        with("[[obstacles]]\nx0_m = 0.4\ny0_m = 0.0\nwidth_m = 0.0\nheight_m = 0.05"),
        check,
        says(&["field `obstacles[0].width_m`", "allowed: > 0"]),
        None,
    );
    let s = edit("cfl = 0.2", "cfl = 0.0");
    case(
        "cfl_zero",
        s,
        check,
        says(&["is 0; allowed: 0 < cfl <= 1"]),
        Some(("cfl =", "numerics.cfl")),
    );
    let s = edit("cfl = 0.2", "cfl = -0.3");
    case(
        "cfl_negative",
        s,
        check,
        says(&["is -0.3; allowed: 0 < cfl <= 1"]),
        Some(("cfl =", "numerics.cfl")),
    );
    let s = edit("end_time_s = 0.5", "end_time_s = -1.0");
    case(
        "end_time_negative",
        s,
        check,
        says(&["0 < end_time_s <= 100"]),
        Some(("end_time_s", "end_time_s")),
    );
    let s = edit("end_time_s = 0.5", "end_time_s = 1e6");
    case(
        "end_time_absurd",
        s,
        check,
        says(&["0 < end_time_s <= 100"]),
        Some(("end_time_s", "end_time_s")),
    );
    let s = with("[fluid]\ngravity = 9.81");
    case(
        "misspelt_fluid_field",
        s,
        check,
        says(&["unknown field (misspelt?)", "`gravity_m_s2`"]),
        Some(("gravity =", "fluid.gravity")),
    );
    let s = edit("gauges_x_m = [0.3]", "gauges_x = [0.3]");
    case(
        "misspelt_probe_field",
        s,
        check,
        says(&["unknown field (misspelt?)", "`gauges_x_m`", "`pressure`"]),
        Some(("gauges_x =", "probes.gauges_x")),
    );
    let s = edit("height_m = 0.3", "height_m = 0.3\noutflow = \"spill\"");
    case(
        "unknown_outflow",
        s,
        check,
        says(&["unknown value \"spill\"", "`remove`", "`error`"]),
        Some(("outflow", "tank.outflow")),
    );
    let s = edit("length_m = 0.584", "length_m = true");
    case(
        "wrong_type_boolean_for_a_number",
        s,
        check,
        says(&["wrong type: found boolean `true`", "allowed: a number"]),
        Some(("length_m", "tank.length_m")),
    );
    let s = edit("gauges_x_m = [0.3]", "gauges_x_m = \"0.3\"");
    case(
        "wrong_type_string_for_an_array",
        s,
        check,
        says(&["wrong type", "allowed: an array"]),
        Some(("gauges_x_m", "probes.gauges_x_m")),
    );
    let s = edit("name = \"bad_input\"", "name = 3");
    case(
        "wrong_type_number_for_a_string",
        s,
        check,
        says(&["wrong type", "allowed: a quoted string"]),
        Some(("name = 3", "name")),
    );
    let s = edit("cfl = 0.2", "cfl = 0.2\nppe_max_iterations = 10.5");
    case(
        "wrong_type_fraction_for_a_count",
        s,
        check,
        says(&["wrong type", "a whole number"]),
        Some(("ppe_max_iterations", "numerics.ppe_max_iterations")),
    );
    let s = edit("height_m = 0.292", "height_m = 0.4");
    case(
        "column_taller_than_the_tank",
        s,
        check,
        says(&["at most the tank height 0.3 m"]),
        Some(("height_m = 0.4", "column.height_m")),
    );
    case(
        "lifted_gate_without_speed",
        with("[gate]\nkind = \"lifted\""),
        check,
        says(&[
            "field `gate.speed_m_s`",
            "a lifted gate needs 0 < speed_m_s <= 100",
        ]),
        None,
    );
    case(
        "speed_on_an_instant_gate",
        with("[gate]\nkind = \"instant\"\nspeed_m_s = 1.0"),
        check,
        says(&["only a gate of kind \"lifted\" has a speed"]),
        Some(("speed_m_s", "gate.speed_m_s")),
    );
    let s = edit("cfl = 0.2", "cfl = 0.2\ndt_min_s = 0.01\ndt_max_s = 0.001");
    case(
        "time_step_floor_above_the_ceiling",
        s,
        check,
        says(&["allowed: 0 < dt_min_s < dt_max_s"]),
        Some(("dt_min_s", "numerics.dt_min_s")),
    );
    let s = edit("cfl = 0.2", "cfl = 0.2\nfree_surface_beta = 1.0");
    case(
        "beta_of_one",
        s,
        check,
        says(&["allowed: 0.5 < beta < 1"]),
        Some(("free_surface_beta", "numerics.free_surface_beta")),
    );
    case(
        "duplicate_sensor_names",
        with("[[probes.pressure]]\nname = \"right\"\nx_m = 0.584\ny_m = 0.05"),
        check,
        says(&["field `probes.pressure[1].name`", "used twice"]),
        None,
    );
    let s = edit(
        "gauges_x_m = [0.3]",
        "gauges_x_m = [0.3]\nsample_interval_s = 0.0",
    );
    case(
        "zero_sample_interval",
        s,
        check,
        says(&["0 < sample_interval_s <= end_time_s"]),
        Some(("sample_interval_s", "probes.sample_interval_s")),
    );
    let s = edit("cfl = 0.2", "cfl = 0.2\nppe_max_iterations = 0");
    case(
        "zero_ppe_iterations",
        s,
        check,
        says(&["allowed: >= 1"]),
        Some(("ppe_max_iterations", "numerics.ppe_max_iterations")),
    );
    let s = with("[fluid]\nkinematic_viscosity_m2_s = -1e-6");
    case(
        "negative_viscosity",
        s,
        check,
        says(&["allowed: >= 0"]),
        Some(("kinematic_viscosity_m2_s", "fluid.kinematic_viscosity_m2_s")),
    );
    let s = edit("cfl = 0.2", "cfl = 0.2\nh_over_dr = 5.0");
    case(
        "absurd_smoothing_length",
        s,
        check,
        says(&["allowed: 0.8 ..= 2.5"]),
        Some(("h_over_dr", "numerics.h_over_dr")),
    );
    case(
        "snapshot_before_the_start",
        with("[snapshots]\ntimes_s = [-0.1]"),
        check,
        says(&["field `snapshots.times_s[0]`", "allowed: 0 .. end_time_s"]),
        None,
    );
    case(
        "empty_scene_file",
        Some(String::new()),
        check,
        says(&["field `name`", "required field is missing"]),
        None,
    );
    case(
        "scene_is_a_folder",
        None,
        check,
        says(&["{scene}: cannot read scene file"]),
        None,
    );
    case(
        "unwritable_output_folder",
        Some(SCENE.to_string()),
        "run {scene} --spacing 0.01 --out /proc/isph-tasks-no-such/out",
        says(&["field `--out`", "/proc/isph-tasks-no-such/out"]),
        None,
    );
    v
}

#[test]
fn bad_scenes_fail_before_running_and_say_where() {
    let isph = common::binary("isph-cli", "isph");
    let cases = scene_cases();
    assert!(cases.len() >= 25);
    let mut failures = Vec::new();
    for c in &cases {
        let dir = common::temp(&format!("bad-scene-{}", c.name));
        let scene = dir.join("scene.toml");
        match &c.scene {
            Some(text) => std::fs::write(&scene, text).unwrap(),
            None => std::fs::create_dir_all(&scene).unwrap(),
        }
        let fill = |s: &str| {
            s.replace("{scene}", &scene.display().to_string())
                .replace("{dir}", &dir.display().to_string())
        };
        let args: Vec<String> = fill(c.args).split_whitespace().map(String::from).collect();
        let out = Command::new(&isph)
            .args(&args)
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let mut why = Vec::new();
        if out.status.code() != Some(2) {
            why.push(format!("exit {:?}, expected 2", out.status.code()));
        }
        if !stderr.contains(&scene.display().to_string()) {
            why.push("the file is not named".to_string());
        }
        for w in &c.says {
            if !stderr.contains(&fill(w)) {
                why.push(format!("missing {:?}", fill(w)));
            }
        }
        // Nothing ran: no output folder was filled.
        if dir.join("out").exists() {
            why.push("an output folder was created".into());
        }
        if !why.is_empty() {
            failures.push(format!(
                "{}: {}\n  stderr: {stderr}",
                c.name,
                why.join("; ")
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

// ---------------------------------------------------------------------------
// Studies.

const STUDY: &str = r#"name = "bad"
spacings_m = [0.008]
kernels = ["cubic"]
end_time_s = 0.4

[[experiment]]
key = "exp1"
title = "bad input"
scene = "scenes/ko.toml"

[[experiment.probe]]
name = "front_x_m"
label = "surge front"

[[experiment.probe.reference]]
name = "ref"
file = "ref.csv"
time_column = "t_s"
time_unit = "s"
value_column = "x_m"
value_unit = "m"
role = "primary"
"#;

const REF: &str = "# provenance: made up for the test\nt_s,x_m\n0.0,0.146\n0.05,0.16\n0.1,0.2\n";

struct StudyCase {
    name: &'static str,
    study: String,
    /// Reference CSV text (None: no file).
    reference: Option<String>,
    /// Scene text (default: experiment 1).
    scene: Option<String>,
    /// Make `reports` a regular file.
    reports_is_a_file: bool,
    /// Study name passed to the runner.
    arg: &'static str,
    /// `{study}`, `{ref}`, `{scene}`, `{reports}` are replaced.
    says: Vec<&'static str>,
    /// The error must name a file under the temp root.
    names_file: bool,
}

fn study_case(name: &'static str, study: String, says: Vec<&'static str>) -> StudyCase {
    StudyCase {
        name,
        study,
        reference: Some(REF.to_string()),
        scene: None,
        reports_is_a_file: false,
        arg: "bad",
        says,
        names_file: true,
    }
}

fn sedit(from: &str, to: &str) -> String {
    assert!(STUDY.contains(from), "{from}");
    STUDY.replacen(from, to, 1)
}

fn study_cases() -> Vec<StudyCase> {
    let mut v = vec![
        study_case(
            "reference_missing",
            sedit("file = \"ref.csv\"", "file = \"nope.csv\""),
            vec!["nope.csv"],
        ),
        study_case(
            "unknown_kernel",
            sedit("[\"cubic\"]", "[\"cubik\"]"),
            vec!["{study}", "kernels[0]", "cubic", "wendland"],
        ),
        study_case(
            "unknown_probe",
            sedit("name = \"front_x_m\"", "name = \"front_m\""),
            vec!["{study}", "front_m", "front_x_m"],
        ),
        study_case(
            "misspelt_study_field",
            sedit(
                "spacings_m = [0.008]",
                "spacings_m = [0.008]\nspacing_m = [0.006]",
            ),
            vec!["{study}", "spacing_m"],
        ),
        study_case(
            "wrong_type_in_study",
            sedit("spacings_m = [0.008]", "spacings_m = \"0.008\""),
            vec![
                "{study}:2:",
                "field `spacings_m`",
                "invalid type",
                "expected a sequence",
            ],
        ),
        study_case(
            "study_end_time_zero",
            sedit("end_time_s = 0.4", "end_time_s = 0.0"),
            vec!["{study}", "end_time_s", "> 0"],
        ),
        study_case(
            "override_names_no_field",
            STUDY.replace(
                "[[experiment]]",
                "[overrides]\n\"numerics.cfll\" = [0.1]\n\n[[experiment]]",
            ),
            vec!["numerics.cfll"],
        ),
        study_case(
            "override_value_out_of_range",
            STUDY.replace(
                "[[experiment]]",
                "[overrides]\n\"numerics.cfl\" = [0.2, 1.5]\n\n[[experiment]]",
            ),
            vec!["numerics.cfl", "1.5", "0 < cfl <= 1"],
        ),
        study_case(
            "spacing_too_coarse_for_the_column",
            sedit("spacings_m = [0.008]", "spacings_m = [0.05]"),
            vec!["0.05", "too coarse"],
        ),
        study_case(
            "scene_missing",
            sedit("scene = \"scenes/ko.toml\"", "scene = \"scenes/none.toml\""),
            vec!["none.toml"],
        ),
        study_case(
            "unknown_time_unit",
            sedit("time_unit = \"s\"", "time_unit = \"hours\""),
            vec!["{study}", "time_unit", "hours"],
        ),
        study_case(
            "unknown_role",
            sedit("role = \"primary\"", "role = \"main\""),
            vec!["{study}", "role", "main", "primary"],
        ),
        study_case(
            "reference_column_missing",
            sedit("value_column = \"x_m\"", "value_column = \"z\""),
            vec!["z", "x_m"],
        ),
    ];
    let mut c = study_case("reference_empty", STUDY.into(), vec!["{ref}"]);
    c.reference = Some(String::new());
    v.push(c);
    let mut c = study_case("reference_header_only", STUDY.into(), vec!["{ref}"]);
    c.reference = Some("# provenance\nt_s,x_m\n".into());
    v.push(c);
    let mut c = study_case(
        "reference_malformed_number",
        STUDY.into(),
        vec!["{ref}", "abc"],
    );
    c.reference = Some("# p\nt_s,x_m\n0.0,0.146\n0.05,abc\n0.1,0.2\n".into());
    v.push(c);
    let mut c = study_case("reference_ragged_row", STUDY.into(), vec!["{ref}"]);
    c.reference = Some("# p\nt_s,x_m\n0.0,0.146\n0.05\n0.1,0.2\n".into());
    v.push(c);
    let mut c = study_case(
        "reference_time_not_increasing",
        STUDY.into(),
        vec!["{ref}", "increasing"],
    );
    c.reference = Some("# p\nt_s,x_m\n0.0,0.146\n0.1,0.2\n0.05,0.16\n".into());
    v.push(c);
    let mut c = study_case(
        "bad_scene_in_a_study",
        STUDY.into(),
        vec!["{scene}", "numerics.cfl"],
    );
    c.scene = Some(common::exp1_text().replace("[fluid]", "[numerics]\ncfl = 0.0\n\n[fluid]"));
    v.push(c);
    // Exit 2 before any case runs; the message does not name the folder yet
    // (see `an_unwritable_reports_folder_is_named`).
    let mut c = study_case(
        "unwritable_reports_folder",
        STUDY.into(),
        vec!["Not a directory"],
    );
    c.reports_is_a_file = true;
    c.names_file = false;
    v.push(c);
    let mut c = study_case(
        "no_such_study",
        STUDY.into(),
        vec!["no such study 'bda'", "bad"],
    );
    c.arg = "bda";
    v.push(c);
    v
}

#[test]
fn bad_studies_fail_before_any_case_runs_and_say_where() {
    let cases = study_cases();
    assert!(cases.len() >= 20);
    let xtask = common::binary("xtask", "xtask");
    let mut failures = Vec::new();
    for c in &cases {
        let root = common::temp(&format!("bad-study-{}", c.name));
        let studies = root.join("studies");
        std::fs::create_dir_all(studies.join("scenes")).unwrap();
        std::fs::create_dir_all(root.join("xtask")).unwrap();
        let study: PathBuf = studies.join("bad.toml");
        std::fs::write(&study, &c.study).unwrap();
        let reference = studies.join("ref.csv");
        if let Some(r) = &c.reference {
            std::fs::write(&reference, r).unwrap();
        }
        let scene = studies.join("scenes/ko.toml");
        std::fs::write(&scene, c.scene.clone().unwrap_or_else(common::exp1_text)).unwrap();
        let reports = root.join("reports");
        if c.reports_is_a_file {
            std::fs::write(&reports, "not a folder").unwrap();
        }
        let out = Command::new(&xtask)
            .args(["study", c.arg, "--quiet"])
            .env("CARGO_MANIFEST_DIR", root.join("xtask"))
            .stdin(Stdio::null())
            .output()
            .unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        let fill = |s: &str| {
            s.replace("{study}", &study.display().to_string())
                .replace("{ref}", &reference.display().to_string())
                .replace("{scene}", &scene.display().to_string())
                .replace("{reports}", &reports.display().to_string())
        };
        let mut why = Vec::new();
        if out.status.code() != Some(2) {
            why.push(format!("exit {:?}, expected 2", out.status.code()));
        }
        for w in &c.says {
            if !stderr.contains(&fill(w)) {
                why.push(format!("missing {:?}", fill(w)));
            }
        }
        if c.names_file && !names_a_file(&stderr, &root) {
            why.push("no file under the study root is named".into());
        }
        if reports.join("bad/cases").exists() && reports.is_dir() {
            let n = std::fs::read_dir(reports.join("bad/cases")).map_or(0, |r| r.count());
            if n > 0 {
                why.push(format!("{n} case folders were written"));
            }
        }
        if !why.is_empty() {
            failures.push(format!(
                "{}: {}\n  stderr: {stderr}",
                c.name,
                why.join("; ")
            ));
        }
    }
    assert!(failures.is_empty(), "{}", failures.join("\n"));
}

/// An output folder that cannot be created is named (the runner once
/// printed `Not a directory (os error 20)` alone).
#[test]
fn an_unwritable_reports_folder_is_named() {
    let root = common::temp("bad-study-reports-named");
    std::fs::create_dir_all(root.join("studies/scenes")).unwrap();
    std::fs::create_dir_all(root.join("xtask")).unwrap();
    std::fs::write(root.join("studies/bad.toml"), STUDY).unwrap();
    std::fs::write(root.join("studies/ref.csv"), REF).unwrap();
    std::fs::write(root.join("studies/scenes/ko.toml"), common::exp1_text()).unwrap();
    std::fs::write(root.join("reports"), "not a folder").unwrap();
    let out = Command::new(common::binary("xtask", "xtask"))
        .args(["study", "bad", "--quiet"])
        .env("CARGO_MANIFEST_DIR", root.join("xtask"))
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&root.join("reports").display().to_string()),
        "{stderr}"
    );
}

fn names_a_file(stderr: &str, root: &Path) -> bool {
    stderr.contains(&root.display().to_string())
}
