//! Two plain runs of one study at once (as two Slurm array tasks, or a task
//! and a user, sharing one `cases/` folder): every case is computed exactly
//! once. Each process logs `<case>: done in ...` for a case it computed and
//! `<case>: skipped: running elsewhere, claimed by ...` for one the other
//! holds; each case.json names the process that computed it.
//!
//! The study runs in a temp copy of the repository layout, as in kill.rs.

#![cfg(unix)]

use isph_harness::testing as common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

const STUDY: &str = r#"name = "claims"
description = "claims test: six short cases run by two processes at once"
spacings_m = [0.008, 0.01]
kernels = ["cubic", "wendland", "quintic"]
end_time_s = 0.35

[[experiment]]
key = "exp1"
title = "claims test"
scene = "scenes/ko.toml"

[[experiment.probe]]
name = "front_x_m"
label = "surge front"
no_reference = "claims test: not scored"
"#;

const CASES: usize = 6;

fn layout() -> PathBuf {
    let root = common::temp("claims");
    std::fs::create_dir_all(root.join("studies/scenes")).unwrap();
    std::fs::create_dir_all(root.join("xtask")).unwrap();
    std::fs::write(root.join("studies/claims.toml"), STUDY).unwrap();
    std::fs::write(root.join("studies/scenes/ko.toml"), common::exp1_text()).unwrap();
    root
}

fn study(root: &Path, log: &str) -> Command {
    let mut cmd = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_xtask")));
    cmd.args(["study", "claims", "--jobs", "1", "--threads", "1"])
        .env("CARGO_MANIFEST_DIR", root.join("xtask"))
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(root.join(log)).unwrap());
    cmd
}

/// Labels of the cases a log says were computed (`done in`) and skipped as
/// claimed by the other run.
fn log_lines(text: &str) -> (Vec<String>, Vec<String>) {
    let mut done = Vec::new();
    let mut skipped = Vec::new();
    for l in text.lines() {
        if let Some((label, rest)) = l.split_once(": ") {
            if rest.starts_with("done in ") {
                done.push(label.to_string());
            } else if rest.starts_with("skipped: running elsewhere, claimed by ") {
                skipped.push(label.to_string());
            }
        }
    }
    (done, skipped)
}

#[test]
fn two_runs_of_one_study_at_once_compute_every_case_exactly_once() {
    let root = layout();
    let mut a = study(&root, "a.log").spawn().unwrap();
    let mut b = study(&root, "b.log").spawn().unwrap();
    let (pa, pb) = (a.id(), b.id());
    let (sa, sb) = (a.wait().unwrap(), b.wait().unwrap());
    let la = std::fs::read_to_string(root.join("a.log")).unwrap();
    let lb = std::fs::read_to_string(root.join("b.log")).unwrap();
    assert!(sa.success() && sb.success(), "a: {sa}\n{la}\nb: {sb}\n{lb}");
    let (da, ka) = log_lines(&la);
    let (db, kb) = log_lines(&lb);

    // Every case computed once: by one process, never by both.
    let mut count: BTreeMap<&str, usize> = BTreeMap::new();
    for l in da.iter().chain(&db) {
        *count.entry(l.as_str()).or_default() += 1;
    }
    assert_eq!(
        count.len(),
        CASES,
        "cases computed: {count:?}\na:\n{la}\nb:\n{lb}"
    );
    assert!(
        count.values().all(|&n| n == 1),
        "a case computed twice: {count:?}\na:\n{la}\nb:\n{lb}"
    );
    // The runs did overlap (each left at least one case to the other), so
    // the claims were exercised, not just the "already complete" check.
    assert!(
        !ka.is_empty() && !kb.is_empty(),
        "no case was left to the other run: the runs did not overlap\na:\n{la}\nb:\n{lb}"
    );
    for k in ka.iter() {
        assert!(db.contains(k), "a skipped {k}, but b did not compute it");
    }
    for k in kb.iter() {
        assert!(da.contains(k), "b skipped {k}, but a did not compute it");
    }

    // Each case folder is complete and names the process that computed it.
    let cases = root.join("reports/cases");
    let mut by: BTreeMap<u32, usize> = BTreeMap::new();
    let mut leftovers = Vec::new();
    for e in std::fs::read_dir(&cases).unwrap().flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        if name.contains('.') {
            leftovers.push(name);
            continue;
        }
        let rec: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(e.path().join("case.json")).unwrap())
                .unwrap();
        let who = rec["computed_by"].as_str().unwrap().to_string();
        let pid = [pa, pb]
            .into_iter()
            .find(|p| who.ends_with(&format!("(pid {p})")))
            .unwrap_or_else(|| panic!("{name}: computed by {who}, neither {pa} nor {pb}"));
        *by.entry(pid).or_default() += 1;
    }
    assert_eq!(by.values().sum::<usize>(), CASES, "{by:?}");
    assert_eq!(by.get(&pa).copied().unwrap_or(0), da.len(), "{by:?}");
    assert_eq!(by.get(&pb).copied().unwrap_or(0), db.len(), "{by:?}");
    // No claim, partial folder or temporary file is left.
    assert!(leftovers.is_empty(), "left in cases/: {leftovers:?}");

    // A third run finds everything complete and computes nothing.
    let out = Command::new(PathBuf::from(env!("CARGO_BIN_EXE_xtask")))
        .args(["study", "claims", "--jobs", "1"])
        .env("CARGO_MANIFEST_DIR", root.join("xtask"))
        .stdin(Stdio::null())
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(out.status.success(), "{stderr}");
    assert!(
        stderr.contains(&format!("0 cases to run, {CASES} already complete")),
        "{stderr}"
    );
    let _ = std::fs::remove_dir_all(&root);
}
