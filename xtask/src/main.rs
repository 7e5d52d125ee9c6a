//! `cargo xtask`: the project's tasks. Thin: parse arguments, call isph-study.
//!
//!   cargo xtask study <name> [--quick] [--force] [--shard K/N] [--jobs N]
//!   cargo xtask nightly [--force] [--jobs N] [--thresholds FILE]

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
    let cli = Cli::parse();
    match cli.task {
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
