//! Bad scene input, the cases of the issue's catalogue that `cli.rs` and the
//! io crate's own tests do not cover end to end: each must give a non-zero
//! exit (2) and an error naming the file, the field and what is allowed,
//! before any step runs, through the `isph` binary (`isph check` /
//! `isph run`). Bad study files: `xtask/tests/bad_input.rs`.

use isph_harness::testing as common;

use std::path::PathBuf;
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
    let isph = PathBuf::from(env!("CARGO_BIN_EXE_isph"));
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
