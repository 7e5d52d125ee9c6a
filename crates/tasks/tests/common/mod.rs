//! Shared helpers of the integration tests: the workspace, temp folders, and
//! the project's binaries (`isph`, `xtask`), built on demand into the target
//! folder this test runs from, with the same profile.

#![allow(dead_code)]

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::{Mutex, OnceLock};

pub fn workspace() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../..")
        .canonicalize()
        .unwrap()
}

/// A fresh, empty folder for one test.
pub fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("isph-tasks-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// (target folder, profile) of the running test executable:
/// `<target>/<profile>/deps/<test>-<hash>`.
fn target_and_profile() -> (PathBuf, String) {
    let exe = std::env::current_exe().unwrap();
    let profile_dir = exe.parent().and_then(Path::parent).unwrap();
    let profile = profile_dir
        .file_name()
        .unwrap()
        .to_string_lossy()
        .into_owned();
    (profile_dir.parent().unwrap().to_path_buf(), profile)
}

static BUILD_LOCK: Mutex<()> = Mutex::new(());

/// Build `package`'s binary `bin` (once per test process) and return its path.
/// Cargo has released the build lock by the time tests run, so this works
/// from `cargo test` on a clean clone; on a warm target it is a no-op.
pub fn binary(package: &str, bin: &str) -> PathBuf {
    static BUILT: OnceLock<Mutex<Vec<String>>> = OnceLock::new();
    let built = BUILT.get_or_init(|| Mutex::new(Vec::new()));
    let _guard = BUILD_LOCK.lock().unwrap_or_else(|e| e.into_inner());
    let (target, profile) = target_and_profile();
    let path = target
        .join(&profile)
        .join(format!("{bin}{}", std::env::consts::EXE_SUFFIX));
    let mut done = built.lock().unwrap();
    if !done.iter().any(|b| b == bin) {
        let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
        let mut cmd = Command::new(cargo);
        cmd.current_dir(workspace())
            .args(["build", "--quiet", "-p", package, "--bin", bin])
            .env("CARGO_TARGET_DIR", &target);
        match profile.as_str() {
            "debug" => {}
            "release" => {
                cmd.arg("--release");
            }
            other => {
                cmd.args(["--profile", other]);
            }
        }
        let status = cmd.status().expect("cargo runs");
        assert!(
            status.success(),
            "cargo build -p {package} --bin {bin} failed"
        );
        done.push(bin.to_string());
    }
    assert!(path.is_file(), "{} was not built", path.display());
    path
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
