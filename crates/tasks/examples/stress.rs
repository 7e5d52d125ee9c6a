//! `cargo run --release -p isph-tasks --example stress -- [--quick]
//! [--scheme paper|stabilised|both]`: the same as `cargo xtask stress`,
//! without building the study crate.

fn main() -> std::process::ExitCode {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let scheme = match args.iter().position(|a| a == "--scheme") {
        Some(k) => match args
            .get(k + 1)
            .ok_or_else(|| "--scheme needs a value: paper, stabilised or both".to_string())
            .and_then(|v| isph_tasks::stress::SchemeChoice::parse(v))
        {
            Ok(s) => s,
            Err(e) => {
                eprintln!("{e}");
                return std::process::ExitCode::from(2);
            }
        },
        None => isph_tasks::stress::SchemeChoice::Both,
    };
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let root = root.canonicalize().unwrap_or(root);
    let opts = isph_tasks::stress::StressOptions {
        quick,
        scheme,
        run: Default::default(),
    };
    match isph_tasks::stress::run_stress(&root, &opts) {
        Ok(reports) => {
            for r in reports {
                println!("{}", r.headline());
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}
