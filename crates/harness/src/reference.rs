//! Reference CSVs: `# ` provenance lines, one header line, then numbers;
//! the units of their columns and the window in which they are valid.

use crate::error::InputError as StudyError;
use isph_solver::Scene;
use serde::Deserialize;
use std::path::{Path, PathBuf};

/// A parsed reference CSV, every column as numbers.
#[derive(Clone, Debug, PartialEq)]
pub struct RefTable {
    pub file: PathBuf,
    /// The `#` lines, without the leading `# ` (provenance).
    pub comments: Vec<String>,
    pub columns: Vec<String>,
    /// 1-based line of the header.
    pub header_line: usize,
    /// `data[c][r]`: column c, row r.
    pub data: Vec<Vec<f64>>,
    /// 1-based file line of each row.
    pub row_lines: Vec<usize>,
}

impl RefTable {
    pub fn parse(file: &Path, text: &str) -> Result<RefTable, StudyError> {
        let mut comments = Vec::new();
        let mut columns: Option<(Vec<String>, usize)> = None;
        let mut data: Vec<Vec<f64>> = Vec::new();
        let mut row_lines = Vec::new();
        for (k, raw) in text.lines().enumerate() {
            let line_no = k + 1;
            let line = raw.trim();
            if line.is_empty() {
                continue;
            }
            if let Some(c) = line.strip_prefix('#') {
                if columns.is_none() {
                    comments.push(c.trim_start().to_string());
                }
                continue;
            }
            match &columns {
                None => {
                    let names: Vec<String> =
                        line.split(',').map(|s| s.trim().to_string()).collect();
                    if let Some(bad) = names.iter().position(|n| n.is_empty()) {
                        return Err(StudyError::new(
                            file,
                            format!("header column {} has no name", bad + 1),
                        )
                        .at_line(line_no));
                    }
                    data = vec![Vec::new(); names.len()];
                    columns = Some((names, line_no));
                }
                Some((names, _)) => {
                    let cells: Vec<&str> = line.split(',').map(str::trim).collect();
                    if cells.len() != names.len() {
                        return Err(StudyError::new(
                            file,
                            format!(
                                "row has {} fields, the header has {} ({})",
                                cells.len(),
                                names.len(),
                                names.join(",")
                            ),
                        )
                        .at_line(line_no));
                    }
                    for (c, cell) in cells.iter().enumerate() {
                        let v: f64 = cell.parse().map_err(|_| {
                            StudyError::new(file, format!("'{cell}' is not a number"))
                                .at_line(line_no)
                                .field(names[c].clone())
                        })?;
                        if !v.is_finite() {
                            return Err(StudyError::new(file, format!("'{cell}' is not finite"))
                                .at_line(line_no)
                                .field(names[c].clone()));
                        }
                        data[c].push(v);
                    }
                    row_lines.push(line_no);
                }
            }
        }
        let Some((columns, header_line)) = columns else {
            return Err(StudyError::new(
                file,
                "no header line and no data: expected `# ` comment lines, a header such as `T,Z`, then rows of numbers",
            ));
        };
        if row_lines.is_empty() {
            return Err(
                StudyError::new(file, "the header is followed by no data rows")
                    .at_line(header_line),
            );
        }
        Ok(RefTable {
            file: file.to_path_buf(),
            comments,
            columns,
            header_line,
            data,
            row_lines,
        })
    }

    pub fn load(file: &Path) -> Result<RefTable, StudyError> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| StudyError::new(file, format!("cannot read reference CSV: {e}")))?;
        RefTable::parse(file, &text)
    }

    pub fn column(&self, name: &str) -> Result<&[f64], StudyError> {
        match self.columns.iter().position(|c| c == name) {
            Some(k) => Ok(&self.data[k]),
            None => Err(StudyError::new(
                &self.file,
                format!(
                    "no column '{name}'; the header has {}",
                    self.columns.join(", ")
                ),
            )
            .at_line(self.header_line)
            .field(name.to_string())),
        }
    }

    /// The (time, value) series of two columns; time must increase strictly.
    pub fn series(&self, time: &str, value: &str) -> Result<(Vec<f64>, Vec<f64>), StudyError> {
        self.series_with(time, value, false)
    }

    /// The same; with `repeats`, a time may repeat (never decrease): the
    /// vertical segment of a digitised impulsive signal, such as a pressure
    /// rising within one digitised instant.
    pub fn series_with(
        &self,
        time: &str,
        value: &str,
        repeats: bool,
    ) -> Result<(Vec<f64>, Vec<f64>), StudyError> {
        let t = self.column(time)?;
        let v = self.column(value)?;
        for k in 1..t.len() {
            if t[k] < t[k - 1] || (!repeats && t[k] == t[k - 1]) {
                return Err(StudyError::new(
                    &self.file,
                    format!(
                        "time does not increase: {} after {} (line {}){}",
                        t[k],
                        t[k - 1],
                        self.row_lines[k - 1],
                        if repeats {
                            ""
                        } else {
                            "; only a pressure reference may repeat a time"
                        }
                    ),
                )
                .at_line(self.row_lines[k])
                .field(time.to_string()));
            }
        }
        Ok((t.to_vec(), v.to_vec()))
    }
}

/// The part of a reference series that is valid, in the reference's units.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Window {
    pub t_min: Option<f64>,
    pub t_max: Option<f64>,
    pub value_min: Option<f64>,
    pub value_max: Option<f64>,
    /// Keep only points whose value, in metres, is below the tank length:
    /// a surge front only until it reaches the right wall.
    #[serde(default)]
    pub below_right_wall: bool,
    /// Why the window is what it is (printed in the report).
    #[serde(default)]
    pub why: String,
}

impl Window {
    /// Whether (t, v), in the reference's units, is inside the window; `wall`
    /// is the tank length in the value's unit.
    pub fn contains(&self, t: f64, v: f64, wall: f64) -> bool {
        self.t_min.is_none_or(|a| t >= a)
            && self.t_max.is_none_or(|b| t <= b)
            && self.value_min.is_none_or(|a| v >= a)
            && self.value_max.is_none_or(|b| v <= b)
            && (!self.below_right_wall || v < wall)
    }

    /// `contains` with `scene`'s tank length, in `value_unit`, as the wall.
    pub fn contains_for(&self, t: f64, v: f64, value_unit: ValueUnit, scene: &Scene) -> bool {
        self.contains(t, v, scene.tank.length_m * value_unit.factor(scene))
    }

    /// Whether the reference point (t, v), in `time_unit` and `value_unit`,
    /// is scored against `scene`: inside the window and not fixed by the
    /// initial condition: the one rule of the studies, the bench and the
    /// stabilisation task.
    pub fn scores(
        &self,
        t: f64,
        v: f64,
        time_unit: TimeUnit,
        value_unit: ValueUnit,
        scene: &Scene,
    ) -> bool {
        self.contains_for(t, v, value_unit, scene)
            && !time_unit.fixed_by_initial_condition(t, scene)
    }
}

/// Unit of a reference's time column.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum TimeUnit {
    Seconds,
    /// T = t sqrt(2g/L).
    SqrtLOver2g,
    /// tau = t sqrt(g/L).
    SqrtLOverG,
    /// t sqrt(g/H), H the column height.
    SqrtHOverG,
}

impl TimeUnit {
    pub const ALLOWED: &'static str =
        "\"s\", \"sqrt(L/2g)\" (T = t sqrt(2g/L)), \"sqrt(L/g)\" (tau = t sqrt(g/L)), \"sqrt(H/g)\" (t sqrt(g/H), H = column height)";
    pub fn parse(s: &str) -> Option<TimeUnit> {
        match s {
            "s" => Some(TimeUnit::Seconds),
            "sqrt(L/2g)" => Some(TimeUnit::SqrtLOver2g),
            "sqrt(L/g)" => Some(TimeUnit::SqrtLOverG),
            "sqrt(H/g)" => Some(TimeUnit::SqrtHOverG),
            _ => None,
        }
    }
    /// Multiply seconds by this to get the unit (L the scene's column
    /// width, H its height).
    pub fn factor(self, scene: &Scene) -> f64 {
        let (l, h, g) = (
            scene.column.width_m,
            scene.column.height_m,
            scene.fluid.gravity_m_s2,
        );
        match self {
            TimeUnit::Seconds => 1.0,
            TimeUnit::SqrtLOver2g => (2.0 * g / l).sqrt(),
            TimeUnit::SqrtLOverG => (g / l).sqrt(),
            TimeUnit::SqrtHOverG => (g / h).sqrt(),
        }
    }
    /// Whether a reference point at time `t` (in this unit) is fixed by the
    /// initial condition: at or before the model's t = 0 (the reference time
    /// in s at most the scene's time shift), the model's value is its initial
    /// state, which matches such a point by construction, not a prediction
    /// (studies/README.md). Studies and the bench leave such points out.
    pub fn fixed_by_initial_condition(self, t: f64, scene: &Scene) -> bool {
        t / self.factor(scene) <= scene.numerics.time_shift_s + 1e-12
    }
    pub fn label(self) -> &'static str {
        match self {
            TimeUnit::Seconds => "t (s)",
            TimeUnit::SqrtLOver2g => "T = t sqrt(2g/L)",
            TimeUnit::SqrtLOverG => "tau = t sqrt(g/L)",
            TimeUnit::SqrtHOverG => "t sqrt(g/H)",
        }
    }
}

/// Unit of a reference's value column: a length or a pressure.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum ValueUnit {
    Metres,
    /// value / L.
    L,
    /// value / (2L).
    TwoL,
    /// Pascal.
    Pascal,
    /// p / (rho g H), H the column height.
    RhoGH,
}

impl ValueUnit {
    pub const ALLOWED: &'static str = "\"m\", \"L\" (value / L), \"2L\" (value / 2L) for a length probe (`..._m`); \"Pa\", \"rho g H\" (p / (rho g H), H = column height) for a pressure probe (`..._pa`)";
    pub fn parse(s: &str) -> Option<ValueUnit> {
        match s {
            "m" => Some(ValueUnit::Metres),
            "L" => Some(ValueUnit::L),
            "2L" => Some(ValueUnit::TwoL),
            "Pa" => Some(ValueUnit::Pascal),
            "rho g H" => Some(ValueUnit::RhoGH),
            _ => None,
        }
    }
    /// A pressure (else a length).
    pub fn is_pressure(self) -> bool {
        matches!(self, ValueUnit::Pascal | ValueUnit::RhoGH)
    }
    /// Multiply the SI value (m, or Pa) by this to get the unit.
    pub fn factor(self, scene: &Scene) -> f64 {
        let l = scene.column.width_m;
        match self {
            ValueUnit::Metres | ValueUnit::Pascal => 1.0,
            ValueUnit::L => 1.0 / l,
            ValueUnit::TwoL => 1.0 / (2.0 * l),
            ValueUnit::RhoGH => {
                1.0 / (scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * scene.column.height_m)
            }
        }
    }
    pub fn label(self) -> &'static str {
        match self {
            ValueUnit::Metres => "m",
            ValueUnit::L => "/ L",
            ValueUnit::TwoL => "/ 2L",
            ValueUnit::Pascal => "Pa",
            ValueUnit::RhoGH => "p / (rho g H)",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(text: &str) -> Result<RefTable, StudyError> {
        RefTable::parse(Path::new("ref.csv"), text)
    }

    #[test]
    fn parses_comments_header_and_rows() {
        let t = p("# source A\n# T = t sqrt(2g/L)\nT,Z\n0.0,1.0\n0.5,1.25\n").unwrap();
        assert_eq!(t.comments, ["source A", "T = t sqrt(2g/L)"]);
        assert_eq!(t.columns, ["T", "Z"]);
        assert_eq!(t.header_line, 3);
        assert_eq!(t.row_lines, [4, 5]);
        let (tt, z) = t.series("T", "Z").unwrap();
        assert_eq!(tt, [0.0, 0.5]);
        assert_eq!(z, [1.0, 1.25]);
    }

    #[test]
    fn bad_number_names_line_and_column() {
        let e = p("# c\nT,Z\n0.0,1.0\n0.5,abc\n").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert_eq!(e.field.as_deref(), Some("Z"));
        assert!(e.to_string().starts_with("ref.csv:4: field `Z`"), "{e}");
        assert!(e.message.contains("abc"));
    }

    #[test]
    fn empty_and_header_only_files_are_errors() {
        assert!(p("").unwrap_err().message.contains("no header"));
        assert!(p("# only comments\n")
            .unwrap_err()
            .message
            .contains("no header"));
        let e = p("# c\nT,Z\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.contains("no data rows"));
    }

    #[test]
    fn non_increasing_time_names_the_row() {
        let t = p("T,Z\n0.0,1\n0.4,2\n0.4,3\n").unwrap();
        let e = t.series("T", "Z").unwrap_err();
        assert_eq!(e.line, Some(4));
        assert_eq!(e.field.as_deref(), Some("T"));
        assert!(e.message.contains("does not increase"));
        // a repeated time is allowed where asked (a pressure front), a
        // decreasing one never
        let (tt, z) = t.series_with("T", "Z", true).unwrap();
        assert_eq!((tt, z), (vec![0.0, 0.4, 0.4], vec![1.0, 2.0, 3.0]));
        let t = p("T,Z\n0.0,1\n0.4,2\n0.3,3\n").unwrap();
        let e = t.series_with("T", "Z", true).unwrap_err();
        assert_eq!(e.line, Some(4));
    }

    #[test]
    fn missing_column_and_ragged_rows() {
        let t = p("T,Z\n0,1\n").unwrap();
        let e = t.series("tau", "Z").unwrap_err();
        assert_eq!(e.field.as_deref(), Some("tau"));
        assert!(e.message.contains("T, Z"));
        let e = p("T,Z\n0,1,2\n").unwrap_err();
        assert_eq!(e.line, Some(2));
        assert!(e.message.contains("3 fields"));
    }

    #[test]
    fn every_shipped_reference_parses() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../reference_data");
        let mut n = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            if path.extension().and_then(|e| e.to_str()) == Some("csv") {
                let t = RefTable::load(&path).unwrap();
                assert!(!t.comments.is_empty(), "{}: no provenance", path.display());
                assert!(t.row_lines.len() >= 4);
                n += 1;
            }
        }
        assert!(n >= 6);
    }
}
