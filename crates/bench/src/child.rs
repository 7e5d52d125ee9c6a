//! One bench case in a child process, so that its peak memory (VmHWM of
//! /proc/self/status, read by the child after its run) is its own and no case
//! disturbs the next one's heap. The parent re-executes its own binary with
//! the hidden first argument [`CHILD_ARG`], a case file and a result file.

use isph_solver::{KernelKind, RunSettings, StepRecord, StepsByBound, Summary};
use serde::{Deserialize, Serialize};
use std::ffi::OsString;
use std::path::{Path, PathBuf};
use std::process::{Command, ExitCode};
use std::time::Instant;

/// Hidden first argument that turns the binary into a bench child.
pub const CHILD_ARG: &str = "__isph-bench-case";

/// What a child runs.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaseSpec {
    pub scene: PathBuf,
    pub spacing_m: f64,
    pub kernel: KernelKind,
    pub end_time_s: Option<f64>,
    /// Scene overrides, `key=value` as for `isph run --set`.
    #[serde(default)]
    pub overrides: Vec<String>,
}

/// What a child reports.
#[derive(Clone, Debug, Serialize, Deserialize)]
pub struct ChildResult {
    pub summary: Summary,
    /// Sample times (s) and the surge front (m).
    pub t_s: Vec<f64>,
    pub front_x_m: Vec<f64>,
    /// Peak resident set of the child (kB), VmHWM.
    pub vm_hwm_kb: Option<u64>,
    /// Wall time of the whole child from before the scene is read (s).
    pub process_s: f64,
    pub fault: Option<String>,
    /// Where the steps come from: the bound that set dt, per phase of the
    /// flow (`step_phases`).
    #[serde(default)]
    pub step_phases: Vec<StepPhase>,
}

/// The steps of one phase of a run, by the bound that set their dt.
#[derive(Clone, Debug, Default, Serialize, Deserialize, PartialEq)]
pub struct StepPhase {
    pub name: String,
    pub t_from_s: f64,
    pub t_to_s: f64,
    pub steps: StepsByBound,
    pub dt_mean_s: f64,
    pub dt_min_s: f64,
}

impl StepPhase {
    pub fn total(&self) -> usize {
        self.steps.total()
    }
}

/// The first sample time at which the surge front is within half a spacing
/// of the right wall, if it gets there.
pub fn front_at_wall_s(t_s: &[f64], front_x_m: &[f64], tank_length_m: f64, dr: f64) -> Option<f64> {
    t_s.iter()
        .zip(front_x_m)
        .find(|(_, x)| **x >= tank_length_m - 0.5 * dr)
        .map(|(t, _)| *t)
}

/// The run's steps in two phases of a dam break: the collapse, until the
/// front reaches the right wall, and the impact and after (one phase when
/// the front never gets there).
pub fn step_phases(steps: &[StepRecord], wall_s: Option<f64>) -> Vec<StepPhase> {
    let end = steps.last().map_or(0.0, |s| s.t_s);
    let phase = |name: &str, from: f64, to: f64, last: bool| {
        // a step belongs to the phase its end time falls in
        let sel: Vec<StepRecord> = steps
            .iter()
            .filter(|s| s.t_s > from && (s.t_s <= to || last))
            .copied()
            .collect();
        let n = sel.len().max(1) as f64;
        StepPhase {
            name: name.to_string(),
            t_from_s: from,
            t_to_s: to,
            steps: StepsByBound::of(&sel),
            dt_mean_s: sel.iter().map(|s| s.dt_s).sum::<f64>() / n,
            dt_min_s: sel.iter().map(|s| s.dt_s).fold(f64::INFINITY, f64::min),
        }
    };
    match wall_s {
        Some(tw) if tw < end => vec![
            phase("collapse (front short of the right wall)", 0.0, tw, false),
            phase("impact on the right wall and after", tw, end, true),
        ],
        _ => vec![phase(
            "whole run (the front never reaches the right wall)",
            0.0,
            end,
            true,
        )],
    }
}

/// The largest peak resident set of `runs` (MB), NaN if none was read.
pub fn peak_mb(runs: &[ChildResult]) -> f64 {
    runs.iter()
        .filter_map(|r| r.vm_hwm_kb)
        .max()
        .map_or(f64::NAN, |kb| kb as f64 / 1024.0)
}

/// `n` runs of `spec` in children of `exe` (None: this binary), tagged
/// `<tag>-<k>`; `each` is told of every run (its index and result).
pub fn repeat(
    exe: Option<&Path>,
    spec: &CaseSpec,
    work: &Path,
    tag: &str,
    n: usize,
    each: impl Fn(usize, &ChildResult),
) -> Result<Vec<ChildResult>, String> {
    let mut runs = Vec::new();
    for k in 0..n {
        let r = run_child(exe, spec, work, &format!("{tag}-{k}"), &[], &[])?;
        each(k, &r);
        runs.push(r);
    }
    Ok(runs)
}

/// A value in kB from /proc/self/status text (e.g. "VmHWM:   12345 kB").
pub fn status_kb(status: &str, key: &str) -> Option<u64> {
    status.lines().find_map(|l| {
        let rest = l.strip_prefix(key)?.strip_prefix(':')?;
        rest.split_whitespace().next()?.parse().ok()
    })
}

fn run_spec(spec: &CaseSpec) -> Result<ChildResult, String> {
    let start = Instant::now();
    let overrides = spec
        .overrides
        .iter()
        .map(|o| isph_io::parse_override(o))
        .collect::<Result<Vec<_>, _>>()?;
    let scene =
        isph_io::load_scene_with_overrides(&spec.scene, &overrides).map_err(|e| e.to_string())?;
    let settings = RunSettings {
        spacing_m: spec.spacing_m,
        kernel: spec.kernel,
        end_time_s: spec.end_time_s,
    };
    let out = isph_solver::run(&scene, &settings, &mut isph_solver::Quiet).map_err(|errs| {
        errs.iter()
            .map(|e| format!("{}: {}", e.field, e.message))
            .collect::<Vec<_>>()
            .join("; ")
    })?;
    let k = out
        .probe_names
        .iter()
        .position(|n| n == "front_x_m")
        .ok_or("the scene has no front probe")?;
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    let t_s: Vec<f64> = out.samples.iter().map(|s| s.t_s).collect();
    let front_x_m: Vec<f64> = out.samples.iter().map(|s| s.values[k]).collect();
    let wall = front_at_wall_s(&t_s, &front_x_m, scene.tank.length_m, spec.spacing_m);
    Ok(ChildResult {
        step_phases: step_phases(&out.steps, wall),
        t_s,
        front_x_m,
        summary: out.summary,
        vm_hwm_kb: status_kb(&status, "VmHWM"),
        process_s: start.elapsed().as_secs_f64(),
        fault: out.fault.map(|f| f.to_string()),
    })
}

/// Call first thing in `main` of any binary that runs [`crate::run_bench`]:
/// if the process is a bench child, run the case and return its exit code.
pub fn child_main_from_args() -> Option<ExitCode> {
    let args: Vec<String> = std::env::args().collect();
    if args.get(1).map(String::as_str) != Some(CHILD_ARG) {
        return None;
    }
    let code = (|| -> Result<(), String> {
        let (spec_path, out_path) = match (args.get(2), args.get(3)) {
            (Some(a), Some(b)) => (a, b),
            _ => return Err(format!("usage: {CHILD_ARG} <case.json> <result.json>")),
        };
        let text = std::fs::read_to_string(spec_path).map_err(|e| format!("{spec_path}: {e}"))?;
        let spec: CaseSpec = serde_json::from_str(&text).map_err(|e| e.to_string())?;
        let result = run_spec(&spec)?;
        let json = serde_json::to_vec(&result).map_err(|e| e.to_string())?;
        isph_io::write_atomic(Path::new(out_path), &json).map_err(|e| e.to_string())
    })();
    Some(match code {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("bench child: {e}");
            ExitCode::from(3)
        }
    })
}

/// Run `spec` in a child: `prefix` (e.g. valgrind and its options) then
/// `exe`, another bench binary (an older build, timed beside this one:
/// `cargo xtask bench --before`), or this one (None). Returns the child's
/// result; its files are `<tag>.*` in `work`.
pub fn run_child(
    exe: Option<&Path>,
    spec: &CaseSpec,
    work: &Path,
    tag: &str,
    prefix: &[String],
    envs: &[(&str, &str)],
) -> Result<ChildResult, String> {
    let this = std::env::current_exe().map_err(|e| format!("current executable: {e}"))?;
    let exe = exe.unwrap_or(&this);
    std::fs::create_dir_all(work).map_err(|e| format!("{}: {e}", work.display()))?;
    let spec_path = work.join(format!("{tag}.case.json"));
    let out_path = work.join(format!("{tag}.result.json"));
    let _ = std::fs::remove_file(&out_path);
    std::fs::write(&spec_path, serde_json::to_vec_pretty(spec).unwrap())
        .map_err(|e| format!("{}: {e}", spec_path.display()))?;
    // the prefix's tool runs the binary, or the binary runs itself
    let mut argv: Vec<OsString> = prefix.iter().map(OsString::from).collect();
    argv.push(exe.into());
    let mut cmd = Command::new(&argv[0]);
    cmd.args(&argv[1..])
        .arg(CHILD_ARG)
        .arg(&spec_path)
        .arg(&out_path);
    let output = cmd
        .envs(envs.iter().copied())
        .output()
        .map_err(|e| format!("cannot start {}: {e}", exe.display()))?;
    if !output.status.success() {
        return Err(format!(
            "bench child {tag} failed ({}): {}{}",
            output.status,
            String::from_utf8_lossy(&output.stderr).trim(),
            if output.status.code() == Some(2) {
                " -- does this binary's main call isph_bench::child_main_from_args() first?"
            } else {
                ""
            }
        ));
    }
    let text = std::fs::read(&out_path).map_err(|e| format!("{}: {e}", out_path.display()))?;
    serde_json::from_slice(&text).map_err(|e| format!("{}: {e}", out_path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;
    use isph_solver::DtBound;

    #[test]
    fn reads_the_high_water_mark() {
        let s = "Name:\tx\nVmPeak:\t  200 kB\nVmHWM:\t   12345 kB\nVmRSS:\t 100 kB\n";
        assert_eq!(status_kb(s, "VmHWM"), Some(12345));
        assert_eq!(status_kb(s, "VmRSS"), Some(100));
        assert_eq!(status_kb(s, "VmSwap"), None);
    }

    fn step(k: usize, t: f64, dt: f64, b: DtBound) -> StepRecord {
        StepRecord {
            step: k,
            t_s: t,
            dt_s: dt,
            ppe_iterations: 1,
            ppe_residual: 0.0,
            ppe_converged: true,
            ppe_unknowns: 1,
            free_surface_particles: 0,
            dt_bound: b,
        }
    }

    #[test]
    fn steps_split_at_the_front_reaching_the_wall() {
        let steps = [
            step(1, 0.1, 0.1, DtBound::DtMax),
            step(2, 0.2, 0.1, DtBound::Cfl),
            step(3, 0.25, 0.05, DtBound::Cfl),
            step(4, 0.3, 0.05, DtBound::Landing),
        ];
        let wall = front_at_wall_s(
            &[0.0, 0.1, 0.2, 0.3],
            &[0.1, 0.3, 0.581, 0.584],
            0.584,
            0.006,
        );
        assert_eq!(wall, Some(0.2));
        let ph = step_phases(&steps, wall);
        assert_eq!(ph.len(), 2);
        assert_eq!(
            (ph[0].steps.dt_max, ph[0].steps.cfl, ph[0].total()),
            (1, 1, 2)
        );
        assert_eq!(
            (ph[1].steps.cfl, ph[1].steps.landing, ph[1].total()),
            (1, 1, 2)
        );
        assert!((ph[1].dt_mean_s - 0.05).abs() < 1e-15 && ph[0].dt_min_s == 0.1);
        let never = step_phases(&steps, front_at_wall_s(&[0.0], &[0.1], 0.584, 0.006));
        assert_eq!((never.len(), never[0].total()), (1, 4));
    }
}
