//! `cargo xtask`: the project's tasks. Thin: parse arguments, call isph-study.
//!
//!   cargo xtask study <name> [--quick] [--force] [--shard K/N] [--jobs N]
//!   cargo xtask nightly [--force] [--jobs N] [--thresholds FILE]
//!   cargo xtask bench [--quick] [--repetitions N] [--no-profile]
//!   cargo xtask efficiency [--report-only] [--force] [--jobs N]   (= cargo xtask study efficiency)
//!   cargo xtask stress [--quick] [--scheme paper|stabilised|both]
//!   cargo xtask stabilisation [--quick]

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
    /// Run only shard K of N (1-based), e.g. 1/2; merge by copying case folders.
    #[arg(long, value_name = "K/N", value_parser = isph_study::case::parse_shard)]
    shard: Option<(usize, usize)>,
    /// Cases run at once (default: the number of CPUs).
    #[arg(long, value_name = "N")]
    jobs: Option<usize>,
    /// No progress bars or per-case lines.
    #[arg(long)]
    quiet: bool,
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
    /// Numerical stability stress tests -> reports/stress/ (quick: reports/stress-quick/);
    /// the stabilised preset's in their stabilised/.
    Stress {
        /// Shorter end times and fewer sweep points.
        #[arg(long)]
        quick: bool,
        /// The scheme preset(s) every case runs with (numerics.scheme).
        #[arg(long, default_value = "both", value_parser = ["paper", "stabilised", "both"])]
        scheme: String,
    },
    /// The paper scheme, one stabilising option at a time and the stabilised
    /// preset (studies/stabilisation.toml) -> reports/stabilisation/
    /// (quick: reports/stabilisation-quick/).
    Stabilisation {
        /// The quick spacings and end times of the study file.
        #[arg(long)]
        quick: bool,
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
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    isph_study::StudyOptions {
        root: root(),
        name,
        quick,
        force: run.force,
        shard: run.shard,
        jobs: run.jobs.unwrap_or(cpus).max(1),
        progress: !run.quiet,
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
    println!("report: {}", o.report.display());
}

fn main() -> ExitCode {
    // a bench case re-executes this binary with a hidden argument
    if let Some(code) = isph_bench::child_main_from_args() {
        return code;
    }
    let cli = Cli::parse();
    match cli.task {
        // The efficiency "study" is three study files (a study file is one
        // cartesian product, and each factor is swept on its own).
        Task::Study {
            name,
            quick: false,
            run,
        } if name == "efficiency" && !root().join("studies/efficiency.toml").exists() => {
            efficiency(false, run)
        }
        Task::Study { name, quick, run } => {
            match isph_study::run_study(&options(name, quick, &run)) {
                Ok(o) => {
                    print_outcome(&o);
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(2)
                }
            }
        }
        Task::Stress { quick, scheme } => {
            let scheme = match isph_tasks::stress::SchemeChoice::parse(&scheme) {
                Ok(s) => s,
                Err(e) => {
                    eprintln!("stress: {e}");
                    return ExitCode::from(2);
                }
            };
            match isph_tasks::stress::run_stress(
                &root(),
                &isph_tasks::stress::StressOptions { quick, scheme },
            ) {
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
        Task::Stabilisation { quick } => {
            match isph_tasks::stabilisation::run_stabilisation(
                &root(),
                &isph_tasks::stabilisation::StabilisationOptions { quick },
            ) {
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
        Task::Bench {
            quick,
            repetitions,
            no_profile,
        } => {
            let opts = isph_bench::BenchOptions {
                repetitions,
                quick,
                profile: !no_profile,
                progress: true,
            };
            isph_bench::bench_exit_code(isph_bench::run_bench(&root(), &opts))
        }
        Task::Efficiency { report_only, run } => efficiency(report_only, run),
        Task::Nightly { thresholds, run } => {
            let opts = options("convergence".into(), false, &run);
            let file =
                thresholds.unwrap_or_else(|| opts.root.join("studies/nightly_thresholds.toml"));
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
                    ExitCode::from(2)
                }
            }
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
                    return ExitCode::from(2);
                }
            }
        }
    }
    isph_bench::efficiency::efficiency_exit_code(&root(), &studies)
}
