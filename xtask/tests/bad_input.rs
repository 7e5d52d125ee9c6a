//! Bad study input: each must give a non-zero exit (2) and an error naming
//! the file, the field and what is allowed, before any case runs, through
//! the real study runner (`xtask study`) in a temp copy of the repository
//! layout. Bad scenes: `crates/cli/tests/bad_input.rs`.

use isph_harness::testing as common;

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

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
    let xtask = PathBuf::from(env!("CARGO_BIN_EXE_xtask"));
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
        if reports.join("cases").exists() && reports.is_dir() {
            let n = std::fs::read_dir(reports.join("cases")).map_or(0, |r| r.count());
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
    let out = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_xtask")))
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
