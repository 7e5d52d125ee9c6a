//! One run's outputs in one folder: `timeseries.csv`, `steps.csv`,
//! `summary.json` and `snapshot_t<time>.{csv,vtu}` (+ `snapshots.pvd` to
//! open them as one time series in ParaView); and readers for the first
//! three (`read.rs`).

use crate::atomic::{with_suffix, write_atomic};
use crate::error::OutputError;
use isph_solver::{Observer, RunFault, RunOutput, Sample, Snapshot, StepRecord, Summary};
use serde::{Deserialize, Serialize};
use std::fmt::Write as _;
use std::fs;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};

pub const TIMESERIES: &str = "timeseries.csv";
pub const STEPS: &str = "steps.csv";
pub const SUMMARY: &str = "summary.json";
pub const SNAPSHOTS_PVD: &str = "snapshots.pvd";
const STEPS_HEADER: &str =
    "step,t_s,dt_s,ppe_iterations,ppe_residual,ppe_converged,ppe_unknowns,free_surface_particles,dt_bound";
/// The header of step logs written before `dt_bound` was recorded (read as
/// `dt_bound = dt_max`, which they do not say).
const STEPS_HEADER_BEFORE_DT_BOUND: &str =
    "step,t_s,dt_s,ppe_iterations,ppe_residual,ppe_converged,ppe_unknowns,free_surface_particles";

/// What `summary.json` holds: the solver's summary, the probe columns and
/// the fault that ended the run early, if one did.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SummaryFile {
    #[serde(flatten)]
    pub summary: Summary,
    pub probe_names: Vec<String>,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fault: Option<FaultRecord>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FaultRecord {
    pub step: usize,
    pub t_s: f64,
    pub particle: Option<u32>,
    pub cause: String,
}

impl From<&RunFault> for FaultRecord {
    fn from(f: &RunFault) -> Self {
        FaultRecord {
            step: f.step,
            t_s: f.t_s,
            particle: f.particle,
            cause: f.cause.clone(),
        }
    }
}

/// A number that reads back to the same f64 (Rust prints the shortest such
/// form); exponent form outside the range where plain digits stay short.
pub fn num(x: f64) -> String {
    let a = x.abs();
    if x == 0.0 || !x.is_finite() || (1e-5..1e15).contains(&a) {
        format!("{x}")
    } else {
        format!("{x:e}")
    }
}

pub fn timeseries_header(probe_names: &[String]) -> String {
    let mut s = String::from("t_s");
    for n in probe_names {
        s.push(',');
        s.push_str(n);
    }
    s.push('\n');
    s
}

fn timeseries_row(sample: &Sample) -> String {
    let mut s = num(sample.t_s);
    for v in &sample.values {
        s.push(',');
        s.push_str(&num(*v));
    }
    s.push('\n');
    s
}

pub fn timeseries_csv(probe_names: &[String], samples: &[Sample]) -> String {
    let mut s = timeseries_header(probe_names);
    for sample in samples {
        s.push_str(&timeseries_row(sample));
    }
    s
}

pub fn steps_csv(steps: &[StepRecord]) -> String {
    let mut s = format!("{STEPS_HEADER}\n");
    for r in steps {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            r.step,
            num(r.t_s),
            num(r.dt_s),
            r.ppe_iterations,
            num(r.ppe_residual),
            r.ppe_converged,
            r.ppe_unknowns,
            r.free_surface_particles,
            r.dt_bound.name()
        );
    }
    s
}

pub fn summary_file(output: &RunOutput) -> SummaryFile {
    SummaryFile {
        summary: output.summary.clone(),
        probe_names: output.probe_names.clone(),
        fault: output.fault.as_ref().map(FaultRecord::from),
    }
}

/// Pretty JSON. serde_json writes a NaN or infinite number as `null`.
pub fn summary_json(output: &RunOutput) -> String {
    let mut s = serde_json::to_string_pretty(&summary_file(output)).expect("plain data");
    s.push('\n');
    s
}

/// `snapshot_t0.0860`: the file stem of the snapshot at `t_s`.
pub fn snapshot_stem(t_s: f64) -> String {
    format!("snapshot_t{t_s:.4}")
}

pub fn snapshot_csv(snap: &Snapshot) -> String {
    let mut s = String::from("id,kind,x,y,vx,vy,pressure,density,free_surface\n");
    for i in 0..snap.id.len() {
        let _ = writeln!(
            s,
            "{},{},{},{},{},{},{},{},{}",
            snap.id[i],
            snap.kind[i].name(),
            num(snap.x[i]),
            num(snap.y[i]),
            num(snap.vx[i]),
            num(snap.vy[i]),
            num(snap.pressure[i]),
            num(snap.density[i]),
            u8::from(snap.free_surface[i])
        );
    }
    s
}

/// VTK XML UnstructuredGrid, ASCII: one VTK_VERTEX cell per particle.
pub fn snapshot_vtu(snap: &Snapshot) -> String {
    let n = snap.id.len();
    let mut s = String::with_capacity(200 * n + 2000);
    let array =
        |s: &mut String, ty: &str, name: &str, comps: usize, body: &mut dyn FnMut(&mut String)| {
            let _ = write!(s, "        <DataArray type=\"{ty}\" Name=\"{name}\"");
            if comps > 1 {
                let _ = write!(s, " NumberOfComponents=\"{comps}\"");
            }
            s.push_str(" format=\"ascii\">\n");
            body(s);
            s.push_str("        </DataArray>\n");
        };
    fn rows<T>(s: &mut String, values: impl Iterator<Item = T>, f: impl Fn(T) -> String) {
        // Several values a line keeps the file short and readable.
        for (k, v) in values.enumerate() {
            s.push_str(if k % 6 == 0 { "          " } else { " " });
            s.push_str(&f(v));
            if k % 6 == 5 {
                s.push('\n');
            }
        }
        if !s.ends_with('\n') {
            s.push('\n');
        }
    }
    s.push_str("<?xml version=\"1.0\"?>\n");
    s.push_str(
        "<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\" \
         header_type=\"UInt64\">\n",
    );
    s.push_str("  <UnstructuredGrid>\n");
    s.push_str("    <FieldData>\n");
    let _ = writeln!(
        s,
        "      <DataArray type=\"Float64\" Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">{}</DataArray>",
        num(snap.t_s)
    );
    s.push_str("    </FieldData>\n");
    let _ = writeln!(
        s,
        "    <Piece NumberOfPoints=\"{n}\" NumberOfCells=\"{n}\">"
    );
    s.push_str("      <PointData Scalars=\"pressure\" Vectors=\"velocity\">\n");
    array(&mut s, "Float64", "velocity", 3, &mut |s| {
        for i in 0..n {
            let _ = writeln!(s, "          {} {} 0", num(snap.vx[i]), num(snap.vy[i]));
        }
    });
    array(&mut s, "Float64", "pressure", 1, &mut |s| {
        rows(s, snap.pressure.iter(), |v| num(*v))
    });
    array(&mut s, "Float64", "density", 1, &mut |s| {
        rows(s, snap.density.iter(), |v| num(*v))
    });
    array(&mut s, "Int32", "kind", 1, &mut |s| {
        rows(s, snap.kind.iter(), |k| (*k as u8).to_string())
    });
    array(&mut s, "Int32", "free_surface", 1, &mut |s| {
        rows(s, snap.free_surface.iter(), |f| u8::from(*f).to_string())
    });
    array(&mut s, "UInt32", "id", 1, &mut |s| {
        rows(s, snap.id.iter(), |v| v.to_string())
    });
    s.push_str("      </PointData>\n");
    s.push_str("      <Points>\n");
    array(&mut s, "Float64", "Points", 3, &mut |s| {
        for i in 0..n {
            let _ = writeln!(s, "          {} {} 0", num(snap.x[i]), num(snap.y[i]));
        }
    });
    s.push_str("      </Points>\n");
    s.push_str("      <Cells>\n");
    array(&mut s, "Int64", "connectivity", 1, &mut |s| {
        rows(s, 0..n, |i| i.to_string())
    });
    array(&mut s, "Int64", "offsets", 1, &mut |s| {
        rows(s, 1..=n, |i| i.to_string())
    });
    // 1 = VTK_VERTEX
    array(&mut s, "UInt8", "types", 1, &mut |s| {
        rows(s, 0..n, |_| "1".to_string())
    });
    s.push_str("      </Cells>\n");
    s.push_str("    </Piece>\n");
    s.push_str("  </UnstructuredGrid>\n");
    s.push_str("</VTKFile>\n");
    s
}

/// ParaView collection of the snapshots: (time, vtu file name) pairs.
pub fn snapshots_pvd(entries: &[(f64, String)]) -> String {
    let mut s = String::from(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"Collection\" version=\"0.1\" byte_order=\"LittleEndian\">\n  <Collection>\n",
    );
    for (t, file) in entries {
        let _ = writeln!(
            s,
            "    <DataSet timestep=\"{}\" group=\"\" part=\"0\" file=\"{file}\"/>",
            num(*t)
        );
    }
    s.push_str("  </Collection>\n</VTKFile>\n");
    s
}

/// Write `snapshot_t<time>.csv` and `.vtu` into `dir`; returns both paths.
pub fn write_snapshot(dir: &Path, snap: &Snapshot) -> Result<[PathBuf; 2], OutputError> {
    let stem = snapshot_stem(snap.t_s);
    let csv = dir.join(format!("{stem}.csv"));
    let vtu = dir.join(format!("{stem}.vtu"));
    write_atomic(&csv, snapshot_csv(snap).as_bytes())?;
    write_atomic(&vtu, snapshot_vtu(snap).as_bytes())?;
    Ok([csv, vtu])
}

/// Write `timeseries.csv`, `steps.csv` and `summary.json` of a finished (or
/// faulted) run into `dir`, each atomically, and drop the streamed
/// `timeseries.csv.partial`. Snapshots come through [`SnapshotWriter`].
pub fn write_run_dir(dir: &Path, output: &RunOutput) -> Result<(), OutputError> {
    let ts = dir.join(TIMESERIES);
    write_atomic(
        &ts,
        timeseries_csv(&output.probe_names, &output.samples).as_bytes(),
    )?;
    remove_if_there(&with_suffix(&ts, ".partial"))?;
    write_atomic(&dir.join(STEPS), steps_csv(&output.steps).as_bytes())?;
    write_atomic(&dir.join(SUMMARY), summary_json(output).as_bytes())?;
    Ok(())
}

fn remove_if_there(path: &Path) -> Result<(), OutputError> {
    match fs::remove_file(path) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => {
            Err(OutputError::new(path, "cannot remove", e))
        }
        _ => Ok(()),
    }
}

/// Streams samples to `timeseries.csv.partial` as the solver makes them,
/// flushed each time, so a run that dies keeps what it had. `finish` then
/// writes `timeseries.csv` atomically. Write errors during the run are kept
/// (Observer hooks cannot fail) and returned by `finish`'s caller via
/// [`CsvSampleWriter::error`].
pub struct CsvSampleWriter {
    partial: PathBuf,
    final_path: PathBuf,
    probe_names: Vec<String>,
    out: Option<BufWriter<fs::File>>,
    error: Option<OutputError>,
    rows: usize,
}

impl CsvSampleWriter {
    /// Creates `dir/timeseries.csv.partial` and writes its header now, so an
    /// unwritable folder is found before the run starts.
    pub fn create(dir: &Path, probe_names: &[String]) -> Result<CsvSampleWriter, OutputError> {
        let final_path = dir.join(TIMESERIES);
        let partial = with_suffix(&final_path, ".partial");
        let file = fs::File::create(&partial)
            .map_err(|e| OutputError::new(&partial, "cannot create", e))?;
        let mut out = BufWriter::new(file);
        out.write_all(timeseries_header(probe_names).as_bytes())
            .and_then(|_| out.flush())
            .map_err(|e| OutputError::new(&partial, "cannot write", e))?;
        Ok(CsvSampleWriter {
            partial,
            final_path,
            probe_names: probe_names.to_vec(),
            out: Some(out),
            error: None,
            rows: 0,
        })
    }

    pub fn partial_path(&self) -> &Path {
        &self.partial
    }

    /// Samples written so far.
    pub fn rows(&self) -> usize {
        self.rows
    }

    /// The first write error of the run, if any (streaming stopped there).
    pub fn error(&self) -> Option<&OutputError> {
        self.error.as_ref()
    }

    /// Write `timeseries.csv` from the run's samples (the authoritative
    /// list) and remove the `.partial`.
    pub fn finish(mut self, samples: &[Sample]) -> Result<PathBuf, OutputError> {
        self.out = None;
        write_atomic(
            &self.final_path,
            timeseries_csv(&self.probe_names, samples).as_bytes(),
        )?;
        remove_if_there(&self.partial)?;
        Ok(self.final_path.clone())
    }
}

impl Observer for CsvSampleWriter {
    fn on_sample(&mut self, sample: &Sample) {
        let Some(out) = self.out.as_mut() else {
            return;
        };
        let row = timeseries_row(sample);
        if let Err(e) = out.write_all(row.as_bytes()).and_then(|_| out.flush()) {
            self.error = Some(OutputError::new(&self.partial, "cannot write", e));
            self.out = None;
            return;
        }
        self.rows += 1;
    }
}

/// Writes each snapshot's CSV and VTU as the solver hands it over (they are
/// large; none is kept in memory), and `snapshots.pvd` at the end.
pub struct SnapshotWriter {
    dir: PathBuf,
    written: Vec<(f64, PathBuf)>,
    error: Option<OutputError>,
}

impl SnapshotWriter {
    pub fn new(dir: &Path) -> SnapshotWriter {
        SnapshotWriter {
            dir: dir.to_path_buf(),
            written: Vec::new(),
            error: None,
        }
    }

    /// Write `snapshots.pvd` (when there were snapshots); returns every file
    /// written, or the first error of the run.
    pub fn finish(self) -> Result<Vec<PathBuf>, OutputError> {
        if let Some(e) = self.error {
            return Err(e);
        }
        let mut files: Vec<PathBuf> = Vec::new();
        if !self.written.is_empty() {
            let entries: Vec<(f64, String)> = self
                .written
                .iter()
                .map(|(t, p)| {
                    let name = p.file_name().unwrap_or_default().to_string_lossy();
                    (*t, name.into_owned())
                })
                .collect();
            let pvd = self.dir.join(SNAPSHOTS_PVD);
            write_atomic(&pvd, snapshots_pvd(&entries).as_bytes())?;
            for (_, vtu) in &self.written {
                files.push(vtu.with_extension("csv"));
                files.push(vtu.clone());
            }
            files.push(pvd);
        }
        Ok(files)
    }
}

impl Observer for SnapshotWriter {
    fn on_snapshot(&mut self, snap: &Snapshot) {
        if self.error.is_some() {
            return;
        }
        match write_snapshot(&self.dir, snap) {
            Ok([_, vtu]) => self.written.push((snap.t_s, vtu)),
            Err(e) => self.error = Some(e),
        }
    }
}

/// Hands every event to each observer in turn (a progress bar and the
/// writers, say).
pub struct Fanout<'a>(pub Vec<&'a mut dyn Observer>);

impl Observer for Fanout<'_> {
    fn on_step(&mut self, record: &StepRecord, end_time_s: f64) {
        for o in self.0.iter_mut() {
            o.on_step(record, end_time_s);
        }
    }
    fn on_sample(&mut self, sample: &Sample) {
        for o in self.0.iter_mut() {
            o.on_sample(sample);
        }
    }
    fn on_snapshot(&mut self, snapshot: &Snapshot) {
        for o in self.0.iter_mut() {
            o.on_snapshot(snapshot);
        }
    }
}

mod read;
pub use read::*;

#[cfg(test)]
mod tests {
    use super::*;
    use isph_solver::{DtBound, KernelKind, ParticleCounts, ParticleKind, PhaseTimes, Stat};

    fn temp(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("isph-io-run-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn output(fault: bool) -> RunOutput {
        let probe_names = vec!["front_x_m".to_string(), "gauge_x0.300_height_m".to_string()];
        let samples = (0..5)
            .map(|k| Sample {
                t_s: k as f64 * 0.005,
                values: vec![
                    0.146 + 0.1 * k as f64 / 3.0,
                    if k == 3 { f64::NAN } else { 1e-9 * k as f64 },
                ],
            })
            .collect();
        let steps = (1..4)
            .map(|k| StepRecord {
                step: k,
                t_s: k as f64 * 1e-4,
                dt_s: 1e-4 / 3.0,
                ppe_iterations: 40 + k,
                ppe_residual: 7.3e-7,
                ppe_converged: k != 2,
                ppe_unknowns: 1234,
                free_surface_particles: 99,
                dt_bound: DtBound::ALL[k],
            })
            .collect();
        let summary = Summary {
            scene: "s".into(),
            kernel: KernelKind::Cubic,
            spacing_m: 0.008,
            h_m: 0.0096,
            end_time_s: 1.0,
            t_reached_s: 0.0003,
            particles: ParticleCounts {
                fluid: 10,
                wall: 4,
                dummy: 8,
                gate: 0,
                total: 22,
            },
            steps: 3,
            dt_s: Stat {
                min: 1e-4,
                mean: 1e-4,
                max: 1e-4,
            },
            steps_by_dt_bound: Default::default(),
            ppe_iterations: Stat {
                min: 41.0,
                mean: 42.0,
                max: 43.0,
            },
            ppe_worst_residual: 7.3e-7,
            ppe_unconverged_steps: 1,
            particles_left_tank: 0,
            mass_left_tank_kg_per_m: 0.0,
            gate_dropped_at_s: None,
            wall_reflections: 3,
            max_wall_penetration_m: 1e-4,
            wall_time: PhaseTimes::default(),
            scheme: Default::default(),
            kernel_correction_fallbacks: 2,
            shift_largest_m: 1.5e-5,
            shift_capped: 1,
            ppe_amg_setups: 4,
            ppe_amg_reuses: 5,
            threads: 2,
            solver_version: isph_solver::SOLVER_VERSION.into(),
        };
        RunOutput {
            probe_names,
            samples,
            steps,
            summary,
            fault: fault.then(|| RunFault {
                step: 3,
                t_s: 0.0003,
                particle: Some(17),
                cause: "particle left the tank".into(),
            }),
        }
    }

    fn snapshot(n: usize) -> Snapshot {
        let kinds = [
            ParticleKind::Fluid,
            ParticleKind::Wall,
            ParticleKind::Dummy,
            ParticleKind::Gate,
        ];
        Snapshot {
            t_s: 0.086,
            id: (0..n as u32).collect(),
            kind: (0..n).map(|i| kinds[i % 4]).collect(),
            x: (0..n).map(|i| i as f64 * 0.008).collect(),
            y: (0..n).map(|i| 0.1 + i as f64 * 1e-3).collect(),
            vx: (0..n).map(|i| -(i as f64)).collect(),
            vy: (0..n).map(|i| i as f64 / 7.0).collect(),
            pressure: (0..n).map(|i| 9810.0 * i as f64).collect(),
            density: vec![1000.0; n],
            free_surface: (0..n).map(|i| i % 3 == 0).collect(),
        }
    }

    #[test]
    fn numbers_round_trip() {
        for x in [
            0.1,
            1.0 / 3.0,
            1e-9,
            -2.5e-300,
            6.02e23,
            0.0,
            123456.789,
            f64::MIN_POSITIVE,
        ] {
            assert_eq!(num(x).parse::<f64>().unwrap(), x, "{}", num(x));
        }
        assert!(num(f64::NAN).parse::<f64>().unwrap().is_nan());
        assert_eq!(num(1e-9), "1e-9");
        assert_eq!(num(0.25), "0.25");
    }

    #[test]
    fn run_dir_round_trips() {
        let dir = temp("roundtrip");
        let out = output(false);
        write_run_dir(&dir, &out).unwrap();

        let (names, cols) = read_timeseries(&dir.join(TIMESERIES)).unwrap();
        assert_eq!(names, ["t_s", "front_x_m", "gauge_x0.300_height_m"]);
        assert_eq!(cols.len(), 3);
        for (k, s) in out.samples.iter().enumerate() {
            assert_eq!(cols[0][k], s.t_s);
            assert_eq!(cols[1][k], s.values[0]);
            let v = cols[2][k];
            assert!(v == s.values[1] || (v.is_nan() && s.values[1].is_nan()));
        }
        assert_eq!(read_steps(&dir.join(STEPS)).unwrap(), out.steps);

        let back = read_summary(&dir.join(SUMMARY)).unwrap();
        assert_eq!(back.summary, out.summary);
        assert_eq!(back.probe_names, out.probe_names);
        assert_eq!(back.fault, None);
        let v = read_summary_value(&dir.join(SUMMARY)).unwrap();
        assert!(v.get("fault").is_none());
        assert_eq!(v["kernel"], "cubic");
    }

    #[test]
    fn a_run_folder_reads_back_as_its_run_output_and_snapshots_bit_for_bit() {
        let dir = temp("whole");
        let mut out = output(true);
        out.summary.shift_largest_m = f64::NAN; // written as null, read as 0
        write_run_dir(&dir, &out).unwrap();
        let back = read_run_output(&dir).unwrap();
        assert_eq!(back.probe_names, out.probe_names);
        assert_eq!(back.steps, out.steps);
        assert_eq!(back.fault, out.fault);
        assert_eq!(back.summary.shift_largest_m, 0.0);
        out.summary.shift_largest_m = 0.0;
        assert_eq!(back.summary, out.summary);
        assert_eq!(back.samples.len(), out.samples.len());
        for (a, b) in back.samples.iter().zip(&out.samples) {
            assert_eq!(a.t_s, b.t_s);
            assert_eq!(a.values[0], b.values[0]);
            assert!(a.values[1] == b.values[1] || (a.values[1].is_nan() && b.values[1].is_nan()));
        }
        // Snapshots in time order (t = 10 s sorts before t = 2 s by name),
        // each with its exact time and every value bit for bit.
        let snaps = dir.join("snapshots");
        fs::create_dir_all(&snaps).unwrap();
        let mut written = Vec::new();
        for t in [10.0, 0.1 + 0.2, 2.0] {
            let mut s = snapshot(9);
            s.t_s = t;
            s.vy[4] = 1.0 / 3.0 * t;
            s.pressure[5] = -1e-7 / t;
            write_snapshot(&snaps, &s).unwrap();
            written.push(s);
        }
        written.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let names: Vec<String> = snapshot_files(&snaps)
            .iter()
            .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
            .collect();
        assert_eq!(
            names,
            [
                "snapshot_t0.3000.csv",
                "snapshot_t2.0000.csv",
                "snapshot_t10.0000.csv"
            ]
        );
        // (Snapshot has no PartialEq: compared by its Debug text, which
        // prints every f64 in full.)
        let text = |v: &[Snapshot]| format!("{v:?}");
        assert_eq!(text(&read_snapshots(&snaps).unwrap()), text(&written));
        assert_eq!(written[0].t_s, 0.30000000000000004);
        // Without its VTK file the time comes from the name.
        fs::remove_file(snaps.join("snapshot_t2.0000.vtu")).unwrap();
        assert_eq!(
            read_snapshot(&snaps.join("snapshot_t2.0000.csv"))
                .unwrap()
                .t_s,
            2.0
        );
        // A bad cell is named by file, line and column.
        let bad = snaps.join("snapshot_t2.0000.csv");
        let text = fs::read_to_string(&bad)
            .unwrap()
            .replacen(",dummy,", ",steam,", 1);
        fs::write(&bad, text).unwrap();
        let e = read_snapshot(&bad).unwrap_err().to_string();
        assert!(
            e.contains("snapshot_t2.0000.csv") && e.contains("kind"),
            "{e}"
        );
        assert!(
            e.contains("'steam'; allowed: fluid, wall, dummy, gate"),
            "{e}"
        );
        assert!(read_snapshots(&dir.join("none")).unwrap().is_empty());
    }

    #[test]
    fn a_step_log_from_before_dt_bound_reads_and_a_bad_bound_is_named() {
        let dir = temp("steps_old");
        let old = dir.join(STEPS);
        fs::write(
            &old,
            format!("{STEPS_HEADER_BEFORE_DT_BOUND}\n1,0.001,0.001,12,5e-7,true,100,9\n"),
        )
        .unwrap();
        let back = read_steps(&old).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!(
            (back[0].ppe_iterations, back[0].dt_bound),
            (12, DtBound::DtMax)
        );
        fs::write(
            &old,
            format!("{STEPS_HEADER}\n1,0.001,0.001,12,5e-7,true,100,9,courant\n"),
        )
        .unwrap();
        let e = read_steps(&old).unwrap_err().to_string();
        assert!(
            e.contains("dt_bound") && e.contains("courant") && e.contains("cfl, viscous"),
            "{e}"
        );
    }

    #[test]
    fn fault_is_in_the_summary() {
        let dir = temp("fault");
        write_run_dir(&dir, &output(true)).unwrap();
        let back = read_summary(&dir.join(SUMMARY)).unwrap();
        let f = back.fault.unwrap();
        assert_eq!(
            (f.step, f.particle, f.cause.as_str()),
            (3, Some(17), "particle left the tank")
        );
        let v = read_summary_value(&dir.join(SUMMARY)).unwrap();
        assert_eq!(v["fault"]["t_s"], 0.0003);
    }

    #[test]
    fn streamed_samples_survive_a_run_that_dies() {
        let dir = temp("stream");
        let out = output(false);
        let mut w = CsvSampleWriter::create(&dir, &out.probe_names).unwrap();
        for s in &out.samples[..3] {
            w.on_sample(s);
        }
        assert_eq!(w.rows(), 3);
        // Read while the writer is still open, as after a crash.
        let (names, cols) = read_timeseries(w.partial_path()).unwrap();
        assert_eq!(names[0], "t_s");
        assert_eq!(cols[0], [0.0, 0.005, 0.01]);
        assert!(!dir.join(TIMESERIES).exists());

        let partial = w.partial_path().to_path_buf();
        let path = w.finish(&out.samples).unwrap();
        assert!(!partial.exists());
        assert_eq!(read_timeseries(&path).unwrap().1[0].len(), 5);
    }

    #[test]
    fn writer_on_a_missing_folder_fails_before_the_run() {
        let dir = temp("nofolder").join("not/there");
        let e = CsvSampleWriter::create(&dir, &[]).err().unwrap();
        assert!(e.to_string().contains("timeseries.csv.partial"), "{e}");
    }

    #[test]
    fn readers_name_file_line_and_column() {
        let dir = temp("badcsv");
        let p = dir.join(TIMESERIES);
        fs::write(&p, "t_s,front_x_m\n0,0.1\n0.005,abc\n").unwrap();
        let e = read_timeseries(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}:3: field `front_x_m`", p.display())),
            "{e}"
        );
        assert!(e.contains("'abc'"), "{e}");
        fs::write(&p, "t_s,front_x_m\n0,0.1,7\n").unwrap();
        let e = read_timeseries(&p).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}:2:", p.display())) && e.contains("has 3 values"),
            "{e}"
        );
        fs::write(&p, "time,front_x_m\n").unwrap();
        assert!(read_timeseries(&p)
            .unwrap_err()
            .to_string()
            .contains("expected t_s"));

        let s = dir.join(SUMMARY);
        fs::write(&s, "{\n \"scene\": 3\n}\n").unwrap();
        let e = read_summary(&s).unwrap_err().to_string();
        assert!(
            e.starts_with(&format!("{}:2: field `scene`", s.display())),
            "{e}"
        );
        write_run_dir(&dir, &output(false)).unwrap();
        let good = fs::read_to_string(&s).unwrap();
        fs::write(&s, good.replace("\"fluid\": 10", "\"fluid\": -1")).unwrap();
        let e = read_summary(&s).unwrap_err().to_string();
        assert!(
            e.contains("field `particles.fluid`") && e.contains("-1"),
            "{e}"
        );
        fs::write(
            &s,
            good.replace(
                "\"ppe_worst_residual\": 7.3e-7",
                "\"ppe_worst_residual\": null",
            ),
        )
        .unwrap();
        let e = read_summary(&s).unwrap_err().to_string();
        assert!(
            e.contains("field `ppe_worst_residual`") && e.contains("NaN"),
            "{e}"
        );
        assert!(read_summary_value(&s).is_ok());
        fs::write(&s, "{\n \"scene\": \n").unwrap();
        assert!(read_summary_value(&s)
            .unwrap_err()
            .to_string()
            .contains("malformed JSON"));
    }

    #[test]
    fn snapshot_csv_has_one_row_per_particle() {
        let snap = snapshot(7);
        let text = snapshot_csv(&snap);
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[0], "id,kind,x,y,vx,vy,pressure,density,free_surface");
        assert_eq!(lines.len(), 8);
        assert_eq!(
            lines[2],
            "1,wall,0.008,0.101,-1,0.14285714285714285,9810,1000,0"
        );
    }

    /// The text of every `<DataArray ... Name="name" ...>` element.
    fn data_array<'a>(xml: &'a str, name: &str) -> (&'a str, &'a str) {
        let open = xml
            .find(&format!("Name=\"{name}\""))
            .unwrap_or_else(|| panic!("no {name}"));
        let tag_start = xml[..open].rfind('<').unwrap();
        let tag_end = open + xml[open..].find('>').unwrap();
        let close = tag_end + xml[tag_end..].find("</DataArray>").unwrap();
        (&xml[tag_start..=tag_end], &xml[tag_end + 1..close])
    }

    fn attr<'a>(tag: &'a str, name: &str) -> Option<&'a str> {
        let i = tag.find(&format!(" {name}=\""))? + name.len() + 3;
        Some(&tag[i..i + tag[i..].find('"')?])
    }

    #[test]
    fn vtu_is_well_formed_and_counts_match() {
        for n in [0, 1, 13] {
            let snap = snapshot(n);
            let xml = snapshot_vtu(&snap);
            assert!(xml.starts_with("<?xml version=\"1.0\"?>\n<VTKFile type=\"UnstructuredGrid\" version=\"0.1\" byte_order=\"LittleEndian\""));
            // Every opened element is closed, in order.
            let mut stack: Vec<String> = Vec::new();
            for piece in xml.split('<').skip(2) {
                let tag = &piece[..piece.find('>').unwrap()];
                if let Some(name) = tag.strip_prefix('/') {
                    assert_eq!(stack.pop().as_deref(), Some(name), "n = {n}");
                } else if !tag.ends_with('/') {
                    stack.push(tag.split_whitespace().next().unwrap().to_string());
                }
            }
            assert!(stack.is_empty(), "unclosed {stack:?}");

            let piece = &xml[xml.find("<Piece").unwrap()..];
            let piece = &piece[..piece.find('>').unwrap()];
            assert_eq!(attr(piece, "NumberOfPoints"), Some(n.to_string().as_str()));
            assert_eq!(attr(piece, "NumberOfCells"), Some(n.to_string().as_str()));
            for (name, comps, ty) in [
                ("velocity", 3, "Float64"),
                ("pressure", 1, "Float64"),
                ("density", 1, "Float64"),
                ("kind", 1, "Int32"),
                ("free_surface", 1, "Int32"),
                ("id", 1, "UInt32"),
                ("Points", 3, "Float64"),
                ("connectivity", 1, "Int64"),
                ("offsets", 1, "Int64"),
                ("types", 1, "UInt8"),
            ] {
                let (tag, body) = data_array(&xml, name);
                assert_eq!(attr(tag, "type"), Some(ty), "{name}");
                assert_eq!(attr(tag, "format"), Some("ascii"), "{name}");
                let got = attr(tag, "NumberOfComponents").map_or(1, |c| c.parse().unwrap());
                assert_eq!(got, comps, "{name}");
                let values: Vec<f64> = body
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect();
                assert_eq!(values.len(), n * comps, "{name} at n = {n}");
                if name == "offsets" {
                    assert!(values.iter().enumerate().all(|(i, v)| *v == (i + 1) as f64));
                }
                if name == "types" {
                    assert!(values.iter().all(|v| *v == 1.0));
                }
                if name == "Points" && n > 2 {
                    assert_eq!(&values[6..9], &[snap.x[2], snap.y[2], 0.0]);
                }
            }
        }
    }

    #[test]
    fn snapshot_writer_writes_files_and_collection() {
        let dir = temp("snaps");
        let mut w = SnapshotWriter::new(&dir);
        let mut a = snapshot(3);
        w.on_snapshot(&a);
        a.t_s = 0.172;
        w.on_snapshot(&a);
        let files = w.finish().unwrap();
        assert_eq!(files.len(), 5);
        for f in &files {
            assert!(f.exists(), "{}", f.display());
        }
        assert!(dir.join("snapshot_t0.0860.vtu").exists());
        assert!(dir.join("snapshot_t0.1720.csv").exists());
        let pvd = fs::read_to_string(dir.join(SNAPSHOTS_PVD)).unwrap();
        assert!(
            pvd.contains("timestep=\"0.172\" group=\"\" part=\"0\" file=\"snapshot_t0.1720.vtu\"")
        );
        assert!(fs::read_dir(&dir).unwrap().all(|e| !e
            .unwrap()
            .file_name()
            .to_string_lossy()
            .ends_with(".tmp")));
    }

    #[test]
    fn fanout_reaches_every_observer() {
        let dir = temp("fanout");
        let out = output(false);
        let mut csv = CsvSampleWriter::create(&dir, &out.probe_names).unwrap();
        let mut snaps = SnapshotWriter::new(&dir);
        {
            let mut fan = Fanout(vec![&mut csv, &mut snaps]);
            fan.on_sample(&out.samples[0]);
            fan.on_snapshot(&snapshot(2));
            fan.on_step(&out.steps[0], 1.0);
        }
        assert_eq!(csv.rows(), 1);
        assert_eq!(snaps.finish().unwrap().len(), 3);
    }
}
