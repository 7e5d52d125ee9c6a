//! Reference CSVs: `# ` provenance lines, one header line, then numbers.

use crate::error::StudyError;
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
