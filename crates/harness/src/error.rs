//! An error of an input file (a study or scene file, a reference CSV):
//! the file and, where known, the line and the field, so that a user can fix
//! it without reading Rust.

use std::fmt;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug, PartialEq)]
pub struct InputError {
    pub file: PathBuf,
    /// 1-based line number, where known.
    pub line: Option<usize>,
    /// Dotted field path or CSV column, where known.
    pub field: Option<String>,
    pub message: String,
}

impl InputError {
    pub fn new(file: &Path, message: impl Into<String>) -> InputError {
        InputError {
            file: file.to_path_buf(),
            line: None,
            field: None,
            message: message.into(),
        }
    }
    pub fn at_line(mut self, line: usize) -> InputError {
        self.line = Some(line);
        self
    }
    pub fn with_line(mut self, line: Option<usize>) -> InputError {
        self.line = line;
        self
    }
    pub fn field(mut self, field: impl Into<String>) -> InputError {
        self.field = Some(field.into());
        self
    }
}

impl fmt::Display for InputError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file.display())?;
        if let Some(l) = self.line {
            write!(f, ":{l}")?;
        }
        write!(f, ": ")?;
        if let Some(field) = &self.field {
            write!(f, "field `{field}`: ")?;
        }
        f.write_str(&self.message)
    }
}

impl std::error::Error for InputError {}
