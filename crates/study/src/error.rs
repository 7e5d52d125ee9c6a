//! Errors of the study's inputs: the study file, the scenes it names and the
//! reference CSVs. Every error names the file and, where known, the line and
//! the field, so that a user can fix it without reading Rust.

use std::fmt;

pub use isph_harness::error::InputError as StudyError;

/// Several input errors, reported together before any case runs.
#[derive(Clone, Debug, PartialEq)]
pub struct StudyErrors(pub Vec<StudyError>);

impl fmt::Display for StudyErrors {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        for (k, e) in self.0.iter().enumerate() {
            if k > 0 {
                writeln!(f)?;
            }
            write!(f, "error: {e}")?;
        }
        Ok(())
    }
}

impl std::error::Error for StudyErrors {}

impl From<StudyError> for StudyErrors {
    fn from(e: StudyError) -> Self {
        StudyErrors(vec![e])
    }
}

/// 1-based line of a byte offset in `text`.
pub fn line_of(text: &str, offset: usize) -> usize {
    text.as_bytes()[..offset.min(text.len())]
        .iter()
        .filter(|b| **b == b'\n')
        .count()
        + 1
}

/// A failure of the machine, not of the inputs: a full disk, an exceeded
/// quota, a read-only or failing file system. `cargo xtask` exits with
/// code 3 on it (2 is bad input); running the same command again once the
/// cause is gone resumes (finished case folders are kept).
#[derive(Clone, Debug, PartialEq)]
pub struct EnvironmentError(pub String);

impl fmt::Display for EnvironmentError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for EnvironmentError {}

/// An I/O error that says the machine is at fault (disk full, quota
/// exceeded, read-only file system, I/O error, stale NFS handle).
pub fn is_environment_io(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    matches!(
        e.kind(),
        K::StorageFull | K::QuotaExceeded | K::ReadOnlyFilesystem | K::StaleNetworkFileHandle
    ) || matches!(e.raw_os_error(), Some(5 | 28 | 30 | 116 | 122))
}

/// Whether an error, or any error it wraps, is an environment failure
/// (errors that reached us only as text are recognised by the OS error
/// number they quote: 28 no space, 122 quota, 30 read-only, 5 I/O).
pub fn is_environment_failure(e: &(dyn std::error::Error + 'static)) -> bool {
    let mut cur: Option<&(dyn std::error::Error + 'static)> = Some(e);
    while let Some(err) = cur {
        if err.is::<EnvironmentError>() {
            return true;
        }
        if let Some(io) = err.downcast_ref::<std::io::Error>() {
            if is_environment_io(io) {
                return true;
            }
        }
        let text = err.to_string();
        if [
            "(os error 28)",
            "(os error 122)",
            "(os error 30)",
            "(os error 5)",
        ]
        .iter()
        .any(|s| text.contains(s))
        {
            return true;
        }
        cur = err.source();
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::Path;

    #[test]
    fn full_disk_and_quota_are_environment_failures_bad_input_is_not() {
        let full = std::io::Error::from_raw_os_error(28);
        assert!(is_environment_io(&full));
        assert!(is_environment_io(&std::io::Error::from_raw_os_error(122)));
        // wrapped with the file's name, as the case writer does: kind kept
        let named = std::io::Error::new(full.kind(), format!("a/b.csv: cannot write: {full}"));
        assert!(is_environment_io(&named));
        // an isph-io output error names the file and keeps the source
        let out = isph_io::OutputError::new(
            Path::new("reports/x/results.csv"),
            "cannot write",
            std::io::Error::from_raw_os_error(28),
        );
        assert!(is_environment_failure(&out));
        let boxed: Box<dyn std::error::Error> = Box::new(out);
        assert!(is_environment_failure(boxed.as_ref()));
        assert!(is_environment_failure(&EnvironmentError("x".into())));
        // not the machine: a missing file, a bad study, a plain message
        assert!(!is_environment_io(&std::io::Error::from_raw_os_error(2)));
        assert!(!is_environment_failure(&StudyError::new(
            Path::new("studies/x.toml"),
            "no such study"
        )));
        let text: Box<dyn std::error::Error> = "reports: Not a directory (os error 20)".into();
        assert!(!is_environment_failure(text.as_ref()));
    }
}
