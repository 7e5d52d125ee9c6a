//! `cargo run --release -p isph-tasks --example stress -- [--quick]`: the
//! same as `cargo xtask stress [--quick]`, without building the study crate.

fn main() -> std::process::ExitCode {
    let quick = std::env::args().any(|a| a == "--quick");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let root = root.canonicalize().unwrap_or(root);
    match isph_tasks::stress::run_stress(&root, &isph_tasks::stress::StressOptions { quick }) {
        Ok(r) => {
            println!("{}", r.headline());
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}
