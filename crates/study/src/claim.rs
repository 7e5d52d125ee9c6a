//! Claims: a run (a Slurm array task, a user's plain run) claims a case
//! before computing it, so that two runs sharing one `cases/` folder never
//! both compute the same case.
//!
//! A claim is the file `cases/<id>.claim`, created with `O_CREAT | O_EXCL`
//! (`create_new`: atomic on local file systems and on NFSv3+), holding who
//! claimed it (task, host, pid, time). Its holder touches it every
//! [`HEARTBEAT_S`] seconds while the case runs and removes it when the case
//! is published or has failed. A claim is **stale**, and is taken over, when
//!
//! - it was made on this host (same boot) and its process is gone (or the
//!   pid now names another process), or
//! - it has not been touched for [`STALE_AFTER_S`] seconds (its holder, on
//!   any host, was killed: a Slurm time limit's SIGKILL, a node crash).
//!
//! Taking over renames the stale file to a name private to the taker (only
//! one taker's rename succeeds), checks that the file renamed is the one it
//! judged stale, and then creates a fresh claim with `create_new` again.
//!
//! A run ended by SIGTERM (a Slurm time limit sends it before SIGKILL)
//! removes its claims first ([`release_on_sigterm`]), so they need not go
//! stale; SIGKILL, a crash or a lost node leave them to go stale.

use serde::{Deserialize, Serialize};
use std::collections::BTreeSet;
use std::io::{self, Write};
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};
use std::time::{Duration, SystemTime};

/// The holder touches its claims this often.
pub const HEARTBEAT_S: u64 = 60;
/// A claim not touched for this long is stale, whoever holds it.
pub const STALE_AFTER_S: u64 = 600;
/// A claim file that cannot be parsed (its creator is between creating and
/// writing it) counts as held for this long.
const UNREADABLE_GRACE_S: u64 = 60;

/// What a claim file holds.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct ClaimInfo {
    pub case: String,
    /// "slurm job <array>_<task> (job <id>)" or "plain run".
    pub task: String,
    pub host: String,
    pub pid: u32,
    /// /proc/sys/kernel/random/boot_id of the host ("" where unknown).
    pub boot_id: String,
    /// Start time of the process in clock ticks since boot (/proc/<pid>/stat
    /// field 22; 0 where unknown): a reused pid has another.
    pub pid_start: u64,
    pub claimed_unix_s: u64,
}

impl ClaimInfo {
    /// One line for logs and the report.
    pub fn describe(&self) -> String {
        format!(
            "claimed by {} on {} (pid {}) at {} UTC",
            self.task,
            self.host,
            self.pid,
            utc(self.claimed_unix_s)
        )
    }
}

use isph_harness::date::now_s;
pub use isph_harness::date::utc;

fn read_trim(p: &str) -> String {
    std::fs::read_to_string(p)
        .map(|s| s.trim().to_string())
        .unwrap_or_default()
}

/// This host's name (`/proc/sys/kernel/hostname`, else `$HOSTNAME`).
pub fn hostname() -> String {
    let h = read_trim("/proc/sys/kernel/hostname");
    if !h.is_empty() {
        return h;
    }
    std::env::var("HOSTNAME").unwrap_or_else(|_| "unknown-host".into())
}

fn boot_id() -> String {
    read_trim("/proc/sys/kernel/random/boot_id")
}

/// (state, start time) of a process from /proc/<pid>/stat.
fn proc_stat(pid: u32) -> Option<(char, u64)> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/stat")).ok()?;
    // "pid (comm) state ppid ..." where comm may hold spaces and parentheses.
    let rest = &s[s.rfind(')')? + 2..];
    let f: Vec<&str> = rest.split_whitespace().collect();
    let state = f.first()?.chars().next()?;
    // field 22 of the line is index 19 after "pid (comm)"
    let start = f.get(19)?.parse().ok()?;
    Some((state, start))
}

/// Who this process is, as a claim's holder.
pub fn this_task() -> String {
    match (
        std::env::var("SLURM_ARRAY_JOB_ID"),
        std::env::var("SLURM_ARRAY_TASK_ID"),
        std::env::var("SLURM_JOB_ID"),
    ) {
        (Ok(a), Ok(t), Ok(j)) => format!("slurm task {a}_{t} (job {j})"),
        (_, _, Ok(j)) => format!("slurm job {j}"),
        _ => "plain run".into(),
    }
}

fn me(case: &str) -> ClaimInfo {
    let pid = std::process::id();
    ClaimInfo {
        case: case.to_string(),
        task: this_task(),
        host: hostname(),
        pid,
        boot_id: boot_id(),
        pid_start: proc_stat(pid).map_or(0, |s| s.1),
        claimed_unix_s: now_s(),
    }
}

pub fn claim_path(cases_root: &Path, id: &str) -> PathBuf {
    cases_root.join(format!("{id}.claim"))
}

/// Seconds since the file was last touched (0 if in the future).
fn age_s(meta: &std::fs::Metadata) -> u64 {
    meta.modified()
        .ok()
        .and_then(|m| SystemTime::now().duration_since(m).ok())
        .map_or(0, |d| d.as_secs())
}

/// Why a claim is stale, or None while it is held.
fn stale_reason(info: Option<&ClaimInfo>, age: u64) -> Option<String> {
    let Some(info) = info else {
        return (age > UNREADABLE_GRACE_S).then(|| format!("unreadable and untouched for {age} s"));
    };
    if age > STALE_AFTER_S {
        return Some(format!(
            "untouched for {age} s (holders touch it every {HEARTBEAT_S} s)"
        ));
    }
    if info.host == hostname() && !info.boot_id.is_empty() && info.boot_id == boot_id() {
        match proc_stat(info.pid) {
            None => return Some(format!("process {} has ended", info.pid)),
            Some(('Z', _)) | Some(('X', _)) => {
                return Some(format!("process {} has ended (zombie)", info.pid))
            }
            Some((_, start)) if info.pid_start != 0 && start != info.pid_start => {
                return Some(format!("pid {} now names another process", info.pid))
            }
            _ => {}
        }
    }
    None
}

/// The claim on a case, if one is held (not stale) now.
pub fn holder(cases_root: &Path, id: &str) -> Option<ClaimInfo> {
    let path = claim_path(cases_root, id);
    let meta = std::fs::metadata(&path).ok()?;
    let text = std::fs::read_to_string(&path).ok()?;
    let info: Option<ClaimInfo> = serde_json::from_str(&text).ok();
    if stale_reason(info.as_ref(), age_s(&meta)).is_some() {
        return None;
    }
    Some(info.unwrap_or_else(|| being_written(id)))
}

/// What is known of a claim whose file is still being written.
fn being_written(id: &str) -> ClaimInfo {
    ClaimInfo {
        case: id.to_string(),
        task: "a run still writing its claim".into(),
        host: "?".into(),
        pid: 0,
        boot_id: String::new(),
        pid_start: 0,
        claimed_unix_s: now_s(),
    }
}

/// Remove the stale claims under `cases_root` (a run killed between
/// publishing a case and removing its claim leaves one on a complete case,
/// which no later run would claim again), each as a take-over would: moved
/// aside, checked to be the file judged stale, then removed.
pub fn remove_stale(cases_root: &Path) {
    let Ok(rd) = std::fs::read_dir(cases_root) else {
        return;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().into_owned();
        let Some(id) = name.strip_suffix(".claim") else {
            continue;
        };
        let path = e.path();
        let (Ok(text), Ok(meta)) = (std::fs::read_to_string(&path), std::fs::metadata(&path))
        else {
            continue;
        };
        let info: Option<ClaimInfo> = serde_json::from_str(&text).ok();
        if stale_reason(info.as_ref(), age_s(&meta)).is_none() {
            continue;
        }
        let aside = cases_root.join(format!(
            "{id}.claim.stale-{}-{}",
            hostname(),
            std::process::id()
        ));
        if std::fs::rename(&path, &aside).is_ok() {
            if std::fs::read_to_string(&aside).is_ok_and(|t| t != text) {
                let _ = std::fs::hard_link(&aside, &path); // a fresh one: put it back
            }
            let _ = std::fs::remove_file(&aside);
        }
    }
}

/// What a case's claim file says (held or stale), if there is one.
pub fn read(cases_root: &Path, id: &str) -> Option<ClaimInfo> {
    let text = std::fs::read_to_string(claim_path(cases_root, id)).ok()?;
    serde_json::from_str(&text).ok()
}

/// Every claim this process holds (claim file -> its text), for the SIGTERM
/// watcher.
static HELD: Mutex<std::collections::BTreeMap<PathBuf, String>> =
    Mutex::new(std::collections::BTreeMap::new());

fn held() -> std::sync::MutexGuard<'static, std::collections::BTreeMap<PathBuf, String>> {
    HELD.lock().unwrap_or_else(|e| e.into_inner())
}

/// On SIGTERM (a Slurm time limit or `scancel`, a plain `kill`): release
/// the claims this process holds, say which running cases are lost, and
/// exit with 143 (128 + 15), as the default action would end the process.
/// A later run, on any host, then takes those cases at once instead of
/// waiting for the claims to go stale. Installed once, by the runner.
pub fn release_on_sigterm() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let flag = Arc::new(std::sync::atomic::AtomicBool::new(false));
        if signal_hook::flag::register(signal_hook::consts::SIGTERM, Arc::clone(&flag)).is_err() {
            return; // the default action stays: claims go stale instead
        }
        std::thread::spawn(move || loop {
            std::thread::sleep(Duration::from_millis(100));
            if flag.load(std::sync::atomic::Ordering::SeqCst) {
                let mut lost = Vec::new();
                for (path, text) in held().iter() {
                    if std::fs::read_to_string(path).is_ok_and(|t| &t == text) {
                        let _ = std::fs::remove_file(path);
                    }
                    lost.push(
                        path.file_name()
                            .map(|n| n.to_string_lossy().trim_end_matches(".claim").to_string())
                            .unwrap_or_default(),
                    );
                }
                eprintln!(
                    "SIGTERM (a Slurm time limit or scancel, or kill): {} running case(s) lost, their claims released{}{}",
                    lost.len(),
                    if lost.is_empty() { "" } else { ": " },
                    lost.join(", ")
                );
                std::process::exit(143);
            }
        });
    });
}

/// A claim this process holds; removed on drop (if still ours).
#[derive(Debug)]
pub struct Claim {
    path: PathBuf,
    text: String,
    beats: Heartbeat,
}

impl Drop for Claim {
    fn drop(&mut self) {
        self.beats.forget(&self.path);
        held().remove(&self.path);
        if std::fs::read_to_string(&self.path).is_ok_and(|t| t == self.text) {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// The outcome of trying to claim a case.
#[derive(Debug)]
pub enum Acquired {
    /// Ours until dropped.
    Mine(Claim),
    /// Another run holds it.
    HeldBy(ClaimInfo),
}

/// Claims held by this process, touched by [`Heartbeat::run`].
#[derive(Clone, Debug, Default)]
pub struct Heartbeat {
    held: Arc<Mutex<BTreeSet<PathBuf>>>,
}

impl Heartbeat {
    fn add(&self, p: &Path) {
        self.held
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .insert(p.to_path_buf());
    }
    fn forget(&self, p: &Path) {
        self.held
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(p);
    }
    /// Touch every held claim every [`HEARTBEAT_S`] s until `stop` is set.
    pub fn run(&self, stop: &std::sync::atomic::AtomicBool) {
        let mut last = std::time::Instant::now();
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(200));
            if last.elapsed().as_secs() >= HEARTBEAT_S {
                last = std::time::Instant::now();
                let held: Vec<PathBuf> = self
                    .held
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .iter()
                    .cloned()
                    .collect();
                for p in held {
                    if let Ok(f) = std::fs::OpenOptions::new().append(true).open(&p) {
                        let _ = f.set_modified(SystemTime::now());
                    }
                }
            }
        }
    }
}

/// Claim case `id` under `cases_root` (the claim is touched by `beats`).
/// An I/O error other than "already exists" (a full disk, a read-only
/// folder) is returned naming the claim file.
pub fn acquire(cases_root: &Path, id: &str, beats: &Heartbeat) -> io::Result<Acquired> {
    let path = claim_path(cases_root, id);
    let named = |e: io::Error, what: &str| {
        io::Error::new(
            e.kind(),
            format!("{}: cannot {what} the claim file: {e}", path.display()),
        )
    };
    for _ in 0..4 {
        match std::fs::OpenOptions::new()
            .write(true)
            .create_new(true)
            .open(&path)
        {
            Ok(mut f) => {
                let text = serde_json::to_string_pretty(&me(id)).map_err(io::Error::other)?;
                if let Err(e) = f.write_all(text.as_bytes()).and_then(|_| f.sync_all()) {
                    drop(f);
                    let _ = std::fs::remove_file(&path);
                    return Err(named(e, "write"));
                }
                beats.add(&path);
                held().insert(path.clone(), text.clone());
                return Ok(Acquired::Mine(Claim {
                    path,
                    text,
                    beats: beats.clone(),
                }));
            }
            Err(e) if e.kind() == io::ErrorKind::AlreadyExists => {
                let (text, meta) = match (std::fs::read_to_string(&path), std::fs::metadata(&path))
                {
                    (Ok(t), Ok(m)) => (t, m),
                    _ => continue, // released meanwhile: try again
                };
                let info: Option<ClaimInfo> = serde_json::from_str(&text).ok();
                if stale_reason(info.as_ref(), age_s(&meta)).is_none() {
                    return Ok(Acquired::HeldBy(info.unwrap_or_else(|| being_written(id))));
                }
                // Stale: move it aside under a name only this process uses.
                let aside = cases_root.join(format!(
                    "{id}.claim.stale-{}-{}",
                    hostname(),
                    std::process::id()
                ));
                if std::fs::rename(&path, &aside).is_err() {
                    continue; // someone else moved it first
                }
                let moved = std::fs::read_to_string(&aside).unwrap_or_default();
                if moved != text {
                    // A fresh claim was made between our read and our rename:
                    // put it back (hard_link fails if yet another exists).
                    let _ = std::fs::hard_link(&aside, &path);
                    let _ = std::fs::remove_file(&aside);
                    let info = serde_json::from_str(&moved).ok();
                    if let Some(info) = info {
                        return Ok(Acquired::HeldBy(info));
                    }
                    continue;
                }
                let _ = std::fs::remove_file(&aside);
            }
            Err(e) => return Err(named(e, "create")),
        }
    }
    // Four rounds of contention: leave the case to the others.
    Ok(Acquired::HeldBy(
        holder(cases_root, id).unwrap_or_else(|| me(id)),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let d = std::env::temp_dir().join(format!("isph-claim-{}-{name}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn a_held_claim_is_refused_and_released_on_drop() {
        let d = temp("held");
        let beats = Heartbeat::default();
        let Acquired::Mine(c) = acquire(&d, "a", &beats).unwrap() else {
            panic!("first claim refused")
        };
        let text = std::fs::read_to_string(claim_path(&d, "a")).unwrap();
        let info: ClaimInfo = serde_json::from_str(&text).unwrap();
        assert_eq!(info.pid, std::process::id());
        assert_eq!(info.case, "a");
        // This process is alive: a second claim (as from another run) is refused.
        match acquire(&d, "a", &beats).unwrap() {
            Acquired::HeldBy(h) => assert_eq!(h.pid, std::process::id()),
            Acquired::Mine(_) => panic!("claimed twice"),
        }
        assert_eq!(holder(&d, "a").map(|h| h.pid), Some(std::process::id()));
        drop(c);
        assert!(!claim_path(&d, "a").exists());
        assert!(holder(&d, "a").is_none());
        assert!(matches!(
            acquire(&d, "a", &beats).unwrap(),
            Acquired::Mine(_)
        ));
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn a_claim_of_a_dead_process_or_an_old_one_is_taken_over() {
        let d = temp("stale");
        let beats = Heartbeat::default();
        // A process that has ended: spawn one and wait for it.
        let mut child = std::process::Command::new("true").spawn().unwrap();
        let dead = child.id();
        child.wait().unwrap();
        let mut info = me("a");
        info.pid = dead;
        info.pid_start = 0;
        std::fs::write(claim_path(&d, "a"), serde_json::to_string(&info).unwrap()).unwrap();
        assert!(holder(&d, "a").is_none(), "a dead holder's claim is stale");
        let Acquired::Mine(c) = acquire(&d, "a", &beats).unwrap() else {
            panic!("stale claim not taken over")
        };
        let now: ClaimInfo =
            serde_json::from_str(&std::fs::read_to_string(claim_path(&d, "a")).unwrap()).unwrap();
        assert_eq!(now.pid, std::process::id());
        drop(c);
        // Another host's claim: held until untouched for STALE_AFTER_S.
        let mut other = me("b");
        other.host = "elsewhere".into();
        let p = claim_path(&d, "b");
        std::fs::write(&p, serde_json::to_string(&other).unwrap()).unwrap();
        assert!(matches!(
            acquire(&d, "b", &beats).unwrap(),
            Acquired::HeldBy(_)
        ));
        let old = SystemTime::now() - Duration::from_secs(STALE_AFTER_S + 5);
        std::fs::File::options()
            .append(true)
            .open(&p)
            .unwrap()
            .set_modified(old)
            .unwrap();
        assert!(matches!(
            acquire(&d, "b", &beats).unwrap(),
            Acquired::Mine(_)
        ));
        // remove_stale: a dead process's claim goes, a live one stays.
        std::fs::write(claim_path(&d, "c"), serde_json::to_string(&info).unwrap()).unwrap();
        let Acquired::Mine(live) = acquire(&d, "e", &beats).unwrap() else {
            panic!("claim refused")
        };
        remove_stale(&d);
        assert!(
            !claim_path(&d, "c").exists(),
            "a dead process's claim stayed"
        );
        assert!(claim_path(&d, "e").exists(), "a live claim was removed");
        drop(live);
        // No file moved aside is left behind.
        let left: Vec<String> = std::fs::read_dir(&d)
            .unwrap()
            .flatten()
            .map(|e| e.file_name().to_string_lossy().into_owned())
            .filter(|n| n.contains("stale"))
            .collect();
        assert!(left.is_empty(), "{left:?}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
