//! A study, or a task on the study pipeline, as a Slurm job array
//! (`cargo xtask study <name> --slurm`, `cargo xtask stress --slurm`,
//! `cargo xtask stabilisation --slurm`).
//!
//! `reports/<study or task>/slurm/` receives
//!
//! - `bin/xtask-<sha256>`: a copy of the study binary that wrote the scripts
//!   (a later `cargo build` cannot change what queued tasks run);
//! - `array.sh`: one array task per shard of the planned cases; a task
//!   checks that the binary is the one named (sha256) and built from the
//!   solver source named (`xtask source-hash`), then runs
//!   `xtask study <name> --shard slurm --no-report` (a task: `xtask stress
//!   --shard slurm`, which writes no report either): its shard is
//!   `SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT`, each case is claimed
//!   before it runs and finished cases are skipped;
//! - `report.sh`: the dependent job (`--dependency=afterany:<array>`) that
//!   writes the report from the case folders present (a study:
//!   `--report-only`, listing the cases no task finished; a task: the task
//!   itself, which reads every case its tasks computed and computes what
//!   they left);
//! - `logs/`: the jobs' output; `jobs.txt`: one line per submission.

use crate::case::Case;
use crate::store;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::process::Command;

/// Slurm's default MaxArraySize is 1001 (indices 0..=1000).
pub const MAX_ARRAY_SIZE: usize = 1000;

/// What `--slurm` was asked.
#[derive(Clone, Debug)]
pub struct SlurmOptions {
    /// The checkout: studies/, reports/.
    pub root: PathBuf,
    /// Array tasks (default: one per planned case, at most 1000).
    pub array_size: Option<usize>,
    pub partition: Option<String>,
    /// Time limit of each array task (Slurm's format, e.g. 01:00:00).
    pub time: String,
    pub cpus_per_task: usize,
    /// Write and print the scripts, submit nothing.
    pub dry_run: bool,
    /// The study binary to run on the compute nodes (this one).
    pub binary: PathBuf,
}

/// What a submission runs: a study's cases, or a task's (`stress`,
/// `stabilisation`), and the commands that compute and report them.
#[derive(Clone, Debug)]
pub struct SlurmWork {
    /// The job names' stem: `convergence`, `convergence-quick`, `stress`.
    pub tag: String,
    /// How the scripts name it: "study `convergence` (quick)".
    pub title: String,
    /// The planned cases (the array's shards split them in this order).
    pub cases: Vec<Case>,
    /// The report's folder.
    pub out_dir: PathBuf,
    /// The scripts' folder: a study's `<out_dir>/slurm/`; a task's
    /// `reports/slurm/<tag>/`, since a task replaces its report folder
    /// whole (`publish_dir`), which would take the logs and binary along.
    pub slurm_dir: PathBuf,
    /// The xtask command words of an array task, before `--shard slurm`.
    pub task_args: String,
    /// Words after `--shard slurm` (a study: one case at a time, no report).
    pub task_tail: String,
    /// The xtask command words of the report job.
    pub report_args: String,
    /// The command that wrote the scripts, without the Slurm options.
    pub command: String,
    /// What the report job does, for its script's head.
    pub report_does: String,
    /// The report job computes cases too (a task's: what its array left,
    /// and the stress task's fine column, live): it gets the array tasks'
    /// CPUs; a study's report job reads cases only and gets one.
    pub report_computes: bool,
}

/// A study's work: its planned cases; array tasks run `study <name>
/// --shard slurm --no-report`, the report job `study <name> --report-only`.
pub fn study_work(
    root: &Path,
    name: &str,
    quick: bool,
) -> Result<SlurmWork, Box<dyn std::error::Error>> {
    let study = crate::load_study(root, name)?;
    let cases: Vec<Case> = crate::case::plan(&study, quick)?;
    let q = if quick { " --quick" } else { "" };
    let out_dir = crate::output_dir(root, &study.name, quick);
    Ok(SlurmWork {
        tag: format!("{}{}", study.name, if quick { "-quick" } else { "" }),
        title: format!("study `{}`{}", study.name, if quick { " (quick)" } else { "" }),
        slurm_dir: out_dir.join("slurm"),
        out_dir,
        task_args: format!("study {}{q}", study.name),
        task_tail: r#" --jobs 1 --threads "${SLURM_CPUS_PER_TASK:-1}" --no-report"#.into(),
        report_args: format!("study {}{q} --report-only --jobs 1", study.name),
        command: format!("cargo xtask study {}{q}", study.name),
        report_does: "results.csv/.parquet, figures and README.md from the case folders present. \
                      Cases no task finished are listed under \"Cases not finished\"; no case is run here"
            .into(),
        report_computes: false,
        cases,
    })
}

/// The scripts written for one submission.
#[derive(Clone, Debug)]
pub struct SlurmPlan {
    pub dir: PathBuf,
    pub array_script: PathBuf,
    pub report_script: PathBuf,
    pub binary: PathBuf,
    pub binary_sha256: String,
    pub source_hash: String,
    pub array_size: usize,
    pub planned: usize,
    pub complete: usize,
    pub logs: PathBuf,
    /// The report the report job writes.
    pub readme: PathBuf,
}

/// Job ids of a submission.
#[derive(Clone, Debug, PartialEq)]
pub struct Submitted {
    pub array_job: String,
    pub report_job: String,
}

/// The shard of this array task: `SLURM_ARRAY_TASK_ID` of
/// `SLURM_ARRAY_TASK_COUNT`, for an array numbered 1..=N (as `array.sh`).
pub fn shard_from_env() -> Result<(usize, usize), String> {
    shard_from(|k| std::env::var(k).ok())
}

fn shard_from(var: impl Fn(&str) -> Option<String>) -> Result<(usize, usize), String> {
    let get = |k: &str| -> Result<usize, String> {
        let v = var(k).ok_or_else(|| {
            format!(
                "--shard slurm: {k} is not set (this is not a Slurm array task; use --shard K/N)"
            )
        })?;
        v.trim()
            .parse()
            .map_err(|_| format!("--shard slurm: {k}='{v}' is not a whole number"))
    };
    let (k, n) = (get("SLURM_ARRAY_TASK_ID")?, get("SLURM_ARRAY_TASK_COUNT")?);
    for (name, want) in [("SLURM_ARRAY_TASK_MIN", 1), ("SLURM_ARRAY_TASK_MAX", n)] {
        if var(name).is_some() {
            let v = get(name)?;
            if v != want {
                return Err(format!(
                    "--shard slurm: {name} is {v}, but the shard of a task is TASK_ID/TASK_COUNT, \
                     so the array must be numbered 1-{n} (as array.sh is); to run only some \
                     cases again, resubmit the whole array: finished cases are skipped"
                ));
            }
        }
    }
    if k == 0 || k > n {
        return Err(format!(
            "--shard slurm: SLURM_ARRAY_TASK_ID {k} is outside 1..={n} (SLURM_ARRAY_TASK_COUNT)"
        ));
    }
    Ok((k, n))
}

/// Slurm's time formats: minutes, MM:SS, HH:MM:SS, D-HH, D-HH:MM, D-HH:MM:SS.
pub fn check_time(s: &str) -> Result<String, String> {
    let bad = || {
        format!("--time '{s}': expected a Slurm time limit, e.g. 01:30:00 (HH:MM:SS), 90 (minutes) or 1-12:00:00 (D-HH:MM:SS)")
    };
    let (days, rest) = match s.split_once('-') {
        Some((d, r)) => (Some(d), r),
        None => (None, s),
    };
    let parts: Vec<&str> = rest.split(':').collect();
    let num = |p: &str| !p.is_empty() && p.len() <= 4 && p.bytes().all(|b| b.is_ascii_digit());
    if days.is_some_and(|d| !num(d)) || parts.len() > 3 || !parts.iter().all(|p| num(p)) {
        return Err(bad());
    }
    Ok(s.to_string())
}

/// A partition name (no spaces or quotes: it goes into the script).
pub fn check_name(what: &str, s: &str) -> Result<String, String> {
    if s.is_empty()
        || !s
            .bytes()
            .all(|b| b.is_ascii_alphanumeric() || b"-_.,".contains(&b))
    {
        return Err(format!(
            "--{what} '{s}': expected letters, digits and - _ . , only"
        ));
    }
    Ok(s.to_string())
}

fn sha256_hex(bytes: &[u8]) -> String {
    use sha2::Digest;
    sha2::Sha256::digest(bytes)
        .iter()
        .map(|b| format!("{b:02x}"))
        .collect()
}

/// The text with its first letter upper-case (a sentence's head).
fn capitalised(s: &str) -> String {
    let mut c = s.chars();
    c.next()
        .map(|f| f.to_uppercase().chain(c).collect())
        .unwrap_or_default()
}

/// Single-quoted for bash.
fn sh(p: &Path) -> String {
    format!("'{}'", p.display().to_string().replace('\'', r"'\''"))
}

fn env_err(path: &Path, what: &str, e: impl std::fmt::Display) -> crate::EnvironmentError {
    crate::EnvironmentError(format!("{}: {what}: {e}", path.display()))
}

/// The common head of both scripts: which binary, which source, and the
/// checks that refuse another.
fn checks(plan: &SlurmPlan, root: &Path, resubmit: &str) -> String {
    format!(
        r#"set -euo pipefail

# ---- site set-up: load what your site needs here (the binary needs only the C
# library of the machine it was built on; no cargo, no Rust), e.g.
# module load gcc

# ---- generated: what runs (regenerate with the command below rather than edit)
ROOT={root}   # the checkout: studies/, reference_data/, reports/
BIN={bin}
BIN_SHA256={sha}
SOURCE_HASH={source}   # isph_solver::source hash the binary was built from
RESUBMIT={resubmit}

# Refuse to run another binary, or one built from another solver source (exit 3,
# an environment failure: nothing was run).
if [ ! -x "$BIN" ]; then
    echo "error: $BIN: the study binary is missing; resubmit with: $RESUBMIT" >&2; exit 3
fi
got=$(sha256sum "$BIN" | cut -d' ' -f1)
if [ "$got" != "$BIN_SHA256" ]; then
    echo "error: $BIN: sha256 $got, but this script was written for $BIN_SHA256; resubmit with: $RESUBMIT" >&2; exit 3
fi
got=$("$BIN" source-hash)
if [ "$got" != "$SOURCE_HASH" ]; then
    echo "error: $BIN was built from solver source $got, not $SOURCE_HASH; resubmit with: $RESUBMIT" >&2; exit 3
fi
# xtask finds the checkout through CARGO_MANIFEST_DIR (<checkout>/xtask), which
# cargo sets; no cargo runs here, so set it.
export CARGO_MANIFEST_DIR="$ROOT/xtask"
cd "$ROOT"
"#,
        root = sh(root),
        bin = sh(&plan.binary),
        sha = plan.binary_sha256,
        source = plan.source_hash,
        resubmit = sh(Path::new(resubmit)),
    )
}

/// Write the work's `slurm_dir` (binary copy, array.sh, report.sh, logs/).
pub fn prepare(
    opts: &SlurmOptions,
    work: &SlurmWork,
) -> Result<SlurmPlan, Box<dyn std::error::Error>> {
    let root = &opts.root;
    crate::check_solver_hash(root)?;
    let cases = &work.cases;
    let out_dir = &work.out_dir;
    let cases_root = crate::cases_root(root);
    crate::store::adopt_own_cases(&out_dir.join("cases"), &cases_root).map_err(|e| {
        env_err(
            &cases_root,
            "cannot move the study's case folders into it",
            e,
        )
    })?;
    let complete = cases
        .iter()
        .filter(|c| store::is_complete(&cases_root, &c.id))
        .count();
    let array_size = opts
        .array_size
        .unwrap_or(cases.len())
        .clamp(1, cases.len().clamp(1, MAX_ARRAY_SIZE));
    let dir = work.slurm_dir.clone();
    let logs = dir.join("logs");
    for d in [&cases_root, &logs, &dir.join("bin")] {
        std::fs::create_dir_all(d).map_err(|e| env_err(d, "cannot create folder", e))?;
    }
    // The binary, copied under its sha256 (atomically: copy, then rename).
    let bytes = std::fs::read(&opts.binary).map_err(|e| env_err(&opts.binary, "cannot read", e))?;
    let sha = sha256_hex(&bytes);
    let bin = dir.join("bin").join(format!("xtask-{}", &sha[..16]));
    if !bin.is_file() || sha256_hex(&std::fs::read(&bin).unwrap_or_default()) != sha {
        let tmp = isph_io::atomic::with_suffix(&bin, &format!(".{}.tmp", std::process::id()));
        std::fs::copy(&opts.binary, &tmp)
            .and_then(|_| std::fs::rename(&tmp, &bin))
            .map_err(|e| {
                let _ = std::fs::remove_file(&tmp);
                env_err(&bin, "cannot copy the study binary", e)
            })?;
    }
    let mut resubmit = format!("{} --slurm", work.command);
    if let Some(n) = opts.array_size {
        let _ = write!(resubmit, " --array-size {n}");
    }
    if let Some(p) = &opts.partition {
        let _ = write!(resubmit, " --partition {p}");
    }
    let _ = write!(
        resubmit,
        " --time {} --cpus-per-task {}",
        opts.time, opts.cpus_per_task
    );
    let mut plan = SlurmPlan {
        array_script: dir.join("array.sh"),
        report_script: dir.join("report.sh"),
        dir: dir.clone(),
        binary: bin,
        binary_sha256: sha,
        source_hash: crate::case::solver_source_hash().to_string(),
        array_size,
        planned: cases.len(),
        complete,
        logs: logs.clone(),
        readme: out_dir.join("README.md"),
    };
    let partition = opts
        .partition
        .as_ref()
        .map(|p| format!("#SBATCH --partition={p}\n"))
        .unwrap_or_default();
    let scripts = Scripts {
        work,
        n_cases: cases.len(),
        array_size,
        resubmit: &resubmit,
        plan: &plan,
        cases_root: &cases_root,
        logs: &logs,
        partition: &partition,
        root,
        opts,
    };
    let (a, r) = (array_sh(scripts), report_sh(scripts));

    for (path, text) in [(&plan.array_script, &a), (&plan.report_script, &r)] {
        isph_io::write_atomic(path, text.as_bytes())?;
        #[cfg(unix)]
        {
            use std::os::unix::fs::PermissionsExt;
            let _ = std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o755));
        }
    }
    plan.dir = dir;
    Ok(plan)
}

/// Site-specific lines of both scripts, commented out.
const SITE: &str =
    "# Site-specific lines: uncomment and adapt (a second '#' disables an #SBATCH line).
##SBATCH --account=<your project account>
##SBATCH --qos=<qos>
##SBATCH --mem-per-cpu=2G
";

/// What the two job scripts say.
#[derive(Clone, Copy)]
struct Scripts<'a> {
    work: &'a SlurmWork,
    n_cases: usize,
    array_size: usize,
    /// The command that writes and submits the scripts again.
    resubmit: &'a str,
    plan: &'a SlurmPlan,
    cases_root: &'a Path,
    logs: &'a Path,
    partition: &'a str,
    root: &'a Path,
    opts: &'a SlurmOptions,
}

/// array.sh: one shard of cases per array task.
fn array_sh(x: Scripts) -> String {
    format!(
        r#"#!/bin/bash
# {title_head}: {n_cases} cases in {array_size} array tasks, one shard each (task K runs every
# {array_size}-th case from the K-th, in plan order). Written by `{resubmit}`,
# which submits it with `sbatch --parsable {script}`.
#
# Each task runs the study binary named below (no cargo on the compute nodes).
# Case folders in {cases_root}/ are the unit of work:
# a case is claimed (<id>.claim) before it runs, written as <id>.partial and
# renamed when complete; finished cases are skipped, so resubmitting this array
# after a failure (time limit, node crash, full disk) computes only what is missing.
# A task killed at its time limit loses the case it was running, nothing else.
# Exit codes: 0 done, 2 bad input, 3 environment failure (disk full, quota,
# wrong binary).
#SBATCH --job-name=isph-{tag}
#SBATCH --array=1-{array_size}
#SBATCH --ntasks=1
#SBATCH --cpus-per-task={cpus}
#SBATCH --time={time}
{partition}#SBATCH --output={logs}/task-%A_%a.out
{SITE}
{checks}
echo "isph {tag}: array task ${{SLURM_ARRAY_TASK_ID}} of ${{SLURM_ARRAY_TASK_COUNT}}, job ${{SLURM_JOB_ID}}, on $(hostname), $(date -u '+%F %T') UTC"
# --shard slurm: this task's shard is SLURM_ARRAY_TASK_ID/SLURM_ARRAY_TASK_COUNT;
# it writes no report: the report job does, once every task has ended.
exec "$BIN" {task_args} --shard slurm{task_tail}
"#,
        title_head = capitalised(&x.work.title),
        n_cases = x.n_cases,
        array_size = x.array_size,
        resubmit = x.resubmit,
        script = x.plan.array_script.display(),
        cases_root = x.cases_root.display(),
        tag = x.work.tag,
        cpus = x.opts.cpus_per_task,
        time = x.opts.time,
        partition = x.partition,
        logs = x.logs.display(),
        checks = checks(x.plan, x.root, x.resubmit),
        task_args = x.work.task_args,
        task_tail = x.work.task_tail,
    )
}

/// report.sh: the report once every array task has ended.
fn report_sh(x: Scripts) -> String {
    format!(
        r#"#!/bin/bash
# The report of {title}, once every task of its array has ended
# (submitted with --dependency=afterany:<array job>, so it runs after failed or
# timed-out tasks too), in {out_dir}/: {report_does}.
#SBATCH --job-name=isph-{tag}-report
#SBATCH --ntasks=1
#SBATCH --cpus-per-task={cpus}
#SBATCH --time={time}
{partition}#SBATCH --output={logs}/report-%j.out
{SITE}
{checks}
exec "$BIN" {report_args}
"#,
        title = x.work.title,
        out_dir = x.work.out_dir.display(),
        report_does = x.work.report_does,
        tag = x.work.tag,
        cpus = if x.work.report_computes {
            x.opts.cpus_per_task
        } else {
            1
        },
        time = if x.work.report_computes {
            &x.opts.time
        } else {
            "00:30:00"
        },
        partition = x.partition,
        logs = x.logs.display(),
        checks = checks(x.plan, x.root, x.resubmit),
        report_args = x.work.report_args,
    )
}

fn sbatch(args: &[&str], root: &Path) -> Result<String, crate::EnvironmentError> {
    let out = Command::new("sbatch")
        .arg("--parsable")
        .args(args)
        .current_dir(root)
        .output()
        .map_err(|e| {
            crate::EnvironmentError(format!(
                "cannot run sbatch: {e} (is Slurm installed here? --dry-run writes the scripts only)"
            ))
        })?;
    if !out.status.success() {
        return Err(crate::EnvironmentError(format!(
            "sbatch {} failed ({}): {}",
            args.join(" "),
            out.status,
            String::from_utf8_lossy(&out.stderr).trim()
        )));
    }
    // "<id>" or "<id>;<cluster>"
    let text = String::from_utf8_lossy(&out.stdout);
    let id = text.trim().split(';').next().unwrap_or("").to_string();
    if id.is_empty() || !id.bytes().all(|b| b.is_ascii_digit()) {
        return Err(crate::EnvironmentError(format!(
            "sbatch {}: no job id in its output '{}'",
            args.join(" "),
            text.trim()
        )));
    }
    Ok(id)
}

/// Submit the array, then the report job after it; one line is appended
/// to `jobs.txt`.
pub fn submit(plan: &SlurmPlan, root: &Path) -> Result<Submitted, Box<dyn std::error::Error>> {
    let array = plan.array_script.display().to_string();
    let array_job = sbatch(&[&array], root)?;
    let dep = format!("--dependency=afterany:{array_job}");
    let report = plan.report_script.display().to_string();
    let report_job = sbatch(&[&dep, &report], root)?;
    let line = format!(
        "{} UTC  array {array_job} ({} tasks)  report {report_job}  binary {}  source {}\n",
        crate::claim::utc(
            std::time::SystemTime::now()
                .duration_since(std::time::UNIX_EPOCH)
                .unwrap_or_default()
                .as_secs()
        ),
        plan.array_size,
        plan.binary.display(),
        plan.source_hash
    );
    let jobs = plan.dir.join("jobs.txt");
    let mut text = std::fs::read_to_string(&jobs).unwrap_or_default();
    text.push_str(&line);
    isph_io::write_atomic(&jobs, text.as_bytes())?;
    Ok(Submitted {
        array_job,
        report_job,
    })
}

/// How to follow a submission (or what a dry run would submit).
pub fn follow_text(plan: &SlurmPlan, sub: Option<&Submitted>, root: &Path) -> String {
    let rel = |p: &Path| p.strip_prefix(root).unwrap_or(p).display().to_string();
    let (array, report) = (rel(&plan.array_script), rel(&plan.report_script));
    let mut s = format!(
        "{} cases planned, {} complete already (skipped by the tasks); {} array tasks
scripts: {array}  {report}
binary:  {} (sha256 {}, solver source {})
",
        plan.planned,
        plan.complete,
        plan.array_size,
        rel(&plan.binary),
        &plan.binary_sha256[..16],
        plan.source_hash
    );
    match sub {
        Some(j) => {
            let (a, r, logs) = (&j.array_job, &j.report_job, rel(&plan.logs));
            let readme = rel(&plan.readme);
            let _ = write!(
                s,
                "submitted: array job {a} ({} tasks), report job {r} (runs after the array: afterany)
follow:  squeue -j {a},{r}
logs:    {logs}/task-{a}_<K>.out, {logs}/report-{r}.out
report:  {readme} once job {r} has ended
cancel:  scancel {a} {r}
",
                plan.array_size
            );
        }
        None => {
            let _ = write!(
                s,
                "dry run: nothing submitted; to submit by hand:
  id=$(sbatch --parsable {array})
  sbatch --dependency=afterany:$id {report}
"
            );
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    fn env(v: &[(&str, &str)]) -> impl Fn(&str) -> Option<String> {
        let m: BTreeMap<String, String> = v
            .iter()
            .map(|(k, x)| (k.to_string(), x.to_string()))
            .collect();
        move |k| m.get(k).cloned()
    }

    #[test]
    fn the_shard_of_an_array_task() {
        let ok = env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "12"),
            ("SLURM_ARRAY_TASK_MIN", "1"),
            ("SLURM_ARRAY_TASK_MAX", "12"),
        ]);
        assert_eq!(shard_from(ok), Ok((3, 12)));
        let e = shard_from(env(&[])).unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID is not set"), "{e}");
        // an array resubmitted as --array=3,7 would shard wrongly: refused
        let e = shard_from(env(&[
            ("SLURM_ARRAY_TASK_ID", "3"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
            ("SLURM_ARRAY_TASK_MIN", "3"),
            ("SLURM_ARRAY_TASK_MAX", "7"),
        ]))
        .unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_MIN is 3"), "{e}");
        let e = shard_from(env(&[
            ("SLURM_ARRAY_TASK_ID", "x"),
            ("SLURM_ARRAY_TASK_COUNT", "2"),
        ]))
        .unwrap_err();
        assert!(e.contains("SLURM_ARRAY_TASK_ID='x'"), "{e}");
    }

    #[test]
    fn time_limits_and_names() {
        for t in ["01:00:00", "90", "30:00", "1-12", "1-12:00", "2-00:00:00"] {
            assert_eq!(check_time(t).as_deref(), Ok(t), "{t}");
        }
        for t in ["", "1h", "01:00:00:00", "a-01", "01::00", "1 0"] {
            assert!(check_time(t).is_err(), "{t}");
        }
        assert!(check_name("partition", "cpu_long").is_ok());
        assert!(check_name("partition", "a b").is_err());
        assert!(check_name("partition", "x\n#SBATCH --y").is_err());
    }

    #[test]
    fn how_to_follow_a_submission() {
        let root = Path::new("/r");
        let dir = root.join("reports/s/slurm");
        let plan = SlurmPlan {
            array_script: dir.join("array.sh"),
            report_script: dir.join("report.sh"),
            binary: dir.join("bin/xtask-0123"),
            binary_sha256: "0123456789abcdef0123".into(),
            source_hash: "feed".into(),
            array_size: 4,
            planned: 6,
            complete: 2,
            logs: dir.join("logs"),
            readme: root.join("reports/s/README.md"),
            dir,
        };
        let head = "6 cases planned, 2 complete already (skipped by the tasks); 4 array tasks\n\
                    scripts: reports/s/slurm/array.sh  reports/s/slurm/report.sh\n\
                    binary:  reports/s/slurm/bin/xtask-0123 (sha256 0123456789abcdef, solver source feed)\n";
        assert_eq!(
            follow_text(&plan, None, root),
            format!(
                "{head}dry run: nothing submitted; to submit by hand:\n  \
                 id=$(sbatch --parsable reports/s/slurm/array.sh)\n  \
                 sbatch --dependency=afterany:$id reports/s/slurm/report.sh\n"
            )
        );
        let sub = Submitted {
            array_job: "11".into(),
            report_job: "12".into(),
        };
        assert_eq!(
            follow_text(&plan, Some(&sub), root),
            format!(
                "{head}submitted: array job 11 (4 tasks), report job 12 (runs after the array: afterany)\n\
                 follow:  squeue -j 11,12\n\
                 logs:    reports/s/slurm/logs/task-11_<K>.out, reports/s/slurm/logs/report-12.out\n\
                 report:  reports/s/README.md once job 12 has ended\n\
                 cancel:  scancel 11 12\n"
            )
        );
    }

    /// A task's scripts run the task on a shard and then the task itself
    /// (which computes what the array left and its live cases, so its
    /// report job gets the tasks' CPUs and time); a study's report job
    /// reads cases only: one CPU, 30 minutes.
    #[test]
    fn a_task_and_a_study_get_their_own_job_commands() {
        let root = std::env::temp_dir().join(format!("isph-slurm-work-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let opts = SlurmOptions {
            root: root.clone(),
            array_size: None,
            partition: Some("cpu".into()),
            time: "02:00:00".into(),
            cpus_per_task: 4,
            dry_run: true,
            binary: std::env::current_exe().unwrap(),
        };
        let work = |tag: &str, args: &str, computes: bool| SlurmWork {
            tag: tag.into(),
            title: format!("task `{args}`"),
            cases: Vec::new(),
            out_dir: root.join("reports").join(tag),
            slurm_dir: root.join("reports/slurm").join(tag),
            task_args: args.into(),
            task_tail: if computes {
                String::new()
            } else {
                " --no-report".into()
            },
            report_args: if computes {
                args.into()
            } else {
                format!("{args} --report-only")
            },
            command: format!("cargo xtask {args}"),
            report_does: "the report".into(),
            report_computes: computes,
        };
        let read = |p: &Path| std::fs::read_to_string(p).unwrap();
        let task = prepare(&opts, &work("stress", "stress --scheme both", true)).unwrap();
        let (a, r) = (read(&task.array_script), read(&task.report_script));
        assert!(
            a.starts_with("#!/bin/bash\n# Task `stress --scheme both`: 0 cases in 1 array tasks"),
            "{a}"
        );
        assert!(
            a.contains("\nexec \"$BIN\" stress --scheme both --shard slurm\n"),
            "{a}"
        );
        assert!(a.contains("#SBATCH --job-name=isph-stress\n"), "{a}");
        assert!(a.contains("RESUBMIT='cargo xtask stress --scheme both --slurm --partition cpu --time 02:00:00 --cpus-per-task 4'"), "{a}");
        assert!(r.contains("\nexec \"$BIN\" stress --scheme both\n"), "{r}");
        assert!(
            r.contains("#SBATCH --cpus-per-task=4\n#SBATCH --time=02:00:00\n"),
            "{r}"
        );
        assert!(task.dir.ends_with("reports/slurm/stress") && task.binary.is_file());
        assert!(task.readme.ends_with("reports/stress/README.md"));
        let study = prepare(&opts, &work("s", "study s", false)).unwrap();
        let (a, r) = (read(&study.array_script), read(&study.report_script));
        assert!(
            a.contains("\nexec \"$BIN\" study s --shard slurm --no-report\n"),
            "{a}"
        );
        assert!(r.contains("\nexec \"$BIN\" study s --report-only\n"), "{r}");
        assert!(
            r.contains("#SBATCH --cpus-per-task=1\n#SBATCH --time=00:30:00\n"),
            "{r}"
        );
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn quoting_for_bash() {
        assert_eq!(sh(Path::new("/a b/c")), "'/a b/c'");
        assert_eq!(sh(Path::new("/it's")), r"'/it'\''s'");
    }
}
