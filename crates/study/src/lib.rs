//! `isph-study`: parameter studies over the ISPH solver. A study file
//! (TOML, `studies/<name>.toml`) declares experiments x spacings x kernels x
//! override sweeps and the reference series each probe is scored against;
//! this crate plans the cases, runs them in parallel into atomic, cached case
//! folders, scores them (docs/method.md eq. 20-21), estimates convergence, and
//! writes `reports/<study>/` (README.md, results.csv/.parquet, figures).

pub mod analysis;
pub mod case;
pub mod claim;
pub mod convergence;
pub mod error;
pub mod metrics;
pub mod nightly;
pub mod plots;
pub mod pressure;
pub mod reference;
pub mod report;
pub mod results;
pub mod runner;
pub mod slurm;
pub mod spec;
pub mod store;
pub mod verification;

use crate::analysis::ResultRow;
use crate::runner::{CaseResult, Outcome, RunFn};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::time::Instant;

pub use error::{EnvironmentError, StudyError, StudyErrors};
pub use spec::Study;

/// What `cargo xtask study` was asked.
#[derive(Clone, Debug)]
pub struct StudyOptions {
    /// The repository: studies/ and reports/ are under it.
    pub root: PathBuf,
    pub name: String,
    pub quick: bool,
    pub force: bool,
    /// (K, N), 1-based.
    pub shard: Option<(usize, usize)>,
    /// Cases run at once.
    pub jobs: usize,
    /// Progress bars / per-case lines on stderr.
    pub progress: bool,
    /// Run the cases not yet complete (false: `--report-only`, the report
    /// from the case folders present).
    pub run_cases: bool,
    /// Write results.csv/.parquet and README.md (false: `--no-report`, as
    /// a Slurm array task does; the dependent job writes the report).
    pub write_report: bool,
    /// Solver threads per case (default: the CPUs shared among the jobs).
    pub threads: Option<usize>,
}

impl StudyOptions {
    /// Run every case not yet complete and write the report, with the
    /// machine's CPUs: what `cargo xtask study <name>` does.
    pub fn new(root: &Path, name: &str) -> StudyOptions {
        StudyOptions {
            root: root.to_path_buf(),
            name: name.to_string(),
            quick: false,
            force: false,
            shard: None,
            jobs: isph_harness::machine::logical_cpus(),
            progress: true,
            run_cases: true,
            write_report: true,
            threads: None,
        }
    }
}

/// What a study run produced.
#[derive(Clone, Debug)]
pub struct StudyOutcome {
    pub out_dir: PathBuf,
    /// README.md, when written.
    pub report: Option<PathBuf>,
    pub rows: Vec<ResultRow>,
    pub cases: Vec<CaseResult>,
    pub planned: usize,
    pub wall_s: f64,
}

impl StudyOutcome {
    pub fn failures(&self) -> Vec<&CaseResult> {
        self.cases
            .iter()
            .filter(|c| {
                matches!(
                    c.outcome,
                    Outcome::Failed(_) | Outcome::Ran { fault: Some(_), .. }
                )
            })
            .collect()
    }

    /// Cases left to another run that had claimed them.
    pub fn busy(&self) -> Vec<&CaseResult> {
        self.cases
            .iter()
            .filter(|c| matches!(c.outcome, Outcome::Busy(_)))
            .collect()
    }
}

pub fn study_file(root: &Path, name: &str) -> PathBuf {
    root.join("studies").join(format!("{name}.toml"))
}

/// The case folders of every study, shared (`reports/cases/<id>/`): a case id
/// hashes all a run depends on (the scene with its overrides, spacing,
/// kernel, end time, solver source), so studies that plan the same case (a
/// study and its `--quick` run, validation and validation_stabilised, ...)
/// compute it once and read the same folder.
pub fn cases_root(root: &Path) -> PathBuf {
    root.join("reports").join("cases")
}

pub fn output_dir(root: &Path, name: &str, quick: bool) -> PathBuf {
    root.join("reports").join(if quick {
        format!("{name}-quick")
    } else {
        name.to_string()
    })
}

/// Files of `studies/` that are not study files: the nightly thresholds, the
/// input of `cargo xtask stabilisation`, the bench's fixed cases, the
/// stress task's cases and the scaling report's (`scaling.toml`).
pub const NOT_STUDIES: &[&str] = &[
    "nightly_thresholds",
    "stabilisation",
    "bench",
    "stress",
    "scaling",
];

fn available_studies(root: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(root.join("studies"))
        .map(|rd| {
            rd.flatten()
                .map(|e| e.path())
                .filter(|p| p.extension().is_some_and(|x| x == "toml"))
                .filter_map(|p| p.file_stem().map(|s| s.to_string_lossy().to_string()))
                .filter(|s| !NOT_STUDIES.contains(&s.as_str()))
                .collect()
        })
        .unwrap_or_default();
    v.sort();
    v
}

/// Load and check a study by name, before anything runs.
pub fn load_study(root: &Path, name: &str) -> Result<Study, StudyErrors> {
    let file = study_file(root, name);
    if NOT_STUDIES.contains(&name) {
        return Err(StudyError::new(
            &file,
            format!(
                "'{name}.toml' is not a study file (its first lines say which task reads it); \
                 available studies: {}",
                available_studies(root).join(", ")
            ),
        )
        .into());
    }
    if !file.is_file() {
        return Err(StudyError::new(
            &file,
            format!(
                "no such study '{name}'; available: {}",
                available_studies(root).join(", ")
            ),
        )
        .into());
    }
    Study::load(&file, root)
}

/// Run a study with the real solver.
pub fn run_study(opts: &StudyOptions) -> Result<StudyOutcome, Box<dyn std::error::Error>> {
    check_solver_hash(&opts.root)?;
    run_study_with(opts, &isph_solver::run)
}

/// Refuse to run when the solver source on disk is not the one this binary
/// was built from (a binary run without rebuilding after an edit): case ids
/// carry the built hash, so the cases would name a solver the checkout no
/// longer has.
pub fn check_solver_hash(root: &std::path::Path) -> Result<(), Box<dyn std::error::Error>> {
    let solver = root.join("crates/solver");
    if !solver.join("src").is_dir() {
        return Ok(()); // not run from a source checkout: nothing to compare
    }
    let on_disk = format!("{:016x}", isph_solver::source::source_hash_on_disk(&solver));
    if on_disk != case::solver_source_hash() {
        return Err(format!(
            "{}: the solver source hash is {on_disk}, but this binary was built from {}; \
             case ids would name the wrong solver. Rebuild (`cargo xtask ...` rebuilds), then \
             run again",
            solver.display(),
            case::solver_source_hash()
        )
        .into());
    }
    Ok(())
}

/// Run a study with a given solver entry point.
pub fn run_study_with(
    opts: &StudyOptions,
    run: &RunFn<'_>,
) -> Result<StudyOutcome, Box<dyn std::error::Error>> {
    let start = Instant::now();
    let study = load_study(&opts.root, &opts.name)?;
    let cases = case::plan(&study, opts.quick)?;
    let selected = match opts.shard {
        Some((k, n)) => case::shard(&cases, k, n),
        None => cases.clone(),
    };
    let out_dir = output_dir(&opts.root, &study.name, opts.quick);
    let cases_root = cases_root(&opts.root);
    for (dir, what) in [
        (&out_dir, "the study's output"),
        (&cases_root, "the shared case"),
    ] {
        std::fs::create_dir_all(dir)
            .map_err(|e| format!("{}: cannot create {what} folder: {e}", dir.display()))?;
    }
    store::adopt_own_cases(&out_dir.join("cases"), &cases_root)
        .map_err(|e| format!("moving the study's case folders into the shared one: {e}"))?;
    let results = if opts.run_cases {
        runner::run_cases(
            &selected,
            &cases_root,
            opts.force,
            opts.jobs,
            opts.threads,
            run,
            opts.progress,
        )
    } else {
        Vec::new()
    };
    // A full disk (or quota, or a failing file system): stop here, naming
    // the file and the case; what is finished stays and the next run resumes.
    let env: Vec<&String> = results
        .iter()
        .filter_map(|r| match &r.outcome {
            Outcome::Environment(m) => Some(m),
            _ => None,
        })
        .collect();
    if !env.is_empty() {
        let not_started = results
            .iter()
            .filter(|r| r.outcome == Outcome::NotStarted)
            .count();
        let kept = cases
            .iter()
            .filter(|c| store::is_complete(&cases_root, &c.id))
            .count();
        return Err(Box::new(EnvironmentError(format!(
            "environment failure (the machine, not the study's inputs):\n  {}\n\
             {not_started} further case(s) not started; no report written. Free space (or \
             quota) under {}, then run the same command again: the {kept} complete case \
             folder(s) are kept and not recomputed.",
            env.iter()
                .map(|s| s.as_str())
                .collect::<Vec<_>>()
                .join("\n  "),
            opts.root.join("reports").display()
        ))));
    }
    let outcome = |report, rows, results| StudyOutcome {
        out_dir: out_dir.clone(),
        report,
        rows,
        cases: results,
        planned: cases.len(),
        wall_s: start.elapsed().as_secs_f64(),
    };
    if !opts.write_report {
        return Ok(outcome(None, Vec::new(), results));
    }
    let failures: BTreeMap<String, String> = results
        .iter()
        .filter_map(|r| match &r.outcome {
            Outcome::Failed(m) => Some((r.id.clone(), m.clone())),
            _ => None,
        })
        .collect();
    // Every planned case present on disk counts, whichever shard ran it.
    let mut data = BTreeMap::new();
    for c in &cases {
        if store::is_complete(&cases_root, &c.id) {
            match store::read_case(&store::case_dir(&cases_root, &c.id)) {
                Ok(d) => {
                    data.insert(c.id.clone(), d);
                }
                Err(e) => eprintln!("warning: case folder {} unreadable: {e}", c.id),
            }
        }
    }
    if study.experiments.iter().any(|e| e.exact.is_some()) {
        // A verification study: measures against exact solutions
        // (`verification/`), not scores against references.
        let report = verification::write_report(
            &verification::VerificationInput {
                study: &study,
                quick: opts.quick,
                cases: &cases,
                data: &data,
                failures: &failures,
                results: &results,
                invocation_wall_s: start.elapsed().as_secs_f64(),
            },
            &out_dir,
        )?;
        return Ok(outcome(Some(report), Vec::new(), results));
    }
    let rows = analysis::result_rows(&study, &cases, &data, &failures);
    let mut df = results::results_frame(&rows)?;
    results::write_results(&mut df, &out_dir)?;
    let ctx = report::ReportInput {
        study: &study,
        quick: opts.quick,
        cases: &cases,
        data: &data,
        failures: &failures,
        rows: &rows,
        frame: &df,
        results: &results,
        invocation_wall_s: start.elapsed().as_secs_f64(),
        shard: opts.shard,
        jobs: opts.jobs,
    };
    let report = report::write_report(&ctx, &out_dir)?;
    Ok(outcome(Some(report), rows, results))
}

/// `cargo xtask nightly`: the full study, then the thresholds. Ok(true) when
/// every check passes; the table is returned for printing.
pub fn nightly(
    opts: &StudyOptions,
    thresholds: &Path,
) -> Result<(bool, String, StudyOutcome), Box<dyn std::error::Error>> {
    let t = nightly::Thresholds::load(thresholds)?;
    if t.study != opts.name {
        return Err(StudyError::new(
            thresholds,
            format!("is for study '{}', not '{}'", t.study, opts.name),
        )
        .field("study")
        .into());
    }
    // The committed results, read before the study writes its own.
    let committed = match &t.compare_with {
        Some(rel) => {
            let path = opts.root.join(rel);
            let text = std::fs::read_to_string(&path)
                .map_err(|e| StudyError::new(&path, format!("cannot read: {e}")))?;
            let rows = nightly::read_committed(&text).map_err(|e| StudyError::new(&path, e))?;
            Some((rel.clone(), rows))
        }
        None => None,
    };
    let outcome = run_study(opts)?;
    let mut lines = nightly::evaluate(&t, &outcome.rows);
    if let Some((rel, rows)) = &committed {
        lines.push(nightly::compare(
            rows,
            &outcome.rows,
            t.tolerance_points,
            rel,
        ));
    }
    let pass = lines.iter().all(|l| l.pass);
    Ok((pass, nightly::render(&lines), outcome))
}
