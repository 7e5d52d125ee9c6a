//! Errors that say where: file, line, field and what is allowed.

use std::fmt;
use std::path::{Path, PathBuf};

/// One thing wrong with an input file.
#[derive(Clone, Debug, PartialEq)]
pub struct Problem {
    /// 1-based line in the file, when known.
    pub line: Option<usize>,
    /// Dotted path of the field, e.g. `numerics.cfl` or `probes.gauges_x_m[0]`.
    pub field: Option<String>,
    /// What is wrong and what is allowed.
    pub message: String,
}

/// Everything wrong with one input file (a scene, a time series, a summary).
/// Displayed one problem per line as `file:line: field `f`: message`.
#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    pub file: PathBuf,
    pub problems: Vec<Problem>,
}

impl InputError {
    pub fn new(
        file: &Path,
        line: Option<usize>,
        field: Option<String>,
        message: impl Into<String>,
    ) -> InputError {
        InputError {
            file: file.to_path_buf(),
            problems: vec![Problem {
                line,
                field,
                message: message.into(),
            }],
        }
    }

    /// A problem with the file as a whole (unreadable, not UTF-8...).
    pub fn whole_file(file: &Path, message: impl Into<String>) -> InputError {
        InputError::new(file, None, None, message)
    }

    /// The problems as display lines, one each.
    pub fn lines(&self) -> Vec<String> {
        self.problems
            .iter()
            .map(|p| format_problem(&self.file, p))
            .collect()
    }
}

fn format_problem(file: &Path, p: &Problem) -> String {
    let mut s = file.display().to_string();
    if let Some(line) = p.line {
        s.push_str(&format!(":{line}"));
    }
    s.push_str(": ");
    if let Some(field) = &p.field {
        s.push_str(&format!("field `{field}`: "));
    }
    s.push_str(&p.message);
    s
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.lines().join("\n"))
    }
}

impl std::error::Error for InputError {}

/// A file or folder of a run's outputs that could not be written.
#[derive(Debug)]
pub struct OutputError {
    pub path: PathBuf,
    pub what: String,
    pub source: std::io::Error,
}

impl OutputError {
    pub fn new(path: &Path, what: impl Into<String>, source: std::io::Error) -> OutputError {
        OutputError {
            path: path.to_path_buf(),
            what: what.into(),
            source,
        }
    }
}

impl fmt::Display for OutputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}: {}: {}", self.path.display(), self.what, self.source)
    }
}

impl std::error::Error for OutputError {
    fn source(&self) -> Option<&(dyn std::error::Error + 'static)> {
        Some(&self.source)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn display_names_file_line_and_field() {
        let e = InputError::new(
            Path::new("studies/scenes/x.toml"),
            Some(12),
            Some("numerics.cfl".into()),
            "is 1.5; allowed: 0 < cfl <= 1",
        );
        assert_eq!(
            e.to_string(),
            "studies/scenes/x.toml:12: field `numerics.cfl`: is 1.5; allowed: 0 < cfl <= 1"
        );
        let e = InputError::whole_file(Path::new("a.toml"), "cannot read: gone");
        assert_eq!(e.to_string(), "a.toml: cannot read: gone");
    }
}
