//! Readers of a run folder's files: the time series, the step log, the
//! summary and the snapshots' points.

use super::*;
use crate::error::InputError;
use isph_solver::{
    DtBound, ParticleKind, RunFault, RunOutput, Sample, Snapshot, StepRecord, Summary,
};
use std::fs;
use std::path::Path;

pub(super) fn read_text(path: &Path, what: &str) -> Result<String, InputError> {
    fs::read_to_string(path)
        .map_err(|e| InputError::whole_file(path, format!("cannot read {what}: {e}")))
}

/// Header cells, and (line, cells) of every row.
type CsvRows<'a> = (Vec<&'a str>, Vec<(usize, Vec<&'a str>)>);

/// Rows of a CSV file of numbers after its header, checked against it.
pub(super) fn csv_rows<'a>(path: &Path, text: &'a str) -> Result<CsvRows<'a>, InputError> {
    let mut lines = text
        .lines()
        .enumerate()
        .filter(|(_, l)| !l.trim().is_empty());
    let (_, header) = lines.next().ok_or_else(|| {
        InputError::new(path, Some(1), None, "empty file; expected a header line")
    })?;
    let names: Vec<&str> = header.split(',').map(str::trim).collect();
    let mut rows = Vec::new();
    for (k, line) in lines {
        let cells: Vec<&str> = line.split(',').map(str::trim).collect();
        if cells.len() != names.len() {
            return Err(InputError::new(
                path,
                Some(k + 1),
                None,
                format!(
                    "has {} values; allowed: {} (one per header column)",
                    cells.len(),
                    names.len()
                ),
            ));
        }
        rows.push((k + 1, cells));
    }
    Ok((names, rows))
}

pub(super) fn cell<T: std::str::FromStr>(
    path: &Path,
    line: usize,
    column: &str,
    text: &str,
    allowed: &str,
) -> Result<T, InputError> {
    text.parse().map_err(|_| {
        InputError::new(
            path,
            Some(line),
            Some(column.to_string()),
            format!("is '{text}'; allowed: {allowed}"),
        )
    })
}

/// `timeseries.csv` -> (column names with `t_s` first, one Vec per column).
pub fn read_timeseries(path: &Path) -> Result<(Vec<String>, Vec<Vec<f64>>), InputError> {
    let text = read_text(path, "time series")?;
    let (names, rows) = csv_rows(path, &text)?;
    if names.first() != Some(&"t_s") {
        return Err(InputError::new(
            path,
            Some(1),
            None,
            format!(
                "header starts with '{}'; expected t_s,<probe names>",
                names[0]
            ),
        ));
    }
    let mut columns = vec![Vec::with_capacity(rows.len()); names.len()];
    for (line, cells) in rows {
        for (c, text) in cells.iter().enumerate() {
            columns[c].push(cell(path, line, names[c], text, "a number")?);
        }
    }
    Ok((names.into_iter().map(String::from).collect(), columns))
}

/// Particles of a snapshot: (x, y, pressure, is_fluid).
pub type SnapshotPoints = Vec<(f64, f64, f64, bool)>;

pub(super) fn bad_data(p: &Path, m: impl std::fmt::Display) -> std::io::Error {
    std::io::Error::new(
        std::io::ErrorKind::InvalidData,
        format!("{}: {m}", p.display()),
    )
}

/// A snapshot CSV (`snapshot_t<time>.csv`) -> (its time from the file
/// name, its particles), for plotting; rows that do not parse are NaN.
pub fn read_snapshot_points(path: &Path) -> std::io::Result<(f64, SnapshotPoints)> {
    let text = std::fs::read_to_string(path)?;
    let mut lines = text.lines();
    let header: Vec<&str> = lines
        .next()
        .ok_or_else(|| bad_data(path, "empty"))?
        .split(',')
        .collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| bad_data(path, format!("no column {n}")))
    };
    let (ck, cx, cy, cp) = (col("kind")?, col("x")?, col("y")?, col("pressure")?);
    let mut pts = Vec::new();
    for line in lines {
        let c: Vec<&str> = line.split(',').collect();
        if c.len() != header.len() {
            continue;
        }
        let num = |k: usize| c[k].parse::<f64>().unwrap_or(f64::NAN);
        pts.push((num(cx), num(cy), num(cp), c[ck] == "fluid"));
    }
    Ok((time_in_name(path), pts))
}

/// `steps.csv` -> the step records.
pub fn read_steps(path: &Path) -> Result<Vec<StepRecord>, InputError> {
    let text = read_text(path, "step log")?;
    let (names, rows) = csv_rows(path, &text)?;
    let header = names.join(",");
    if header != STEPS_HEADER && header != STEPS_HEADER_BEFORE_DT_BOUND {
        return Err(InputError::new(
            path,
            Some(1),
            None,
            format!(
                "header is '{header}'; expected {STEPS_HEADER} (or, from before dt_bound, \
                 {STEPS_HEADER_BEFORE_DT_BOUND})"
            ),
        ));
    }
    let bounds = DtBound::ALL.map(DtBound::name).join(", ");
    let whole = "a whole number >= 0";
    rows.into_iter()
        .map(|(line, c)| {
            Ok(StepRecord {
                step: cell(path, line, "step", c[0], whole)?,
                t_s: cell(path, line, "t_s", c[1], "a number")?,
                dt_s: cell(path, line, "dt_s", c[2], "a number")?,
                ppe_iterations: cell(path, line, "ppe_iterations", c[3], whole)?,
                ppe_residual: cell(path, line, "ppe_residual", c[4], "a number")?,
                ppe_converged: cell(path, line, "ppe_converged", c[5], "true or false")?,
                ppe_unknowns: cell(path, line, "ppe_unknowns", c[6], whole)?,
                free_surface_particles: cell(path, line, "free_surface_particles", c[7], whole)?,
                dt_bound: match c.get(8) {
                    None => DtBound::DtMax,
                    Some(v) => DtBound::parse(v.trim()).ok_or_else(|| {
                        InputError::new(
                            path,
                            Some(line),
                            Some("dt_bound".to_string()),
                            format!("is '{v}'; allowed: {bounds}"),
                        )
                    })?,
                },
            })
        })
        .collect()
}

/// `summary.json` as plain JSON (never fails on a `null` number).
pub fn read_summary_value(path: &Path) -> Result<serde_json::Value, InputError> {
    let text = read_text(path, "summary")?;
    parse_json(path, &text)
}

pub(super) fn parse_json(path: &Path, text: &str) -> Result<serde_json::Value, InputError> {
    serde_json::from_str(text).map_err(|e| {
        let message = strip_location(&e.to_string());
        InputError::new(
            path,
            Some(e.line()),
            None,
            format!("malformed JSON: {message}"),
        )
    })
}

/// serde_json appends " at line L column C"; the error shows the line itself.
pub(super) fn strip_location(message: &str) -> String {
    match message.rfind(" at line ") {
        Some(i) => message[..i].to_string(),
        None => message.to_string(),
    }
}

/// `summary.json` as written by [`write_run_dir`]. A number written as
/// `null` (it was NaN or infinite) is an error naming its field; use
/// [`read_summary_value`] to read such a file anyway.
pub fn read_summary(path: &Path) -> Result<SummaryFile, InputError> {
    let text = read_text(path, "summary")?;
    let value = parse_json(path, &text)?;
    // Field by field rather than through `flatten`, which hides the path.
    fn part<T: serde::de::DeserializeOwned>(
        path: &Path,
        text: &str,
        value: &serde_json::Value,
        prefix: &str,
    ) -> Result<T, InputError> {
        serde_path_to_error::deserialize(value).map_err(|e| {
            let mut field = e.path().to_string();
            if field == "." {
                field = String::new();
            }
            let mut message = strip_location(&e.into_inner().to_string());
            if let Some(rest) = message.strip_prefix("missing field ") {
                let name = rest.trim_matches('`');
                field = if field.is_empty() {
                    name.to_string()
                } else {
                    format!("{field}.{name}")
                };
                message = "required field is missing".into();
            }
            if message.contains("null") {
                message.push_str(" (null stands for a NaN or infinite value)");
            }
            let field = match (prefix.is_empty(), field.is_empty()) {
                (true, _) => field,
                (false, true) => prefix.to_string(),
                (false, false) => format!("{prefix}.{field}"),
            };
            let line = json_line(text, &field);
            InputError::new(path, line, (!field.is_empty()).then_some(field), message)
        })
    }
    let summary: Summary = part(path, &text, &value, "")?;
    let null = serde_json::Value::Null;
    let probe_names = part(
        path,
        &text,
        value.get("probe_names").unwrap_or(&null),
        "probe_names",
    )?;
    let fault = part(path, &text, value.get("fault").unwrap_or(&null), "fault")?;
    Ok(SummaryFile {
        summary,
        probe_names,
        fault,
    })
}

/// First line naming the last key of `field` (`"key":`), for messages.
pub(super) fn json_line(text: &str, field: &str) -> Option<usize> {
    let last = crate::locate::parse_path(field)?
        .into_iter()
        .rev()
        .find_map(|s| match s {
            crate::locate::Seg::Key(k) => Some(k),
            crate::locate::Seg::Index(_) => None,
        })?;
    let needle = format!("\"{last}\":");
    text.lines()
        .position(|l| l.contains(&needle))
        .map(|i| i + 1)
}

/// `summary.json` read even where a number is `null` (NaN or infinite,
/// as a faulted run may leave one): such a number reads as 0.
pub fn read_summary_lenient(path: &Path) -> Result<Summary, InputError> {
    match read_summary(path) {
        Ok(s) => Ok(s.summary),
        Err(e) => {
            let mut v = read_summary_value(path)?;
            if let Some(o) = v.as_object_mut() {
                o.remove("fault");
            }
            null_to_zero(&mut v);
            serde_json::from_value(v).map_err(|_| e)
        }
    }
}

fn null_to_zero(v: &mut serde_json::Value) {
    match v {
        serde_json::Value::Null => *v = serde_json::Value::from(0.0),
        serde_json::Value::Array(a) => a.iter_mut().for_each(null_to_zero),
        serde_json::Value::Object(o) => o
            .iter_mut()
            .filter(|(k, _)| k.as_str() != "gate_dropped_at_s")
            .for_each(|(_, x)| null_to_zero(x)),
        _ => {}
    }
}

/// A run folder (what [`write_run_dir`] wrote) read back as the
/// `RunOutput` that wrote it: every number round-trips bit for bit, but
/// for a summary number written as `null` (read as 0).
pub fn read_run_output(dir: &Path) -> Result<RunOutput, InputError> {
    let (names, mut columns) = read_timeseries(&dir.join(TIMESERIES))?;
    let t = columns.remove(0);
    let samples = (0..t.len())
        .map(|k| Sample {
            t_s: t[k],
            values: columns.iter().map(|c| c[k]).collect(),
        })
        .collect();
    let path = dir.join(SUMMARY);
    let fault = match read_summary_value(&path)?.get("fault") {
        None | Some(serde_json::Value::Null) => None,
        Some(f) => Some(
            serde_json::from_value::<FaultRecord>(f.clone())
                .map_err(|e| InputError::new(&path, None, Some("fault".into()), e.to_string()))?,
        ),
    };
    Ok(RunOutput {
        probe_names: names[1..].to_vec(),
        samples,
        steps: read_steps(&dir.join(STEPS))?,
        summary: read_summary_lenient(&path)?,
        fault: fault.map(|f| RunFault {
            step: f.step,
            t_s: f.t_s,
            particle: f.particle,
            cause: f.cause,
        }),
    })
}

/// A snapshot CSV (`snapshot_t<time>.csv`) read back whole, bit for bit,
/// with its time from the VTK file beside it (`TimeValue`, written in
/// full), else from the file name (4 decimals).
pub fn read_snapshot(csv: &Path) -> Result<Snapshot, InputError> {
    let text = read_text(csv, "snapshot")?;
    let (names, rows) = csv_rows(csv, &text)?;
    let want = "id,kind,x,y,vx,vy,pressure,density,free_surface";
    if names.join(",") != want {
        return Err(InputError::new(
            csv,
            Some(1),
            None,
            format!("header is '{}'; expected {want}", names.join(",")),
        ));
    }
    let mut s = Snapshot {
        t_s: snapshot_time(csv),
        ..Snapshot::default()
    };
    let kinds = [
        ParticleKind::Fluid,
        ParticleKind::Wall,
        ParticleKind::Dummy,
        ParticleKind::Gate,
    ];
    for (line, c) in rows {
        let num = |k: usize| cell::<f64>(csv, line, names[k], c[k], "a number");
        s.id.push(cell(csv, line, "id", c[0], "a whole number >= 0")?);
        s.kind
            .push(*kinds.iter().find(|k| k.name() == c[1]).ok_or_else(|| {
                InputError::new(
                    csv,
                    Some(line),
                    Some("kind".into()),
                    format!("is '{}'; allowed: fluid, wall, dummy, gate", c[1]),
                )
            })?);
        s.x.push(num(2)?);
        s.y.push(num(3)?);
        s.vx.push(num(4)?);
        s.vy.push(num(5)?);
        s.pressure.push(num(6)?);
        s.density.push(num(7)?);
        s.free_surface
            .push(cell::<u8>(csv, line, "free_surface", c[8], "0 or 1")? == 1);
    }
    Ok(s)
}

/// A snapshot's time: `TimeValue` of its VTK file, else its file name's.
fn snapshot_time(csv: &Path) -> f64 {
    let tag = "Name=\"TimeValue\" NumberOfTuples=\"1\" format=\"ascii\">";
    let from_vtu = fs::read_to_string(csv.with_extension("vtu"))
        .ok()
        .and_then(|v| {
            let rest = &v[v.find(tag)? + tag.len()..];
            rest[..rest.find('<')?].trim().parse::<f64>().ok()
        });
    from_vtu.unwrap_or_else(|| time_in_name(csv))
}

/// The time in a snapshot file's name (`snapshot_t0.0860.csv`: 0.086, to
/// the name's 4 decimals), NaN if it has none.
fn time_in_name(path: &Path) -> f64 {
    path.file_stem()
        .and_then(|s| s.to_str())
        .and_then(|s| s.rsplit("_t").next())
        .and_then(|s| s.parse::<f64>().ok())
        .unwrap_or(f64::NAN)
}

/// The snapshot CSV files of `dir` (a run folder's `snapshots/`; none if
/// it does not exist) in the order of the times in their names (by name,
/// `snapshot_t10.0000` would come before `snapshot_t2.0000`).
pub fn snapshot_files(dir: &Path) -> Vec<std::path::PathBuf> {
    let Ok(rd) = fs::read_dir(dir) else {
        return Vec::new();
    };
    let mut files: Vec<_> = rd
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|x| x == "csv"))
        .collect();
    files.sort_by(|a, b| {
        time_in_name(a)
            .total_cmp(&time_in_name(b))
            .then_with(|| a.cmp(b))
    });
    files
}

/// Every snapshot of `dir` (a run folder's `snapshots/`), in time order.
pub fn read_snapshots(dir: &Path) -> Result<Vec<Snapshot>, InputError> {
    let mut all = snapshot_files(dir)
        .iter()
        .map(|p| read_snapshot(p))
        .collect::<Result<Vec<_>, _>>()?;
    all.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    Ok(all)
}
