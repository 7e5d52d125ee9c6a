//! `cargo xtask`: the project's tasks. Thin: parse arguments, then call
//! isph-study (study, nightly, source-hash), isph-bench (bench, efficiency)
//! or isph-tasks (stress, stabilisation).
//!
//!   cargo xtask study <name> [--quick] [--force] [--shard K/N|slurm] [--jobs N]
//!                     [--threads N] [--report-only | --no-report]
//!   cargo xtask study <name> --slurm [--array-size N] [--partition P] [--time T]
//!                     [--cpus-per-task C] [--dry-run]
//!   cargo xtask source-hash
//!   cargo xtask reports [--check | --regenerate]   (which reports are current, which
//!                     are labelled stale, the command that writes each; --check:
//!                     exit 1 on an unlabelled stale one; --regenerate: rerun the stale ones)
//!   cargo xtask nightly [--force] [--jobs N] [--thresholds FILE]
//!   cargo xtask bench [--quick] [--repetitions N] [--no-profile] [--before BIN]
//!   cargo xtask efficiency [--report-only] [--force] [--jobs N]   (= cargo xtask study efficiency)
//!   cargo xtask stress [--quick] [--force] [--shard K/N|slurm] [--scheme paper|stabilised|both]
//!   cargo xtask stabilisation [--quick] [--force] [--shard K/N|slurm]
//!   cargo xtask stress|stabilisation ... --slurm [the study's Slurm options]
//!
//! Exit codes: 0 success; 1 a regression (nightly) or a flagged bench; 2 bad
//! input (study or scene file, arguments, solver source not the binary's);
//! 3 environment failure (disk full, quota exceeded, read-only or failing
//! file system, sbatch failing): nothing is wrong with the inputs, and the
//! same command resumes once the cause is gone.

use clap::{Parser, Subcommand};
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "xtask",
    about = "Project tasks: parameter studies and the nightly regression check"
)]
struct Cli {
    #[command(subcommand)]
    task: Task,
}

#[derive(clap::Args, Clone)]
struct RunArgs {
    /// Recompute cases whose folders already exist.
    #[arg(long)]
    force: bool,
    /// Run only shard K of N (1-based), e.g. 1/2; merge by copying case
    /// folders. `slurm`: SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "K/N|slurm", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// Solver threads per case (default: the CPUs shared among the jobs).
    #[arg(long, value_name = "N")]
    threads: Option<usize>,
    /// No progress bars or per-case lines.
    #[arg(long)]
    quiet: bool,
}

/// The case options of the stress and stabilisation tasks.
#[derive(clap::Args, Clone)]
struct TaskCaseArgs {
    /// Recompute cases whose folders exist (reports/cases/).
    #[arg(long)]
    force: bool,
    /// Compute only shard K of N of the cases (as `study --shard`), no report;
    /// `slurm`: SLURM_ARRAY_TASK_ID of SLURM_ARRAY_TASK_COUNT.
    #[arg(long, value_name = "K/N|slurm", value_parser = parse_shard)]
    shard: Option<(usize, usize)>,
}

impl TaskCaseArgs {
    fn case_run(&self) -> isph_tasks::stress::CaseRun {
        isph_tasks::stress::CaseRun {
            force: self.force,
            shard: self.shard,
        }
    }
}

#[derive(clap::Args, Clone)]
struct SlurmArgs {
    /// Run as a Slurm job array: write reports/<name>/slurm/ (a task's:
    /// reports/slurm/<name>/; array.sh, report.sh, a copy of this binary)
    /// and submit both with sbatch.
    #[arg(long)]
    slurm: bool,
    /// Array tasks, one shard of cases each (default: one per case, at most 1000).
    #[arg(long, value_name = "N", requires = "slurm")]
    array_size: Option<usize>,
    /// Slurm partition of the jobs.
    #[arg(long, value_name = "P", requires = "slurm",
          value_parser = |s: &str| isph_study::slurm::check_name("partition", s))]
    partition: Option<String>,
    /// Time limit of each array task.
    #[arg(long, value_name = "HH:MM:SS", default_value = "01:00:00", requires = "slurm",
          value_parser = isph_study::slurm::check_time)]
    time: String,
    /// CPUs of each array task (its solver threads).
    #[arg(long, value_name = "C", default_value_t = 1, requires = "slurm")]
    cpus_per_task: usize,
    /// Write and print the scripts; submit nothing.
    #[arg(long, requires = "slurm")]
    dry_run: bool,
}

fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    if s == "slurm" {
        isph_study::slurm::shard_from_env()
    } else {
        isph_study::case::parse_shard(s)
    }
}

/// Exit code of a study that could not run: 3 when the machine is at fault.
fn error_code(e: &(dyn std::error::Error + 'static)) -> ExitCode {
    if isph_study::error::is_environment_failure(e) {
        ExitCode::from(3)
    } else {
        ExitCode::from(2)
    }
}

#[derive(Subcommand)]
enum Task {
    /// Run studies/<name>.toml and write reports/<name>/.
    Study {
        /// Study name: studies/<name>.toml.
        name: String,
        /// The quick spacings only, into reports/<name>-quick/.
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        run: RunArgs,
        /// Write the report from the case folders present; run no case.
        #[arg(long, conflicts_with_all = ["no_report", "slurm", "force"])]
        report_only: bool,
        /// Run the cases, write no report (a Slurm array task; the report job writes it).
        #[arg(long)]
        no_report: bool,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// Print the solver source hash this binary was built from.
    SourceHash,
    /// Each committed report's solver hash against this binary's, and the
    /// command that writes it.
    Reports {
        /// Exit 1 if a report written at another solver is not labelled
        /// stale at its top, or a figure is named by no report of its
        /// folder (CI).
        #[arg(long)]
        check: bool,
        /// Rerun the `cargo xtask` command of every stale report (labelled
        /// or not), each once, in the order listed (the nightly workflow;
        /// exit 1 if one fails, after trying the rest).
        #[arg(long, conflicts_with = "check")]
        regenerate: bool,
    },
    /// The fixed speed bench -> reports/bench/ (exit 1 if flagged against baseline.csv).
    Bench {
        /// One repetition of the dr = 0.008 cases, into reports/bench-quick/.
        #[arg(long)]
        quick: bool,
        /// Runs of every case (the median is reported).
        #[arg(long, value_name = "N", default_value_t = 3)]
        repetitions: usize,
        /// Skip the callgrind profile of a short case.
        #[arg(long)]
        no_profile: bool,
        /// Instead of the fixed bench: cost against particle count (1k to
        /// 80k particles, both presets) -> reports/bench/scaling.md.
        #[arg(long)]
        scaling: bool,
        /// An older build of this binary (xtask or isph-bench) whose runs of
        /// every case are timed beside this one's: the README's "Before and
        /// after" table.
        #[arg(long, value_name = "BIN")]
        before: Option<PathBuf>,
    },
    /// The efficiency studies (studies/efficiency_*.toml, one case at a time
    /// unless --jobs), then reports/efficiency/.
    Efficiency {
        /// Only rewrite the report from the studies' results.
        #[arg(long)]
        report_only: bool,
        #[command(flatten)]
        run: RunArgs,
    },
    /// Numerical stability stress tests (cases: studies/stress.toml) -> reports/stress/
    /// (quick: reports/stress-quick/); the stabilised preset's in their stabilised/.
    Stress {
        /// Shorter end times and fewer sweep points.
        #[arg(long)]
        quick: bool,
        /// The scheme preset(s) every case runs with (numerics.scheme).
        #[arg(long, default_value = "both", value_parser = ["paper", "stabilised", "both"])]
        scheme: String,
        #[command(flatten)]
        cases: TaskCaseArgs,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// The paper scheme, one stabilising option at a time and the stabilised
    /// preset (studies/stabilisation.toml) -> reports/stabilisation/
    /// (quick: reports/stabilisation-quick/).
    Stabilisation {
        /// The quick spacings and end times of the study file.
        #[arg(long)]
        quick: bool,
        #[command(flatten)]
        cases: TaskCaseArgs,
        #[command(flatten)]
        slurm: SlurmArgs,
    },
    /// The full convergence study, then the error thresholds; non-zero exit on regression.
    Nightly {
        /// Thresholds file (default studies/nightly_thresholds.toml).
        #[arg(long)]
        thresholds: Option<PathBuf>,
        #[command(flatten)]
        run: RunArgs,
    },
}

fn root() -> PathBuf {
    let here = std::env::var_os("CARGO_MANIFEST_DIR")
        .map(PathBuf::from)
        .unwrap_or_else(|| PathBuf::from(env!("CARGO_MANIFEST_DIR")));
    here.parent().map(PathBuf::from).unwrap_or(here)
}

fn options(name: String, quick: bool, run: &RunArgs) -> isph_study::StudyOptions {
    let cpus = isph_harness::machine::logical_cpus();
    isph_study::StudyOptions {
        root: root(),
        name,
        quick,
        force: run.force,
        shard: run.shard,
        jobs: run.jobs.unwrap_or(cpus).max(1),
        progress: !run.quiet,
        run_cases: true,
        write_report: true,
        threads: run.threads,
    }
}

fn print_outcome(o: &isph_study::StudyOutcome) {
    let fails = o.failures();
    eprintln!(
        "{} cases planned, {} handled by this run, {} failed or faulted; {:.1} s",
        o.planned,
        o.cases.len(),
        fails.len(),
        o.wall_s
    );
    for f in fails {
        eprintln!("  {}: {:?}", f.label, f.outcome);
    }
    let busy = o.busy();
    if !busy.is_empty() {
        eprintln!(
            "{} case(s) left to another run that claimed them (run again, or --report-only, once it has finished):",
            busy.len()
        );
        for b in busy {
            eprintln!("  {}: {:?}", b.label, b.outcome);
        }
    }
    match &o.report {
        Some(r) => println!("report: {}", r.display()),
        None => println!("report: not written (--no-report)"),
    }
}

fn main() -> ExitCode {
    // a bench case re-executes this binary with a hidden argument
    if let Some(code) = isph_bench::child_main_from_args() {
        return code;
    }
    match Cli::parse().task {
        // The efficiency "study" is three study files (a study file is one
        // cartesian product, and each factor is swept on its own).
        Task::Study {
            name,
            quick: false,
            run,
            report_only,
            slurm,
            ..
        } if name == "efficiency"
            && !slurm.slurm
            && !root().join("studies/efficiency.toml").exists() =>
        {
            efficiency(report_only, run)
        }
        Task::Study {
            name,
            quick,
            run,
            report_only,
            no_report,
            slurm,
        } => study(options(name, quick, &run), report_only, no_report, &slurm),
        Task::SourceHash => {
            println!("{}", isph_study::case::solver_source_hash());
            ExitCode::SUCCESS
        }
        Task::Reports { check, regenerate } => reports_status(check, regenerate),
        Task::Stress {
            quick,
            scheme,
            cases,
            slurm,
        } => stress(quick, &scheme, &cases, &slurm),
        Task::Stabilisation {
            quick,
            cases,
            slurm,
        } => stabilisation(quick, &cases, &slurm),
        Task::Bench {
            quick,
            repetitions,
            scaling: true,
            ..
        } => scaling(quick, repetitions),
        Task::Bench {
            quick,
            repetitions,
            no_profile,
            scaling: false,
            before,
        } => {
            let opts = isph_bench::BenchOptions {
                repetitions,
                quick,
                profile: !no_profile,
                progress: true,
                before,
            };
            isph_bench::bench_exit_code(isph_bench::run_bench(&root(), &opts))
        }
        Task::Efficiency { report_only, run } => efficiency(report_only, run),
        Task::Nightly { thresholds, run } => nightly(thresholds, &run),
    }
}

/// `cargo xtask study <name>`: run it, or submit it to Slurm.
fn study(
    mut opts: isph_study::StudyOptions,
    report_only: bool,
    no_report: bool,
    slurm: &SlurmArgs,
) -> ExitCode {
    if slurm.slurm {
        let work = isph_study::slurm::study_work(&opts.root, &opts.name, opts.quick);
        return submit(work, slurm);
    }
    opts.run_cases = !report_only;
    opts.write_report = !no_report;
    match isph_study::run_study(&opts) {
        Ok(o) => {
            print_outcome(&o);
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            error_code(e.as_ref())
        }
    }
}

/// `quick` as a folder suffix: "-quick" or "".
fn quick_suffix(quick: bool) -> &'static str {
    if quick {
        "-quick"
    } else {
        ""
    }
}

/// `cargo xtask stress`: run the cases and write both presets' reports, or
/// submit them to Slurm.
fn stress(quick: bool, scheme_name: &str, cases: &TaskCaseArgs, slurm: &SlurmArgs) -> ExitCode {
    let scheme = match isph_tasks::stress::SchemeChoice::parse(scheme_name) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("stress: {e}");
            return ExitCode::from(2);
        }
    };
    let opts = isph_tasks::stress::StressOptions {
        quick,
        scheme,
        run: cases.case_run(),
    };
    if slurm.slurm {
        let q = if quick { " --quick" } else { "" };
        let args = format!("stress --scheme {scheme_name}{q}");
        let tag = format!("stress{}", quick_suffix(quick));
        let work = isph_tasks::stress::planned_cases(&root(), &opts).map(|planned| {
            task_work(
                tag.clone(),
                &args,
                planned,
                root().join("reports").join(&tag),
                "the paper preset's report here and the stabilised one's in stabilised/, \
                 from the case folders present; a case no array task finished is computed \
                 here, and the fine column runs here, live, for the memory it adds",
            )
        });
        return submit(work.map_err(Into::into), slurm);
    }
    match isph_tasks::stress::run_stress(&root(), &opts) {
        Ok(reports) => {
            for r in reports {
                println!("{}", r.headline());
            }
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("stress: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `cargo xtask stabilisation`: run the cases and write the report, or
/// submit them to Slurm.
fn stabilisation(quick: bool, cases: &TaskCaseArgs, slurm: &SlurmArgs) -> ExitCode {
    if slurm.slurm {
        let q = if quick { " --quick" } else { "" };
        let tag = format!("stabilisation{}", quick_suffix(quick));
        let work = isph_tasks::stabilisation::planned_cases(&root(), quick).map(|planned| {
            task_work(
                tag.clone(),
                &format!("stabilisation{q}"),
                planned,
                root().join("reports").join(&tag),
                "the report from the case folders present; a case no array task \
                 finished is computed here",
            )
        });
        return submit(work.map_err(Into::into), slurm);
    }
    let opts = isph_tasks::stabilisation::StabilisationOptions {
        quick,
        run: cases.case_run(),
    };
    match isph_tasks::stabilisation::run_stabilisation(&root(), &opts) {
        Ok(report) => {
            println!("{}", report.headline());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("stabilisation: {e}");
            ExitCode::FAILURE
        }
    }
}

/// `cargo xtask bench --scaling`.
fn scaling(quick: bool, repetitions: usize) -> ExitCode {
    match isph_bench::scaling::run_scaling(&root(), quick, repetitions) {
        Ok(_) => {
            let report = root().join("reports/bench/scaling.md");
            println!("report: {}", report.display());
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("scaling: {e}");
            ExitCode::from(2)
        }
    }
}

/// `cargo xtask nightly`: the convergence study, then its thresholds.
fn nightly(thresholds: Option<PathBuf>, run: &RunArgs) -> ExitCode {
    let opts = options("convergence".into(), false, run);
    let file = thresholds.unwrap_or_else(|| opts.root.join("studies/nightly_thresholds.toml"));
    match isph_study::nightly(&opts, &file) {
        Ok((pass, table, o)) => {
            print_outcome(&o);
            println!("\n{table}");
            if pass {
                println!("nightly: every check passed");
                ExitCode::SUCCESS
            } else {
                println!("nightly: REGRESSION (thresholds in {})", file.display());
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("{e}");
            error_code(e.as_ref())
        }
    }
}

/// A task's Slurm work: array tasks run `<args> --shard slurm` (no report),
/// the report job `<args>`, which reads the cases the array computed.
fn task_work(
    tag: String,
    args: &str,
    cases: Vec<isph_study::case::Case>,
    out_dir: PathBuf,
    report_does: &str,
) -> isph_study::slurm::SlurmWork {
    isph_study::slurm::SlurmWork {
        title: format!("task `{args}`"),
        slurm_dir: root().join("reports/slurm").join(&tag),
        tag,
        cases,
        out_dir,
        task_args: args.to_string(),
        task_tail: String::new(),
        report_args: args.to_string(),
        command: format!("cargo xtask {args}"),
        report_does: report_does.to_string(),
        report_computes: true,
    }
}

/// `--slurm`: write the scripts and submit them (or, `--dry-run`, print them).
fn submit(
    work: Result<isph_study::slurm::SlurmWork, Box<dyn std::error::Error>>,
    a: &SlurmArgs,
) -> ExitCode {
    let work = match work {
        Ok(w) => w,
        Err(e) => {
            eprintln!("{e}");
            return error_code(e.as_ref());
        }
    };
    let binary = match std::env::current_exe() {
        Ok(b) => b,
        Err(e) => {
            eprintln!("cannot locate this binary to copy for the compute nodes: {e}");
            return ExitCode::from(3);
        }
    };
    let root = root();
    let opts = isph_study::slurm::SlurmOptions {
        root: root.clone(),
        array_size: a.array_size,
        partition: a.partition.clone(),
        time: a.time.clone(),
        cpus_per_task: a.cpus_per_task.max(1),
        dry_run: a.dry_run,
        binary,
    };
    let plan = match isph_study::slurm::prepare(&opts, &work) {
        Ok(p) => p,
        Err(e) => {
            eprintln!("{e}");
            return error_code(e.as_ref());
        }
    };
    if a.dry_run {
        for p in [&plan.array_script, &plan.report_script] {
            println!("==> {} <==", p.display());
            println!("{}", std::fs::read_to_string(p).unwrap_or_default());
        }
        print!("{}", isph_study::slurm::follow_text(&plan, None, &root));
        return ExitCode::SUCCESS;
    }
    match isph_study::slurm::submit(&plan, &root) {
        Ok(sub) => {
            print!(
                "{}",
                isph_study::slurm::follow_text(&plan, Some(&sub), &root)
            );
            ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            error_code(e.as_ref())
        }
    }
}

/// The efficiency studies, then reports/efficiency/ (`cargo xtask efficiency`,
/// also `cargo xtask study efficiency`).
fn efficiency(report_only: bool, run: RunArgs) -> ExitCode {
    let studies = isph_bench::efficiency::DEFAULT_STUDIES;
    if !report_only {
        let run = RunArgs {
            jobs: Some(run.jobs.unwrap_or(1)),
            ..run
        };
        for name in studies {
            match isph_study::run_study(&options(name.to_string(), false, &run)) {
                Ok(o) => print_outcome(&o),
                Err(e) => {
                    eprintln!("{e}");
                    return error_code(e.as_ref());
                }
            }
        }
    }
    isph_bench::efficiency::efficiency_exit_code(&root(), &studies)
}

/// `cargo xtask reports`: one line per committed report.
fn reports_status(check: bool, regenerate: bool) -> ExitCode {
    use isph_harness::report_status::{regenerate_command, report_files, status, Status};
    let current = isph_study::case::solver_source_hash();
    let root = root();
    let mut unlabelled = 0;
    // The stale reports' commands, each once, in listing order.
    let mut commands: Vec<String> = Vec::new();
    println!("solver source hash {current}");
    for path in report_files(&root.join("reports")) {
        let Ok(text) = std::fs::read_to_string(&path) else {
            continue;
        };
        let shown = path
            .strip_prefix(&root)
            .unwrap_or(&path)
            .display()
            .to_string();
        let command = regenerate_command(&text);
        let state = status(&text, current);
        let mut line = match &state {
            Status::Current => "current".to_string(),
            Status::LabelledStale { written_at } => {
                format!("stale, labelled (written at {written_at})")
            }
            Status::Unlabelled { written_at } => {
                unlabelled += 1;
                format!("STALE, NOT LABELLED (written at {written_at}): regenerate it or put a \"> **Stale\" banner at its top")
            }
            Status::NoHash => "names no solver source hash".to_string(),
        };
        if state != Status::Current {
            match &command {
                Some(c) => {
                    line += &format!("; written by `{c}`");
                    if !commands.contains(c) {
                        commands.push(c.clone());
                    }
                }
                None => line += "; names no command that writes it",
            }
        }
        println!("{shown}: {line}");
    }
    if regenerate {
        return regenerate_reports(&commands);
    }
    if unlabelled > 0 {
        eprintln!("{unlabelled} report(s) written at another solver without a stale label");
    }
    // A report folder holds only what its reports show.
    let orphans = isph_harness::report_status::unreferenced_figures(&root.join("reports"));
    for p in &orphans {
        let shown = p.strip_prefix(&root).unwrap_or(p).display().to_string();
        eprintln!("{shown}: a figure no report of its folder names: delete it or link it");
    }
    if check && (unlabelled > 0 || !orphans.is_empty()) {
        ExitCode::from(1)
    } else {
        ExitCode::SUCCESS
    }
}

/// Rerun each `cargo xtask` command (this binary, in the workspace root);
/// other commands are named for a person to rerun.
fn regenerate_reports(commands: &[String]) -> ExitCode {
    use isph_harness::report_status::xtask_args;
    let me = match std::env::current_exe() {
        Ok(p) => p,
        Err(e) => {
            eprintln!("cannot find this binary to rerun it: {e}");
            return ExitCode::from(3);
        }
    };
    let mut failed = Vec::new();
    for c in commands {
        let Some(args) = xtask_args(c) else {
            println!("not rerun (not a cargo xtask command; rerun it by hand): {c}");
            continue;
        };
        println!("== {c}");
        let ok = std::process::Command::new(&me)
            .args(&args)
            .current_dir(root())
            .status()
            .map(|s| s.success())
            .unwrap_or(false);
        if !ok {
            eprintln!("failed: {c}");
            failed.push(c.clone());
        }
    }
    if failed.is_empty() {
        ExitCode::SUCCESS
    } else {
        eprintln!(
            "{} regeneration(s) failed: {}",
            failed.len(),
            failed.join("; ")
        );
        ExitCode::from(1)
    }
}
