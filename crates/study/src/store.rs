//! Case folders: `reports/cases/<id>/` (shared by every study,
//! `crate::cases_root`) holds case.json and the run folder of isph-io (summary.json, timeseries.csv, steps.csv,
//! snapshots/*.{csv,vtu}). A folder is written as `<id>.partial` and renamed
//! into place, so it exists complete or not at all.

use crate::case::Case;
use isph_solver::{RunOutput, Snapshot, Summary};
use serde::{Deserialize, Serialize};
use std::io;
use std::path::{Path, PathBuf};

/// case.json: what was run and how it ended.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct CaseRecord {
    pub id: String,
    pub solver_version: String,
    pub experiment: String,
    pub scene: String,
    pub kernel: String,
    pub spacing_m: f64,
    pub end_time_s: f64,
    pub variant: String,
    /// "complete" or "fault".
    pub status: String,
    pub fault: Option<String>,
    pub wall_s: f64,
    /// Seconds since 1970 when the case finished.
    pub finished_unix_s: u64,
    /// Which run computed it: "<task> on <host> (pid <pid>)", e.g.
    /// "slurm task 12_3 (job 15) on node7 (pid 4242)" or "plain run on ...".
    #[serde(default)]
    pub computed_by: String,
    /// The canonical configuration the id is hashed from.
    pub config: serde_json::Value,
}

/// A finished case read back from its folder.
#[derive(Clone, Debug)]
pub struct CaseData {
    pub dir: PathBuf,
    pub record: CaseRecord,
    pub summary: Summary,
    pub probe_names: Vec<String>,
    pub t: Vec<f64>,
    /// `values[p][k]`: probe p at sample k.
    pub values: Vec<Vec<f64>>,
    pub snapshots: Vec<PathBuf>,
}

impl CaseData {
    pub fn probe(&self, name: &str) -> Option<&[f64]> {
        self.probe_names
            .iter()
            .position(|n| n == name)
            .map(|k| self.values[k].as_slice())
    }
}

pub fn case_dir(cases_root: &Path, id: &str) -> PathBuf {
    cases_root.join(id)
}

pub fn is_complete(cases_root: &Path, id: &str) -> bool {
    case_dir(cases_root, id).join("case.json").is_file()
}

/// Write a complete case folder (through isph-io: `timeseries.csv`,
/// `steps.csv`, `summary.json`, `snapshots/snapshot_t<time>.{csv,vtu}`, plus
/// `case.json`) as `<id>.partial` and rename it into place, replacing an
/// older folder of the same id.
pub fn publish_case(
    cases_root: &Path,
    case: &Case,
    out: &RunOutput,
    snapshots: &[Snapshot],
    wall_s: f64,
) -> io::Result<PathBuf> {
    std::fs::create_dir_all(cases_root).map_err(|e| {
        io::Error::new(
            e.kind(),
            format!(
                "{}: cannot create the cases folder: {e}",
                cases_root.display()
            ),
        )
    })?;
    let final_dir = case_dir(cases_root, &case.id);
    let stamp = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .unwrap_or_default();
    let record = CaseRecord {
        id: case.id.clone(),
        solver_version: out.summary.solver_version.clone(),
        experiment: case.experiment_key.clone(),
        scene: case.scene.name.clone(),
        kernel: case.kernel.name().to_string(),
        spacing_m: case.spacing_m,
        end_time_s: case.end_time_s,
        variant: case.variant.clone(),
        status: if out.fault.is_some() {
            "fault"
        } else {
            "complete"
        }
        .to_string(),
        fault: out.fault.as_ref().map(|f| f.to_string()),
        wall_s,
        finished_unix_s: stamp.as_secs(),
        computed_by: format!(
            "{} on {} (pid {})",
            crate::claim::this_task(),
            crate::claim::hostname(),
            std::process::id()
        ),
        config: serde_json::from_str(&case.config_json).expect("valid JSON"),
    };
    // keep the kind (a full disk stays a full disk) and the text (the file)
    let io_err = |e: isph_io::OutputError| io::Error::new(e.source.kind(), e.to_string());
    isph_io::publish_dir(&final_dir, |dir: &Path| -> Result<(), PublishError> {
        isph_io::write_run_dir(dir, out).map_err(io_err)?;
        let snap_dir = dir.join("snapshots");
        std::fs::create_dir_all(&snap_dir).map_err(|e| {
            io::Error::new(
                e.kind(),
                format!("{}: cannot create folder: {e}", snap_dir.display()),
            )
        })?;
        for snap in snapshots {
            isph_io::run_dir::write_snapshot(&snap_dir, snap).map_err(io_err)?;
        }
        let json = serde_json::to_string_pretty(&record).map_err(io::Error::other)?;
        isph_io::write_atomic(&dir.join("case.json"), json.as_bytes()).map_err(io_err)?;
        Ok(())
    })
    .map_err(|e| {
        // Not kept for inspection: on a full disk the space matters more,
        // and the case is computed again by the next run.
        let _ = std::fs::remove_dir_all(isph_io::atomic::with_suffix(&final_dir, ".partial"));
        e.0
    })?;
    Ok(final_dir)
}

/// An error while a case folder is filled or published.
struct PublishError(io::Error);

impl From<io::Error> for PublishError {
    fn from(e: io::Error) -> Self {
        PublishError(e)
    }
}

impl From<isph_io::OutputError> for PublishError {
    fn from(e: isph_io::OutputError) -> Self {
        PublishError(io::Error::new(e.source.kind(), e.to_string()))
    }
}

/// Move the complete case folders of a study's own `cases/` folder (where
/// each study kept them before `reports/cases/` was shared) into `shared`,
/// so that nothing computed is lost; where `shared` has the case already,
/// the study's copy goes. Claims, `.partial` and `.old` folders stay (an
/// older binary may be writing them); the folder goes once empty. Returns
/// the number of folders moved.
pub fn adopt_own_cases(own: &Path, shared: &Path) -> io::Result<usize> {
    let Ok(rd) = std::fs::read_dir(own) else {
        return Ok(0);
    };
    let mut moved = 0;
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        if name.contains('.') || !is_complete(own, &name) {
            continue;
        }
        if is_complete(shared, &name) {
            std::fs::remove_dir_all(e.path())?;
        } else {
            std::fs::create_dir_all(shared)?;
            let _ = std::fs::remove_dir_all(case_dir(shared, &name));
            std::fs::rename(e.path(), case_dir(shared, &name))?;
            moved += 1;
        }
    }
    let _ = std::fs::remove_dir(own);
    Ok(moved)
}

/// Remove stale claims, and `.partial` / `.old` folders left by interrupted
/// runs (isph-io also removes a stale `.partial` when it re-creates one),
/// except those of cases another live run has claimed (it is writing them
/// now).
pub fn clean_stale(cases_root: &Path) {
    crate::claim::remove_stale(cases_root);
    let Ok(rd) = std::fs::read_dir(cases_root) else {
        return;
    };
    for e in rd.flatten() {
        let name = e.file_name().to_string_lossy().to_string();
        let id = name
            .strip_suffix(".partial")
            .or_else(|| name.strip_suffix(".old"));
        if let Some(id) = id {
            if crate::claim::holder(cases_root, id).is_none() {
                let _ = std::fs::remove_dir_all(e.path());
            }
        }
    }
}

fn bad(p: &Path, m: impl std::fmt::Display) -> io::Error {
    io::Error::new(io::ErrorKind::InvalidData, format!("{}: {m}", p.display()))
}

/// A case folder's case.json alone.
pub fn read_record(dir: &Path) -> io::Result<CaseRecord> {
    serde_json::from_str(&std::fs::read_to_string(dir.join("case.json"))?)
        .map_err(|e| bad(&dir.join("case.json"), e))
}

pub fn read_case(dir: &Path) -> io::Result<CaseData> {
    let record = read_record(dir)?;
    let in_err = |e: isph_io::InputError| io::Error::new(io::ErrorKind::InvalidData, e.to_string());
    // A NaN written as null (a faulted run) reads as 0.
    let summary = isph_io::read_summary_lenient(&dir.join("summary.json")).map_err(in_err)?;
    let (header, mut cols) =
        isph_io::read_timeseries(&dir.join("timeseries.csv")).map_err(in_err)?;
    let t = cols.remove(0);
    let snapshots = isph_io::run_dir::snapshot_files(&dir.join("snapshots"));
    Ok(CaseData {
        dir: dir.to_path_buf(),
        record,
        summary,
        probe_names: header[1..].to_vec(),
        t,
        values: cols,
        snapshots,
    })
}

pub use isph_io::run_dir::read_snapshot_points;
