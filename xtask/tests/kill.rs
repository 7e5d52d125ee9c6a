//! Kill a real study process (`xtask study`) with SIGKILL mid-run, then run
//! it again: finished cases are not recomputed (their files are byte- and
//! mtime-identical, the runner reports them as complete), every case folder
//! is complete, and no half-written file or folder is left.
//!
//! The study runs in a temp copy of the repository layout: `xtask` takes the
//! repository root as the parent of `CARGO_MANIFEST_DIR` (its own crate
//! folder), read at run time, so `CARGO_MANIFEST_DIR=<tmp>/xtask` points it
//! at `<tmp>/studies` and `<tmp>/reports`.

#![cfg(unix)]

use isph_harness::testing as common;

use std::collections::BTreeMap;
use std::os::unix::process::ExitStatusExt;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant, SystemTime};

const STUDY: &str = r#"name = "kill"
description = "kill test: four short cases"
spacings_m = [0.008, 0.01]
kernels = ["cubic", "wendland"]
end_time_s = 0.35

[[experiment]]
key = "exp1"
title = "kill test"
scene = "scenes/ko.toml"

[[experiment.probe]]
name = "front_x_m"
label = "surge front"
no_reference = "kill test: not scored"
"#;

const CASES: usize = 4;
/// Files every complete case folder holds.
const CASE_FILES: [&str; 4] = ["case.json", "summary.json", "timeseries.csv", "steps.csv"];

fn layout() -> PathBuf {
    let root = common::temp("kill");
    std::fs::create_dir_all(root.join("studies/scenes")).unwrap();
    std::fs::create_dir_all(root.join("xtask")).unwrap();
    std::fs::write(root.join("studies/kill.toml"), STUDY).unwrap();
    std::fs::write(root.join("studies/scenes/ko.toml"), common::exp1_text()).unwrap();
    root
}

fn study(root: &Path) -> Command {
    let mut cmd = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_xtask")));
    cmd.args(["study", "kill", "--jobs", "1"])
        .env("CARGO_MANIFEST_DIR", root.join("xtask"))
        .stdin(Stdio::null());
    cmd
}

/// Case folders under `cases`: (complete ones, names of the others).
fn case_folders(cases: &Path) -> (Vec<String>, Vec<String>) {
    let (mut done, mut other) = (Vec::new(), Vec::new());
    if let Ok(rd) = std::fs::read_dir(cases) {
        for e in rd.flatten() {
            let name = e.file_name().to_string_lossy().into_owned();
            if e.path().is_dir() && !name.contains('.') {
                done.push(name);
            } else {
                other.push(name);
            }
        }
    }
    done.sort();
    other.sort();
    (done, other)
}

/// A case folder holds every file, each complete (JSON parses; every CSV row
/// has the header's number of fields).
fn assert_complete(dir: &Path) {
    for f in CASE_FILES {
        let p = dir.join(f);
        let text = std::fs::read_to_string(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        if f.ends_with(".json") {
            serde_json::from_str::<serde_json::Value>(&text)
                .unwrap_or_else(|e| panic!("{}: {e}", p.display()));
        } else {
            let mut rows = text.lines().filter(|l| !l.starts_with('#'));
            let n = rows.next().expect("a header").split(',').count();
            let mut count = 0;
            for r in rows {
                assert_eq!(r.split(',').count(), n, "{}: {r}", p.display());
                count += 1;
            }
            assert!(count > 0, "{} has no rows", p.display());
        }
    }
}

fn stamp(dir: &Path) -> BTreeMap<String, (Vec<u8>, SystemTime)> {
    CASE_FILES
        .iter()
        .map(|f| {
            let p = dir.join(f);
            let bytes = std::fs::read(&p).unwrap();
            let mtime = std::fs::metadata(&p).unwrap().modified().unwrap();
            (f.to_string(), (bytes, mtime))
        })
        .collect()
}

#[test]
fn a_killed_study_resumes_without_recomputing_and_leaves_nothing_half_written() {
    let root = layout();
    let cases = root.join("reports/cases");

    // 1. Start the study; SIGKILL it once a case is complete and before the last one is.
    let log = std::fs::File::create(root.join("first.log")).unwrap();
    let mut child = study(&root)
        .stdout(Stdio::null())
        .stderr(log)
        .spawn()
        .unwrap();
    let start = Instant::now();
    loop {
        let (done, _) = case_folders(&cases);
        if !done.is_empty() && done.len() < CASES {
            break;
        }
        if let Some(status) = child.try_wait().unwrap() {
            panic!(
                "the study ended ({status}) before it could be killed with {} cases done; log:\n{}",
                done.len(),
                std::fs::read_to_string(root.join("first.log")).unwrap_or_default()
            );
        }
        assert!(
            start.elapsed() < Duration::from_secs(600),
            "no case finished in 10 minutes"
        );
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap(); // SIGKILL
    let status = child.wait().unwrap();
    assert_eq!(status.signal(), Some(9), "killed by SIGKILL: {status}");

    // Right after the kill: whatever has its final name is complete.
    let (done, other) = case_folders(&cases);
    assert!(!done.is_empty() && done.len() < CASES, "{done:?}");
    for other_name in &other {
        // Only the case that was running may be left, as `<id>.partial`,
        // with its claim `<id>.claim` (stale: its process is dead).
        assert!(
            other_name.ends_with(".partial") || other_name.ends_with(".claim"),
            "unexpected {other_name}"
        );
    }
    let before: BTreeMap<String, _> = done
        .iter()
        .map(|c| {
            assert_complete(&cases.join(c));
            (c.clone(), stamp(&cases.join(c)))
        })
        .collect();
    // Distinct mtimes for anything rewritten from now on.
    std::thread::sleep(Duration::from_millis(20));

    // 2. Run it again, to the end.
    let out = study(&root).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "rerun failed: {stderr}");
    assert!(
        stderr.contains(&format!(
            "{} cases to run, {} already complete",
            CASES - done.len(),
            done.len()
        )),
        "{stderr}"
    );

    // 3. Every case is complete; the ones done before were not recomputed.
    let (all, other) = case_folders(&cases);
    assert_eq!(all.len(), CASES, "{all:?}");
    assert!(other.is_empty(), "left over in cases/: {other:?}");
    for c in &all {
        assert_complete(&cases.join(c));
    }
    for (c, files) in &before {
        let now = stamp(&cases.join(c));
        for (f, (bytes, mtime)) in files {
            assert_eq!(&now[f].0, bytes, "{c}/{f} was rewritten");
            assert_eq!(&now[f].1, mtime, "{c}/{f} was touched");
        }
    }
    for p in common::walk(&root.join("reports")) {
        let name = p.to_string_lossy();
        assert!(
            !(name.ends_with(".partial")
                || name.ends_with(".tmp")
                || name.ends_with(".old")
                || name.contains(".claim")),
            "half-written or stale: {name}"
        );
    }
    assert!(root.join("reports/kill/README.md").is_file());
    let _ = std::fs::remove_dir_all(&root);
}
