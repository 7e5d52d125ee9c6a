//! The hash of the solver's source this binary is built from
//! (ISPH_BENCH_SOLVER_HASH), printed in the bench report.

include!("src/source_hash.rs");

fn main() {
    let solver = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../solver");
    println!(
        "cargo:rustc-env=ISPH_BENCH_SOLVER_HASH={:016x}",
        solver_source_hash(&solver)
    );
    println!("cargo:rerun-if-changed={}", solver.join("src").display());
    println!(
        "cargo:rerun-if-changed={}",
        solver.join("Cargo.toml").display()
    );
}
