//! Hash the solver's source (crates/solver/src and its Cargo.toml) into
//! ISPH_SOLVER_SOURCE_HASH, so that a case id changes whenever the solver's
//! code changes, even while SOLVER_VERSION (the crate version) does not:
//! cached case folders are never reused across solver edits.

use std::path::{Path, PathBuf};

fn files(dir: &Path, out: &mut Vec<PathBuf>) {
    let Ok(rd) = std::fs::read_dir(dir) else {
        return;
    };
    for e in rd.flatten() {
        let p = e.path();
        if p.is_dir() {
            files(&p, out);
        } else if p.extension().is_some_and(|x| x == "rs") {
            out.push(p);
        }
    }
}

fn main() {
    let solver = Path::new(env!("CARGO_MANIFEST_DIR")).join("../solver");
    let mut list = Vec::new();
    files(&solver.join("src"), &mut list);
    list.push(solver.join("Cargo.toml"));
    list.sort();
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for p in &list {
        let rel = p
            .strip_prefix(&solver)
            .unwrap_or(p)
            .to_string_lossy()
            .replace('\\', "/");
        let bytes = std::fs::read(p).unwrap_or_default();
        for b in rel
            .as_bytes()
            .iter()
            .chain([0u8].iter())
            .chain(bytes.iter())
        {
            h ^= *b as u64;
            h = h.wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    println!("cargo:rustc-env=ISPH_SOLVER_SOURCE_HASH={h:016x}");
    // Every file by name: a directory in rerun-if-changed was seen not to
    // trigger a rerun after an edit inside it, which left stale case ids.
    println!("cargo:rerun-if-changed={}", solver.join("src").display());
    for p in &list {
        println!("cargo:rerun-if-changed={}", p.display());
    }
    println!(
        "cargo:rerun-if-changed={}",
        solver.join("Cargo.toml").display()
    );
}
