//! Hash the solver's source (crates/solver/src and its Cargo.toml) into
//! ISPH_SOLVER_SOURCE_HASH, so that a case id changes whenever the solver's
//! code changes, even while SOLVER_VERSION (the crate version) does not:
//! cached case folders are never reused across solver edits. The hash is the
//! one isph-bench prints (one function, crates/solver/source_hash.rs).

include!("../solver/source_hash.rs");

fn main() {
    let solver = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../solver");
    println!(
        "cargo:rustc-env=ISPH_SOLVER_SOURCE_HASH={:016x}",
        solver_source_hash(&solver)
    );
    // Every file by name: a directory in rerun-if-changed was seen not to
    // trigger a rerun after an edit inside it, which left stale case ids.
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
    println!(
        "cargo:rerun-if-changed={}",
        solver.join("source_hash.rs").display()
    );
}
