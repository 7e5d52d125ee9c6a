//! Faults: a scene or setting that provokes each one, checked for detection
//! (step, time, particle, cause), for a clear end of the run, and for what
//! was recorded before it being kept: in the `RunOutput` (library) and in the
//! run folder the `isph` binary writes. Small cases (dr = 0.008 m, short end
//! times): seconds each in release.
//!
//! The solver's `RunFault::step` counts steps as follows (asserted below):
//! a fault found after a step's position update (non-finite value, water
//! leaving the tank, wall crossing) carries that step's number, so the step
//! log holds `step - 1` records (and `summary.steps` = `step` counts the
//! failed one); a PPE divergence and a time-step collapse are found before
//! the step counts, so the log holds `step` records.

use isph_harness::testing as common;

use isph_solver::{KernelKind, Quiet, RunOutput, RunSettings, Scene};
use std::path::{Path, PathBuf};
use std::process::Command;

const DR: f64 = 0.008;

fn exp1_path() -> PathBuf {
    common::workspace().join("studies/scenes/koshizuka_oka_1996.toml")
}

fn scene(sets: &[&str]) -> Scene {
    let overrides: Vec<_> = sets
        .iter()
        .map(|s| isph_io::parse_override(s).unwrap())
        .collect();
    isph_io::load_scene_with_overrides(&exp1_path(), &overrides).unwrap_or_else(|e| panic!("{e}"))
}

fn run(sets: &[&str], end: f64) -> RunOutput {
    let settings = RunSettings {
        spacing_m: DR,
        kernel: KernelKind::Cubic,
        end_time_s: Some(end),
    };
    isph_solver::run(&scene(sets), &settings, &mut Quiet).unwrap()
}

/// What the run recorded up to the fault is consistent with the fault.
fn assert_kept_until(out: &RunOutput, log_len: usize) {
    let f = out.fault.as_ref().unwrap();
    assert_eq!(
        out.steps.len(),
        log_len,
        "step log vs fault at step {}",
        f.step
    );
    // The summary counts the step that failed, if it was counted.
    assert_eq!(out.summary.steps, f.step);
    assert_eq!(out.summary.t_reached_s, f.t_s);
    assert!(f.t_s < out.summary.end_time_s, "fault at {} s", f.t_s);
    assert!(!out.samples.is_empty(), "the t = 0 sample at least");
    for s in &out.samples {
        assert!(
            s.t_s <= f.t_s + 1e-12,
            "sample at {} after the fault",
            s.t_s
        );
        assert!(s.values.iter().all(|v| v.is_finite()), "{s:?}");
    }
    if let Some(last) = out.steps.last() {
        assert!(last.t_s <= f.t_s + 1e-12);
    }
}

/// `isph run` on experiment 1 with `sets`; (exit code, stderr, out folder).
fn cli(name: &str, sets: &[&str], end: f64) -> (i32, String, PathBuf) {
    let dir = common::temp(&format!("fault-{name}"));
    let out = dir.join("out");
    let mut cmd = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_isph")));
    cmd.arg("run")
        .arg(exp1_path())
        .args(["--spacing", &DR.to_string(), "--kernel", "cubic"])
        .args(["--end-time", &end.to_string()])
        .arg("--out")
        .arg(&out);
    for s in sets {
        cmd.args(["--set", s]);
    }
    let o = cmd.output().unwrap();
    (
        o.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&o.stderr).into_owned(),
        out,
    )
}

/// The run folder of a faulted run: complete files, the samples up to the
/// fault, the fault in summary.json, nothing half-written.
fn assert_folder_keeps(out_dir: &Path, lib: &RunOutput) {
    let f = lib.fault.as_ref().unwrap();
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out_dir.join("summary.json")).unwrap())
            .unwrap();
    let rec = &summary["fault"];
    // The binary runs the same case: bit-identical, so the same fault.
    assert_eq!(rec["step"].as_u64(), Some(f.step as u64), "{rec}");
    assert_eq!(rec["t_s"].as_f64(), Some(f.t_s), "{rec}");
    assert_eq!(rec["particle"].as_u64(), f.particle.map(u64::from), "{rec}");
    assert_eq!(rec["cause"].as_str(), Some(f.cause.as_str()));
    let series = std::fs::read_to_string(out_dir.join("timeseries.csv")).unwrap();
    let rows = series
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("t_s"))
        .count();
    assert_eq!(rows, lib.samples.len(), "samples kept in timeseries.csv");
    let steps = std::fs::read_to_string(out_dir.join("steps.csv")).unwrap();
    assert_eq!(
        steps.lines().count(),
        lib.steps.len() + 1,
        "header + every step"
    );
    for p in common::walk(out_dir) {
        let name = p.to_string_lossy();
        assert!(
            !name.ends_with(".tmp") && !name.ends_with(".partial"),
            "half-written file left: {name}"
        );
    }
}

#[test]
fn non_finite_values_stop_the_run_with_step_time_and_cause() {
    // An absurd gravity (1e150 m/s^2) with the time-step floor out of the
    // way: the force bound gives dt ~ 1e-76 s, the PPE source
    // (rho0 - rho*) / (rho0 dt^2) overflows within a few dozen steps.
    let sets = ["fluid.gravity_m_s2=1e150", "numerics.dt_min_s=1e-300"];
    let out = run(&sets, 0.3);
    let f = out.fault.clone().expect("a fault");
    assert!(f.cause.contains("not finite"), "{f}");
    assert!(f.step >= 1, "found after some steps: {f}");
    // Found in the PPE solve, before the step counts.
    assert_kept_until(&out, f.step);

    let (code, stderr, dir) = cli("nan", &sets, 0.3);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains(&format!("fault at step {}", f.step)) && stderr.contains("not finite"),
        "{stderr}"
    );
    assert_folder_keeps(&dir, &out);
}

/// A PPE divergence names a particle (the first whose pressure or PPE
/// source is non-finite, or the largest |source|), as the other faults do.
#[test]
fn a_diverged_ppe_solve_names_a_particle() {
    let out = run(
        &["fluid.gravity_m_s2=1e150", "numerics.dt_min_s=1e-300"],
        0.3,
    );
    let f = out.fault.expect("a fault");
    assert!(f.cause.contains("PPE solve diverged"), "{f}");
    let p = f.particle.expect("a particle is named") as usize;
    assert!(p < out.summary.particles.total, "{f}");
    assert!(f.cause.contains("particle: "), "{f}");
}

/// A 0.3 m long tank with walls as high as the water (0.1 m): the surge
/// runs up the right wall and over it within ~0.35 s.
const LOW_WALLS: [&str; 5] = [
    "tank.length_m=0.3",
    "tank.height_m=0.1",
    "column.height_m=0.1",
    "probes.pressure[0].x_m=0.3",
    "probes.gauges_x_m=[0.2]",
];

#[test]
fn water_leaving_a_tank_with_outflow_error_is_a_fault_naming_the_particle() {
    let mut sets = LOW_WALLS.to_vec();
    sets.push("tank.outflow=error");
    let out = run(&sets, 0.6);
    let f = out.fault.clone().expect("a fault");
    assert!(
        f.cause.contains("left the tank") && f.cause.contains("\"error\""),
        "{f}"
    );
    let id = f.particle.expect("the particle is named");
    assert!((id as usize) < out.summary.particles.total);
    // The position in the cause is outside the tank: past a side wall row.
    let at = f.cause.split_once("at (").unwrap().1;
    let (x, y) = at.split_once(')').unwrap().0.split_once(", ").unwrap();
    let (x, y): (f64, f64) = (x.parse().unwrap(), y.trim().parse().unwrap());
    assert!(!(-DR..=0.3 + DR).contains(&x), "x = {x}");
    assert!(y >= 0.1 - 2.0 * DR, "over the wall top: y = {y}");
    assert!(f.t_s > 0.1, "not before the surge can reach the wall: {f}");
    assert_kept_until(&out, f.step - 1);
    assert_eq!(out.summary.particles_left_tank, 0);

    // What the scene allows ("remove") runs on and counts what left.
    let mut allowed = LOW_WALLS.to_vec();
    allowed.push("tank.outflow=remove");
    let free = run(&allowed, 0.4);
    assert!(free.fault.is_none(), "{:?}", free.fault);
    assert!(free.summary.particles_left_tank > 0);
    let m = free.summary.mass_left_tank_kg_per_m / free.summary.particles_left_tank as f64;
    // Every removed particle has the lattice mass, ~ rho0 dr^2 (within 5 %).
    assert!((m / (1000.0 * DR * DR) - 1.0).abs() < 0.05, "{m}");

    let (code, stderr, dir) = cli("outflow", &sets, 0.6);
    assert_eq!(code, 1, "{stderr}");
    assert!(
        stderr.contains(&format!("particle {id}")) && stderr.contains("left the tank"),
        "{stderr}"
    );
    assert_folder_keeps(&dir, &out);
}

#[test]
fn an_unconverged_ppe_is_a_counted_warning_not_a_crash() {
    // One BiCGSTAB iteration cannot reach a relative residual of 1e-6.
    let end = 0.05;
    let out = run(&["numerics.ppe_max_iterations=1"], end);
    assert!(out.fault.is_none(), "{:?}", out.fault);
    assert_eq!(out.summary.t_reached_s, end);
    assert!(out.summary.steps > 0);
    assert_eq!(out.summary.ppe_unconverged_steps, out.summary.steps);
    for s in &out.steps {
        assert!(!s.ppe_converged && s.ppe_iterations <= 1, "{s:?}");
        assert!(s.ppe_residual > 1e-6, "{s:?}");
    }
    // The default limit converges on every step of the same case.
    let good = run(&[], end);
    assert_eq!(good.summary.ppe_unconverged_steps, 0);

    let (code, stderr, dir) = cli("ppe", &["numerics.ppe_max_iterations=1"], end);
    assert_eq!(code, 0, "{stderr}");
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(
        summary["ppe_unconverged_steps"].as_u64(),
        Some(out.summary.steps as u64)
    );
    assert!(summary.get("fault").is_none());
    let steps = std::fs::read_to_string(dir.join("steps.csv")).unwrap();
    let header: Vec<&str> = steps.lines().next().unwrap().split(',').collect();
    let k = header.iter().position(|h| *h == "ppe_converged").unwrap();
    let unconverged = steps
        .lines()
        .skip(1)
        .filter(|l| {
            let v = l.split(',').nth(k).unwrap();
            v == "false" || v == "0"
        })
        .count();
    assert_eq!(
        unconverged, out.summary.steps,
        "every step logged as unconverged"
    );
}

#[test]
fn a_time_step_below_the_floor_is_a_fault_naming_the_fastest_particle() {
    // dt_max = 1 ms and the floor at 0.9 ms: the CFL bound 0.05 h / |u|
    // drops below the floor once |u| > 0.05 * 0.0096 / 0.0009 = 0.53 m/s,
    // ~0.05 s into the collapse.
    let sets = ["numerics.cfl=0.05", "numerics.dt_min_s=9e-4"];
    let out = run(&sets, 0.3);
    let f = out.fault.clone().expect("a fault");
    assert!(
        f.cause.contains("time step collapsed") && f.cause.contains("numerics.dt_min_s"),
        "{f}"
    );
    assert!(f.particle.is_some(), "the fastest particle is named: {f}");
    let dt: f64 = f
        .cause
        .split("collapsed to ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(dt < 9e-4 && dt > 0.0, "{dt}");
    // Its fastest speed satisfies the CFL bound it broke: 0.05 h / u = dt.
    let speed: f64 = f
        .cause
        .split("particle: ")
        .nth(1)
        .unwrap()
        .split(' ')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    let h = 1.2 * DR;
    assert!(
        ((0.05 * h / speed) / dt - 1.0).abs() < 1e-2,
        "dt {dt} vs 0.05 h / {speed}"
    );
    assert!(f.t_s > 0.01 && f.t_s < 0.2, "{f}");
    assert_kept_until(&out, f.step);

    let (code, stderr, dir) = cli("dt", &sets, 0.3);
    assert_eq!(code, 1, "{stderr}");
    assert!(stderr.contains("time step collapsed"), "{stderr}");
    assert_folder_keeps(&dir, &out);
}
