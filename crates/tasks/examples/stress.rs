//! `cargo run --release -p isph-tasks --example stress -- [--quick]`: the
//! same as `cargo xtask stress [--quick]`, without building the study crate.

fn main() -> std::process::ExitCode {
    let quick = std::env::args().any(|a| a == "--quick");
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
    let root = root.canonicalize().unwrap_or(root);
    match isph_tasks::stress::run_stress(&root, &isph_tasks::stress::StressOptions { quick }) {
        Ok(r) => {
            println!("report: {}", r.readme.display());
            println!(
                "largest stable CFL: {}",
                r.largest_stable_cfl
                    .map_or("none".to_string(), |c| c.to_string())
            );
            println!(
                "still water: bottom pressure drift {:.3} percentage points (largest error {:.2} %)",
                r.hydrostatic_drift_pct, r.hydrostatic_max_error_pct
            );
            println!(
                "energy: max growth {:.3} % (closed tank), {:.3} % (paper tank, removed water counted)",
                r.energy_max_growth_pct, r.energy_max_growth_open_pct
            );
            for (scene, outcome) in &r.harder {
                println!("  {scene}: {outcome}");
            }
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}
