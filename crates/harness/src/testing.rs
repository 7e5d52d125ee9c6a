//! Helpers of the integration tests that drive the project's binaries
//! (`crates/cli/tests`, `xtask/tests`): the checkout, temp folders, a
//! folder's files, the shipped experiment 1 scene. The binaries themselves
//! come from cargo (`env!("CARGO_BIN_EXE_<name>")` in the crate that owns
//! each).

use std::path::{Path, PathBuf};

/// The checkout (two folders above this crate).
pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A fresh, empty folder for one test.
pub fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("isph-test-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Every file and folder under `dir`, relative paths.
pub fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let mut stack = vec![dir.to_path_buf()];
    while let Some(d) = stack.pop() {
        let Ok(rd) = std::fs::read_dir(&d) else {
            continue;
        };
        for e in rd.flatten() {
            let p = e.path();
            out.push(p.strip_prefix(dir).unwrap().to_path_buf());
            if p.is_dir() {
                stack.push(p);
            }
        }
    }
    out.sort();
    out
}

/// Experiment 1's scene text, as shipped.
pub fn exp1_text() -> String {
    std::fs::read_to_string(workspace().join("studies/scenes/koshizuka_oka_1996.toml")).unwrap()
}
