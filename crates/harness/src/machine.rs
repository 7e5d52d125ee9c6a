//! Facts of the machine a report was made on: CPU model, logical CPUs,
//! memory, git commit.

use std::path::Path;

/// Trimmed standard output of a command that succeeded.
pub fn command_output(program: &str, args: &[&str]) -> Option<String> {
    let out = std::process::Command::new(program)
        .args(args)
        .output()
        .ok()?;
    out.status
        .success()
        .then(|| String::from_utf8_lossy(&out.stdout).trim().to_string())
}

/// The CPU model of /proc/cpuinfo.
pub fn cpu_model() -> Option<String> {
    std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|s| {
        s.lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
    })
}

/// Logical CPUs this process may use.
pub fn logical_cpus() -> usize {
    std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1)
}

/// MemTotal of /proc/meminfo, in kB.
pub fn memory_kb() -> Option<f64> {
    std::fs::read_to_string("/proc/meminfo").ok().and_then(|t| {
        t.lines()
            .find(|l| l.starts_with("MemTotal:"))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|kb| kb.parse::<f64>().ok())
    })
}

/// One line: CPU, logical CPUs, memory, OS and architecture.
pub fn one_line() -> String {
    let cpu = cpu_model().unwrap_or_else(|| "unknown CPU".into());
    let mem = memory_kb()
        .map(|kb| format!(", {:.0} GB RAM", kb / 1024.0 / 1024.0))
        .unwrap_or_default();
    format!(
        "{cpu}, {} logical CPUs{mem}, {} {}",
        logical_cpus(),
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}

/// The git commit of the checkout at `root`, with a note if the working
/// tree has uncommitted changes.
pub fn git_commit(root: &Path) -> String {
    let root_s = root.display().to_string();
    let commit = command_output("git", &["-C", &root_s, "rev-parse", "HEAD"])
        .unwrap_or_else(|| "unknown".into());
    let dirty = command_output(
        "git",
        &[
            "-C",
            &root_s,
            "status",
            "--porcelain",
            "--untracked-files=no",
        ],
    )
    .map(|s| {
        if s.is_empty() {
            ""
        } else {
            " (working tree has uncommitted changes)"
        }
    })
    .unwrap_or("");
    format!("{commit}{dirty}")
}

/// CPU model, logical CPUs, memory, git commit and UTC date, as rows of a
/// report's machine table.
pub fn facts(root: &Path) -> Vec<(String, String)> {
    let nproc = command_output("nproc", &[]).unwrap_or_else(|| logical_cpus().to_string());
    let mem = memory_kb()
        .map(|kb| format!("{:.1} GiB", kb / 1024.0 / 1024.0))
        .unwrap_or_else(|| "?".into());
    vec![
        (
            "CPU".into(),
            cpu_model().unwrap_or_else(|| "unknown".into()),
        ),
        ("logical CPUs (nproc)".into(), nproc),
        ("memory".into(), mem),
        ("git commit".into(), git_commit(root)),
        ("date (UTC)".into(), crate::date::utc(crate::date::now_s())),
    ]
}

#[cfg(test)]
mod tests {
    #[test]
    fn facts_name_the_machine() {
        let f = super::facts(std::path::Path::new("."));
        assert_eq!(f.len(), 5);
        assert!(f[4].1.starts_with("20"), "{f:?}");
        assert!(super::one_line().contains("logical CPUs"));
    }
}
