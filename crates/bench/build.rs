//! The hash of the solver's source this binary is built from
//! (ISPH_BENCH_SOLVER_HASH), printed in the bench report.

include!("../solver/source_hash.rs");

fn main() {
    let solver = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../solver");
    println!(
        "cargo:rustc-env=ISPH_BENCH_SOLVER_HASH={:016x}",
        solver_source_hash(&solver)
    );
    // Every file by name (a directory alone was seen not to trigger reruns).
    println!("cargo:rerun-if-changed={}", solver.join("src").display());
    let mut stack = vec![solver.join("src")];
    while let Some(dir) = stack.pop() {
        for e in std::fs::read_dir(&dir).into_iter().flatten().flatten() {
            let p = e.path();
            if p.is_dir() {
                stack.push(p);
            } else {
                println!("cargo:rerun-if-changed={}", p.display());
            }
        }
    }
    println!(
        "cargo:rerun-if-changed={}",
        solver.join("Cargo.toml").display()
    );
}
