//! `isph-bench`: the bench and the efficiency report without xtask.
//!
//!   isph-bench bench [--quick] [--repetitions N] [--no-profile] [--before BIN]
//!   isph-bench profile [--quick]      (the profile section alone, to stdout)
//!   isph-bench efficiency [STUDY ...]

use std::path::PathBuf;
use std::process::ExitCode;

fn root() -> PathBuf {
    // crates/bench -> the workspace root
    let here = PathBuf::from(env!("CARGO_MANIFEST_DIR"));
    here.ancestors().nth(2).map(PathBuf::from).unwrap_or(here)
}

fn main() -> ExitCode {
    if let Some(code) = isph_bench::child_main_from_args() {
        return code;
    }
    let args: Vec<String> = std::env::args().skip(1).collect();
    let usage = "usage: isph-bench bench [--quick] [--repetitions N] [--no-profile] [--before BIN] | isph-bench profile [--quick] | isph-bench efficiency [STUDY ...]";
    let wrong = |what: String| {
        eprintln!("{what}\n{usage}");
        ExitCode::from(2)
    };
    match args.first().map(String::as_str) {
        Some("bench") => {
            let mut opts = isph_bench::BenchOptions::default();
            let mut it = args[1..].iter();
            while let Some(a) = it.next() {
                match a.as_str() {
                    "--quick" => opts.quick = true,
                    "--no-profile" => opts.profile = false,
                    "--before" => match it.next() {
                        Some(p) => opts.before = Some(PathBuf::from(p)),
                        None => return wrong("--before needs the path of a bench binary".into()),
                    },
                    "--repetitions" => match it.next().and_then(|n| n.parse().ok()) {
                        Some(n) => opts.repetitions = n,
                        None => return wrong("--repetitions needs a number".into()),
                    },
                    _ => return wrong(format!("unknown argument {a}")),
                }
            }
            isph_bench::bench_exit_code(isph_bench::run_bench(&root(), &opts))
        }
        Some("profile") => {
            let quick = args[1..].iter().any(|a| a == "--quick");
            let work = std::env::temp_dir().join(format!("isph-profile-{}", std::process::id()));
            let r = isph_bench::profile::profile_short_case(&root(), &work, quick);
            let _ = std::fs::remove_dir_all(&work);
            match r {
                Ok(p) => {
                    println!("{}", isph_bench::profile::markdown(&p));
                    ExitCode::SUCCESS
                }
                Err(e) => {
                    eprintln!("{e}");
                    ExitCode::from(2)
                }
            }
        }
        Some("efficiency") => {
            let names: Vec<&str> = args[1..].iter().map(String::as_str).collect();
            let names = if names.is_empty() {
                isph_bench::efficiency::DEFAULT_STUDIES.to_vec()
            } else {
                names
            };
            isph_bench::efficiency::efficiency_exit_code(&root(), &names)
        }
        _ => {
            eprintln!("{usage}");
            ExitCode::from(2)
        }
    }
}
