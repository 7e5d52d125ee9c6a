//! Running cases in parallel: `jobs` cases at a time through
//! `team::fan_out` (plain threads, each case in its own rayon pool),
//! indicatif bars (one overall, one per running case), atomic case folders,
//! failures recorded and never stopping the other cases.

use crate::case::Case;
use crate::claim::{self, Acquired};
use crate::store;
use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};
use isph_solver::{
    Observer, RunOutput, RunSettings, Sample, Scene, SceneError, Snapshot, StepRecord,
};
use std::io::IsTerminal;
use std::path::Path;
use std::sync::Mutex;
use std::time::Instant;

/// The solver entry point (a parameter so that tests can run the pipeline
/// on a synthetic solver).
pub type RunFn<'a> = dyn Fn(&Scene, &RunSettings, &mut dyn Observer) -> Result<RunOutput, Vec<SceneError>>
    + Sync
    + 'a;

#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// A complete folder existed; not recomputed.
    Cached,
    /// Ran to the end (fault = None) or until a fault, kept in its folder.
    Ran { wall_s: f64, fault: Option<String> },
    /// Could not run or could not be written; no folder was published.
    Failed(String),
    /// Could not be written because of the machine (disk full, quota,
    /// read-only or failing file system): the message names the file.
    Environment(String),
    /// Claimed by another run (another array task, another user's run)
    /// that is computing it now: left to that run.
    Busy(String),
    /// Not started: an earlier case hit an environment failure.
    NotStarted,
}

#[derive(Clone, Debug)]
pub struct CaseResult {
    pub id: String,
    pub label: String,
    pub outcome: Outcome,
}

struct CaseObserver {
    bar: ProgressBar,
    snapshots: Vec<Snapshot>,
    steps: u64,
}

impl Observer for CaseObserver {
    fn on_step(&mut self, record: &StepRecord, _end_time_s: f64) {
        self.steps += 1;
        self.bar
            .set_position((record.t_s * 1000.0).round().max(0.0) as u64);
        if self.steps.is_multiple_of(16) {
            self.bar.set_message(format!(
                "step {} dt {:.2e} s ppe {}",
                record.step, record.dt_s, record.ppe_iterations
            ));
        }
    }
    fn on_sample(&mut self, _sample: &Sample) {}
    fn on_snapshot(&mut self, snapshot: &Snapshot) {
        self.snapshots.push(snapshot.clone());
    }
}

fn panic_text(p: Box<dyn std::any::Any + Send>) -> String {
    if let Some(s) = p.downcast_ref::<&str>() {
        s.to_string()
    } else if let Some(s) = p.downcast_ref::<String>() {
        s.clone()
    } else {
        "unknown panic".to_string()
    }
}

/// The solver threads each case gets when `jobs` cases run at once.
pub fn threads_per_case(jobs: usize) -> usize {
    let cpus = isph_harness::machine::logical_cpus();
    (cpus / jobs.max(1)).max(1)
}

/// What a run's result means for its case: published, refused, panicked,
/// or its folder not written (an environment error stops the study).
fn outcome_of(
    res: std::thread::Result<Result<RunOutput, Vec<SceneError>>>,
    wall: f64,
    cases_root: &Path,
    case: &Case,
    snapshots: &[Snapshot],
    stop_env: &std::sync::atomic::AtomicBool,
) -> Outcome {
    match res {
        Err(p) => Outcome::Failed(format!("solver panicked: {}", panic_text(p))),
        Ok(Err(errs)) => Outcome::Failed(format!(
            "the solver refused the case: {}",
            errs.iter()
                .map(|e| e.to_string())
                .collect::<Vec<_>>()
                .join("; ")
        )),
        Ok(Ok(out)) => {
            let wall_s = if out.summary.wall_time.total_s > 0.0 {
                out.summary.wall_time.total_s
            } else {
                wall
            };
            match store::publish_case(cases_root, case, &out, snapshots, wall_s) {
                Ok(_) => Outcome::Ran {
                    wall_s,
                    fault: out.fault.as_ref().map(|f| f.to_string()),
                },
                Err(e) if crate::error::is_environment_io(&e) => {
                    stop_env.store(true, std::sync::atomic::Ordering::SeqCst);
                    Outcome::Environment(format!(
                        "case {} ({}): could not write the case folder: {e}",
                        case.id,
                        case.label()
                    ))
                }
                Err(e) => Outcome::Failed(format!("could not write the case folder: {e}")),
            }
        }
    }
}

/// A case's line in the log.
fn outcome_text(outcome: &Outcome) -> String {
    match outcome {
        Outcome::Ran {
            wall_s,
            fault: None,
        } => format!("done in {wall_s:.1} s"),
        Outcome::Ran {
            wall_s,
            fault: Some(f),
        } => format!("FAULT after {wall_s:.1} s: {f}"),
        Outcome::Failed(m) | Outcome::Environment(m) => format!("FAILED: {m}"),
        Outcome::Cached => "cached".into(),
        Outcome::Busy(m) => format!("skipped: {m}"),
        Outcome::NotStarted => "not started".into(),
    }
}

/// Run every case not yet complete (all with `force`), `jobs` at a time,
/// each case with `threads` solver threads (default: the CPUs shared among
/// the jobs). Each case is claimed first (`claim`): a case another live run
/// has claimed is left to it (`Outcome::Busy`), a case found complete once
/// claimed is not recomputed. After an environment failure (disk full...)
/// no further case starts.
pub fn run_cases(
    cases: &[Case],
    cases_root: &Path,
    force: bool,
    jobs: usize,
    threads: Option<usize>,
    run: &RunFn<'_>,
    progress: bool,
) -> Vec<CaseResult> {
    let _ = std::fs::create_dir_all(cases_root);
    store::clean_stale(cases_root);
    let tty = progress && std::io::stderr().is_terminal();
    let mp = MultiProgress::with_draw_target(if tty {
        ProgressDrawTarget::stderr()
    } else {
        ProgressDrawTarget::hidden()
    });
    let todo: Vec<&Case> = cases
        .iter()
        .filter(|c| force || !store::is_complete(cases_root, &c.id))
        .collect();
    let mut results: Vec<CaseResult> = cases
        .iter()
        .filter(|c| !force && store::is_complete(cases_root, &c.id))
        .map(|c| CaseResult {
            id: c.id.clone(),
            label: c.label(),
            outcome: Outcome::Cached,
        })
        .collect();
    let overall = mp.add(ProgressBar::new(todo.len() as u64));
    overall.set_style(
        ProgressStyle::with_template("{prefix:>10} [{bar:30.cyan/blue}] {pos}/{len} cases, {elapsed_precise} elapsed, ETA {eta}")
            .unwrap()
            .progress_chars("=> "),
    );
    overall.set_prefix("study");
    let line_style = ProgressStyle::with_template(
        "{prefix:>10} {bar:20.green/white} t = {pos:>4}/{len} ms  ETA {eta:>4}  {msg}",
    )
    .unwrap()
    .progress_chars("=> ");
    if progress && !tty {
        eprintln!(
            "{} cases to run, {} already complete",
            todo.len(),
            results.len()
        );
    }
    // Finest (most expensive) first, for a better balance across workers.
    let mut order = todo.clone();
    order.sort_by(|a, b| a.spacing_m.total_cmp(&b.spacing_m));
    let log = Mutex::new(());
    // The solver's threads per case: the CPUs shared among the cases that
    // run at once (the solver's helper threads spin, so more threads than
    // CPUs would only take turns).
    let threads_per_case = threads.unwrap_or_else(|| threads_per_case(jobs)).max(1);
    let beats = claim::Heartbeat::default();
    claim::release_on_sigterm();
    let stop_env = std::sync::atomic::AtomicBool::new(false);
    let say = |case: &Case, text: &str| {
        let _g = log.lock();
        if tty {
            let _ = mp.println(format!("{}: {text}", case.label()));
        } else if progress {
            eprintln!("{}: {text}", case.label());
        }
    };
    let result = |case: &Case, outcome: Outcome| CaseResult {
        id: case.id.clone(),
        label: case.label(),
        outcome,
    };
    let run_one = |case: &&Case| -> CaseResult {
        if stop_env.load(std::sync::atomic::Ordering::SeqCst) {
            return result(case, Outcome::NotStarted);
        }
        // Claim it; once claimed, another run may have finished it meanwhile.
        let _claim = match claim::acquire(cases_root, &case.id, &beats) {
            Ok(Acquired::Mine(c)) => c,
            Ok(Acquired::HeldBy(info)) => {
                let d = info.describe();
                say(case, &format!("skipped: running elsewhere, {d}"));
                return result(case, Outcome::Busy(d));
            }
            Err(e) => {
                let env = crate::error::is_environment_io(&e);
                let m = format!("case {} ({}): {e}", case.id, case.label());
                say(case, &format!("FAILED: {m}"));
                if env {
                    stop_env.store(true, std::sync::atomic::Ordering::SeqCst);
                    return result(case, Outcome::Environment(m));
                }
                return result(case, Outcome::Failed(m));
            }
        };
        if !force && store::is_complete(cases_root, &case.id) {
            say(case, "complete (finished by another run meanwhile)");
            return result(case, Outcome::Cached);
        }
        let bar = mp.insert_before(
            &overall,
            ProgressBar::new((case.end_time_s * 1000.0).round() as u64),
        );
        bar.set_style(line_style.clone());
        bar.set_prefix(format!(
            "{} {} {}",
            case.experiment_key,
            case.kernel.name(),
            case.spacing_m
        ));
        let mut obs = CaseObserver {
            bar: bar.clone(),
            snapshots: Vec::new(),
            steps: 0,
        };
        let settings = RunSettings {
            spacing_m: case.spacing_m,
            kernel: case.kernel,
            end_time_s: Some(case.end_time_s),
        };
        let start = Instant::now();
        let res = std::panic::catch_unwind(std::panic::AssertUnwindSafe(|| {
            run(&case.scene, &settings, &mut obs)
        }));
        let wall = start.elapsed().as_secs_f64();
        let outcome = outcome_of(res, wall, cases_root, case, &obs.snapshots, &stop_env);
        bar.finish_and_clear();
        mp.remove(&bar);
        overall.inc(1);
        let text = outcome_text(&outcome);
        say(case, &text);
        result(case, outcome)
    };
    // `jobs` cases at a time, each with its own threads (see `fan_out`);
    // meanwhile a thread touches the claims held.
    let stop = std::sync::atomic::AtomicBool::new(false);
    let ran = std::thread::scope(|s| {
        s.spawn(|| beats.run(&stop));
        let ran = isph_solver::team::fan_out(&order, jobs, threads_per_case, run_one);
        stop.store(true, std::sync::atomic::Ordering::Relaxed);
        ran
    });
    overall.finish_and_clear();
    results.extend(ran);
    results
}
