//! Files and folders that appear complete or not at all: a reader (or a
//! study runner resuming after a crash) never sees half of one.

use crate::error::OutputError;
use std::fs;
use std::io::Write;
use std::path::{Path, PathBuf};

/// `<path>` with `suffix` appended to its file name (`a/b.csv` -> `a/b.csv.tmp`).
pub fn with_suffix(path: &Path, suffix: &str) -> PathBuf {
    let mut name = path.file_name().unwrap_or_default().to_os_string();
    name.push(suffix);
    path.with_file_name(name)
}

/// Write `bytes` to `<path>.<pid>.tmp` in the same folder, fsync it, rename
/// it over `path` (the pid keeps two processes writing one file, e.g. two
/// runs of one study, off each other's temporary file).
pub fn write_atomic(path: &Path, bytes: &[u8]) -> Result<(), OutputError> {
    let tmp = with_suffix(path, &format!(".{}.tmp", std::process::id()));
    let result = (|| {
        let mut file = fs::File::create(&tmp)?;
        file.write_all(bytes)?;
        file.sync_all()?;
        drop(file);
        fs::rename(&tmp, path)
    })();
    if let Err(e) = result {
        let _ = fs::remove_file(&tmp);
        return Err(OutputError::new(path, "cannot write", e));
    }
    sync_parent(path);
    Ok(())
}

/// Make a rename durable; best effort (not every filesystem allows it).
fn sync_parent(path: &Path) {
    if let Some(parent) = path.parent() {
        let parent = if parent.as_os_str().is_empty() {
            Path::new(".")
        } else {
            parent
        };
        if let Ok(dir) = fs::File::open(parent) {
            let _ = dir.sync_all();
        }
    }
}

/// A folder being filled as `<dir>.partial`, to be renamed to `<dir>` once
/// complete. A `.partial` left by a crashed run is removed on creation.
#[derive(Debug)]
pub struct PartialDir {
    final_dir: PathBuf,
    partial: PathBuf,
}

impl PartialDir {
    pub fn create(final_dir: &Path) -> Result<PartialDir, OutputError> {
        let partial = with_suffix(final_dir, ".partial");
        if partial.exists() {
            fs::remove_dir_all(&partial)
                .map_err(|e| OutputError::new(&partial, "cannot remove stale folder", e))?;
        }
        fs::create_dir_all(&partial)
            .map_err(|e| OutputError::new(&partial, "cannot create folder", e))?;
        Ok(PartialDir {
            final_dir: final_dir.to_path_buf(),
            partial,
        })
    }

    /// Where to write the files.
    pub fn path(&self) -> &Path {
        &self.partial
    }

    pub fn final_path(&self) -> &Path {
        &self.final_dir
    }

    /// Rename the folder to its final name, replacing an older one of that
    /// name (moved aside first, so a crash leaves one complete folder).
    pub fn publish(self) -> Result<PathBuf, OutputError> {
        let old = with_suffix(&self.final_dir, ".old");
        if old.exists() {
            fs::remove_dir_all(&old)
                .map_err(|e| OutputError::new(&old, "cannot remove stale folder", e))?;
        }
        let replaced = self.final_dir.exists();
        if replaced {
            fs::rename(&self.final_dir, &old)
                .map_err(|e| OutputError::new(&self.final_dir, "cannot move aside", e))?;
        }
        fs::rename(&self.partial, &self.final_dir)
            .map_err(|e| OutputError::new(&self.partial, "cannot publish folder", e))?;
        sync_parent(&self.final_dir);
        if replaced {
            fs::remove_dir_all(&old)
                .map_err(|e| OutputError::new(&old, "cannot remove replaced folder", e))?;
        }
        Ok(self.final_dir)
    }
}

/// Fill `dir` through `fill` (given the `.partial` folder to write into) and
/// publish it if `fill` succeeds. On failure the `.partial` folder stays for
/// inspection and is removed by the next attempt.
pub fn publish_dir<T, E: From<OutputError>>(
    dir: &Path,
    fill: impl FnOnce(&Path) -> Result<T, E>,
) -> Result<T, E> {
    let partial = PartialDir::create(dir)?;
    let value = fill(partial.path())?;
    partial.publish()?;
    Ok(value)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn temp(name: &str) -> PathBuf {
        let dir =
            std::env::temp_dir().join(format!("isph-io-atomic-{}-{name}", std::process::id()));
        let _ = fs::remove_dir_all(&dir);
        fs::create_dir_all(&dir).unwrap();
        dir
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<_> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    #[test]
    fn atomic_write_leaves_no_tmp_behind() {
        let dir = temp("write");
        let path = dir.join("summary.json");
        write_atomic(&path, b"first").unwrap();
        write_atomic(&path, b"second").unwrap();
        assert_eq!(fs::read(&path).unwrap(), b"second");
        assert_eq!(names(&dir), ["summary.json"]);
    }

    #[test]
    fn atomic_write_into_missing_folder_fails_naming_the_file() {
        let dir = temp("missing");
        let path = dir.join("no/such/folder/x.csv");
        let e = write_atomic(&path, b"x").unwrap_err();
        assert!(e.to_string().contains("no/such/folder/x.csv"), "{e}");
        assert_eq!(names(&dir), Vec::<String>::new());
    }

    #[test]
    fn folder_appears_only_when_complete() {
        let root = temp("publish");
        let case = root.join("case");
        // A stale partial from a crashed run is cleared.
        fs::create_dir_all(root.join("case.partial")).unwrap();
        fs::write(root.join("case.partial/junk"), b"x").unwrap();
        let n = publish_dir(&case, |tmp| -> Result<usize, OutputError> {
            assert!(!case.exists());
            assert!(!tmp.join("junk").exists());
            write_atomic(&tmp.join("a.csv"), b"1")?;
            Ok(1)
        })
        .unwrap();
        assert_eq!(n, 1);
        assert_eq!(names(&root), ["case"]);
        assert_eq!(names(&case), ["a.csv"]);

        // A failed fill leaves the old folder untouched.
        let failed = publish_dir(&case, |tmp| -> Result<(), OutputError> {
            write_atomic(&tmp.join("b.csv"), b"2")?;
            Err(OutputError::new(
                tmp,
                "simulated",
                std::io::Error::other("crash"),
            ))
        });
        assert!(failed.is_err());
        assert_eq!(names(&case), ["a.csv"]);

        // A successful one replaces it whole.
        publish_dir(&case, |tmp| write_atomic(&tmp.join("c.csv"), b"3")).unwrap();
        assert_eq!(names(&case), ["c.csv"]);
        assert_eq!(names(&root), ["case"]);
    }
}
