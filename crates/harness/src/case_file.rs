//! Reading case files: what study files (`isph-study`), `studies/bench.toml`
//! (`isph-bench`) and `studies/stress.toml` (`isph-tasks`) have in common,
//! written once. Paths in a case file are relative to the file; a scene is
//! named by its file, a spacing is in m, overrides are dotted `key=value`
//! strings (applied by `isph_io`, the one override implementation), a
//! value may differ between the full and the quick plan (`{ full = ..,
//! quick = .. }`), and a reference is the `[..reference]` table (file,
//! columns, units, window, note). Every error names the file, the field and
//! what is allowed.

use crate::error::InputError;
use crate::reference::{TimeUnit, ValueUnit, Window};
use serde::de::DeserializeOwned;
use serde::Deserialize;
use std::path::{Component, Path, PathBuf};

/// A case file of the repository: `studies/bench.toml`, `studies/stress.toml`.
#[derive(Clone, Debug)]
pub struct CaseFile {
    /// The repository.
    pub root: PathBuf,
    /// The file relative to the repository (`studies/stress.toml`): how
    /// errors name it.
    pub rel: PathBuf,
}

impl CaseFile {
    pub fn new(root: &Path, rel: impl Into<PathBuf>) -> CaseFile {
        CaseFile {
            root: root.to_path_buf(),
            rel: rel.into(),
        }
    }

    /// Read and deserialise the file.
    pub fn read<T: DeserializeOwned>(&self) -> Result<T, InputError> {
        let text = std::fs::read_to_string(self.root.join(&self.rel))
            .map_err(|e| InputError::new(&self.rel, format!("cannot read: {e}")))?;
        self.parse(&text)
    }

    /// Deserialise the file's text; a TOML or type error names its line and
    /// the key on it.
    pub fn parse<T: DeserializeOwned>(&self, text: &str) -> Result<T, InputError> {
        toml::from_str(text).map_err(|e| {
            let line = e.span().map(|s| line_of(text, s.start));
            let err =
                InputError::new(&self.rel, e.message().trim().replace('\n', "; ")).with_line(line);
            match line.and_then(|l| key_at_line(text, l)) {
                Some(k) => err.field(k),
                None => err,
            }
        })
    }

    /// An error of field `field`.
    pub fn err(&self, field: &str, message: impl Into<String>) -> InputError {
        InputError::new(&self.rel, message).field(field)
    }

    /// A path written in the file (relative to it), relative to the
    /// repository: `scenes/x.toml` in `studies/bench.toml` is
    /// `studies/scenes/x.toml`, `../reference_data/y.csv` is
    /// `reference_data/y.csv`.
    pub fn repo_path(&self, entry: &str) -> String {
        let dir = self.rel.parent().unwrap_or(Path::new(""));
        let mut parts: Vec<String> = Vec::new();
        for c in dir.join(entry).components() {
            match c {
                Component::ParentDir if parts.last().is_some_and(|p| p != "..") => {
                    parts.pop();
                }
                Component::CurDir => {}
                other => parts.push(other.as_os_str().to_string_lossy().to_string()),
            }
        }
        parts.join("/")
    }

    /// A file named by field `field` (relative to this file), which must
    /// exist; relative to the repository.
    pub fn existing_file(
        &self,
        field: &str,
        entry: &str,
        what: &str,
    ) -> Result<String, InputError> {
        let p = self.repo_path(entry);
        if self.root.join(&p).is_file() {
            Ok(p)
        } else {
            Err(self.err(
                field,
                format!("no {what} '{entry}' ({p}); allowed: a file, relative to this file"),
            ))
        }
    }

    /// A scene file (`scene = "scenes/x.toml"`), relative to the repository.
    pub fn scene(&self, field: &str, entry: &str) -> Result<String, InputError> {
        self.existing_file(field, entry, "scene file")
    }

    /// A particle spacing in m.
    pub fn spacing(&self, field: &str, dr: f64) -> Result<f64, InputError> {
        match spacing_error(dr) {
            None => Ok(dr),
            Some(m) => Err(self.err(field, m)),
        }
    }

    /// A time in s (an end time, an interval): finite and > 0.
    pub fn positive(&self, field: &str, v: f64) -> Result<f64, InputError> {
        if v.is_finite() && v > 0.0 {
            Ok(v)
        } else {
            Err(self.err(field, format!("must be > 0, got {v}")))
        }
    }

    /// A value in (lo, hi] (`closed_lo`: [lo, hi]).
    pub fn in_range(
        &self,
        field: &str,
        v: f64,
        lo: f64,
        hi: f64,
        closed_lo: bool,
    ) -> Result<f64, InputError> {
        let ok = v.is_finite() && (v > lo || (closed_lo && v == lo)) && v <= hi;
        if ok {
            Ok(v)
        } else {
            Err(self.err(
                field,
                format!(
                    "must be in {}{lo}, {hi}], got {v}",
                    if closed_lo { "[" } else { "(" }
                ),
            ))
        }
    }

    /// A non-empty list of values, each checked by `check` (field `field[k]`).
    pub fn list(
        &self,
        field: &str,
        v: &[f64],
        check: impl Fn(&str, f64) -> Result<f64, InputError>,
    ) -> Result<Vec<f64>, InputError> {
        if v.is_empty() {
            return Err(self.err(field, "is empty; allowed: one or more values"));
        }
        v.iter()
            .enumerate()
            .map(|(k, x)| check(&format!("{field}[{k}]"), *x))
            .collect()
    }

    /// Scene overrides, `key=value` each (the syntax of `isph run --set`);
    /// the values are checked where they are applied (`isph_io`).
    pub fn overrides(&self, field: &str, list: &[String]) -> Result<Vec<String>, InputError> {
        for (k, s) in list.iter().enumerate() {
            match s.split_once('=') {
                Some((key, _)) if !key.trim().is_empty() && !key.contains(char::is_whitespace) => {}
                _ => {
                    return Err(self.err(
                        &format!("{field}[{k}]"),
                        format!("is \"{s}\"; allowed: a dotted key=value override such as \"numerics.cfl=0.3\""),
                    ))
                }
            }
        }
        Ok(list.to_vec())
    }

    /// A `[..reference]` table (field paths start with `field`): its file
    /// relative to the repository, its units parsed.
    pub fn reference(&self, field: &str, r: &RawReference) -> Result<ReferenceMeta, InputError> {
        let f = |x: &str| format!("{field}.{x}");
        Ok(ReferenceMeta {
            file: self.existing_file(&f("file"), &r.file, "reference CSV")?,
            time_column: r.time_column.clone(),
            value_column: r.value_column.clone(),
            time_unit: time_unit(&r.time_unit).map_err(|m| self.err(&f("time_unit"), m))?,
            value_unit: value_unit(&r.value_unit).map_err(|m| self.err(&f("value_unit"), m))?,
            window: r.window.clone(),
            note: r.note.clone(),
        })
    }
}

/// The reference section as written (`[experiment.reference]` of the
/// bench file; a study's `[[experiment.probe.reference]]` has these and more).
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct RawReference {
    pub file: String,
    pub time_column: String,
    pub value_column: String,
    pub time_unit: String,
    pub value_unit: String,
    #[serde(default)]
    pub window: Window,
    #[serde(default)]
    pub note: String,
}

/// A reference series: where it is, how its columns map onto the model's
/// SI values, where it is valid.
#[derive(Clone, Debug, PartialEq)]
pub struct ReferenceMeta {
    /// Relative to the repository.
    pub file: String,
    pub time_column: String,
    pub value_column: String,
    pub time_unit: TimeUnit,
    pub value_unit: ValueUnit,
    /// The valid part.
    pub window: Window,
    pub note: String,
}

/// `time_unit` of a reference.
pub fn time_unit(s: &str) -> Result<TimeUnit, String> {
    TimeUnit::parse(s)
        .ok_or_else(|| format!("unknown time unit '{s}'; allowed: {}", TimeUnit::ALLOWED))
}

/// `value_unit` of a reference.
pub fn value_unit(s: &str) -> Result<ValueUnit, String> {
    ValueUnit::parse(s)
        .ok_or_else(|| format!("unknown value unit '{s}'; allowed: {}", ValueUnit::ALLOWED))
}

/// What is wrong with a spacing, if anything.
pub fn spacing_error(dr: f64) -> Option<String> {
    if dr.is_finite() && dr > 0.0 && dr < 1.0 {
        None
    } else {
        Some(format!("is {dr}; allowed: a spacing in m, 0 < dr < 1"))
    }
}

/// A value of the full plan and of the quick one: `x` (both) or
/// `{ full = x, quick = y }`.
#[derive(Clone, Debug, PartialEq)]
pub enum PerPlan<T> {
    Both(T),
    Split { full: T, quick: T },
}

impl<T> PerPlan<T> {
    pub fn get(&self, quick: bool) -> &T {
        match self {
            PerPlan::Both(x) => x,
            PerPlan::Split { full, quick: q } => {
                if quick {
                    q
                } else {
                    full
                }
            }
        }
    }
    /// Each value written, with its field-path suffix: ("", x) for a value
    /// of both plans, (".full", x) and (".quick", y) for a split one, so
    /// that a check of both plans names a shared value once.
    pub fn each(&self) -> Vec<(&'static str, &T)> {
        match self {
            PerPlan::Both(x) => vec![("", x)],
            PerPlan::Split { full, quick } => vec![(".full", full), (".quick", quick)],
        }
    }
    /// Which one `get(quick)` reads, for field paths: "" or ".full"/".quick".
    pub fn suffix(&self, quick: bool) -> &'static str {
        match (self, quick) {
            (PerPlan::Both(_), _) => "",
            (PerPlan::Split { .. }, false) => ".full",
            (PerPlan::Split { .. }, true) => ".quick",
        }
    }
}

impl<'de, T: Deserialize<'de>> Deserialize<'de> for PerPlan<T> {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        #[derive(Deserialize)]
        #[serde(deny_unknown_fields)]
        struct Split<T> {
            full: T,
            quick: T,
        }
        #[derive(Deserialize)]
        #[serde(untagged)]
        enum Raw<T> {
            Split(Split<T>),
            Both(T),
        }
        match Raw::<T>::deserialize(d) {
            Ok(Raw::Split(s)) => Ok(PerPlan::Split {
                full: s.full,
                quick: s.quick,
            }),
            Ok(Raw::Both(x)) => Ok(PerPlan::Both(x)),
            Err(_) => Err(serde::de::Error::custom(
                "allowed: a value for both plans, or { full = .., quick = .. }",
            )),
        }
    }
}

fn line_of(text: &str, offset: usize) -> usize {
    text[..offset.min(text.len())].matches('\n').count() + 1
}

/// The dotted key a line sets, prefixed by the table it is in.
fn key_at_line(text: &str, line: usize) -> Option<String> {
    let lines: Vec<&str> = text.lines().collect();
    let here = lines.get(line.checked_sub(1)?)?.trim();
    let key = here.split_once('=').map(|(k, _)| k.trim().to_string());
    let table = lines[..line - 1].iter().rev().find_map(|l| {
        let l = l.trim();
        l.starts_with('[')
            .then(|| l.trim_matches(|c| c == '[' || c == ']').trim().to_string())
    });
    match (table, key) {
        (Some(t), Some(k)) => Some(format!("{t}.{k}")),
        (None, Some(k)) => Some(k),
        (Some(t), None) if here.starts_with('[') => Some(t),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn file() -> CaseFile {
        CaseFile::new(
            &Path::new(env!("CARGO_MANIFEST_DIR")).join("../.."),
            "studies/x.toml",
        )
    }

    #[test]
    fn paths_are_relative_to_the_file() {
        let f = file();
        assert_eq!(f.repo_path("scenes/a.toml"), "studies/scenes/a.toml");
        assert_eq!(
            f.repo_path("../reference_data/b.csv"),
            "reference_data/b.csv"
        );
        assert_eq!(
            f.scene("s", "scenes/koshizuka_oka_1996.toml").unwrap(),
            "studies/scenes/koshizuka_oka_1996.toml"
        );
        let e = f.scene("cfl.scene", "scenes/nope.toml").unwrap_err();
        assert_eq!(
            e.to_string(),
            "studies/x.toml: field `cfl.scene`: no scene file 'scenes/nope.toml' \
             (studies/scenes/nope.toml); allowed: a file, relative to this file"
        );
    }

    #[test]
    fn values_out_of_range_name_field_and_range() {
        let f = file();
        let e = f
            .list("cfl.values", &[0.1, 0.5, 1.5], |k, v| {
                f.in_range(k, v, 0.0, 1.0, false)
            })
            .unwrap_err();
        assert_eq!(
            e.to_string(),
            "studies/x.toml: field `cfl.values[2]`: must be in (0, 1], got 1.5"
        );
        assert!(f.list("v", &[], |_, v| Ok(v)).is_err());
        assert!(f
            .spacing("dr", 0.0)
            .unwrap_err()
            .message
            .contains("0 < dr < 1"));
        assert!(f.positive("t", -1.0).is_err());
        let e = f
            .overrides("o", &["a=1".into(), "oops".into()])
            .unwrap_err();
        assert_eq!(e.field.as_deref(), Some("o[1]"));
    }

    #[test]
    fn per_plan_values_and_type_errors() {
        #[derive(Debug, Deserialize)]
        struct T {
            a: PerPlan<f64>,
            b: PerPlan<Vec<f64>>,
        }
        let t: T = file()
            .parse("a = 1.0\nb = { full = [1.0, 2.0], quick = [3.0] }\n")
            .unwrap();
        assert_eq!((*t.a.get(true), t.b.get(false).len()), (1.0, 2));
        assert_eq!(t.b.get(true), &[3.0]);
        assert_eq!(t.b.suffix(true), ".quick");
        let e = file()
            .parse::<T>("a = 1.0\n\n[b]\nfull = [1.0]\n")
            .unwrap_err();
        assert!(e.message.contains("full = .., quick = .."), "{e}");
        let e = file().parse::<T>("a = \"x\"\nb = 1.0\n").unwrap_err();
        assert_eq!((e.line, e.field.as_deref()), (Some(1), Some("a")), "{e}");
    }

    #[test]
    fn reference_units_are_checked() {
        let f = file();
        let mut r = RawReference {
            file: "../reference_data/koshizuka_oka_1996_front_exp.csv".into(),
            time_column: "T".into(),
            value_column: "Z".into(),
            time_unit: "sqrt(L/2g)".into(),
            value_unit: "L".into(),
            window: Window::default(),
            note: String::new(),
        };
        let m = f.reference("experiment[0].reference", &r).unwrap();
        assert_eq!(m.file, "reference_data/koshizuka_oka_1996_front_exp.csv");
        assert_eq!(m.time_unit, TimeUnit::SqrtLOver2g);
        r.value_unit = "feet".into();
        let e = f.reference("experiment[0].reference", &r).unwrap_err();
        assert_eq!(
            e.field.as_deref(),
            Some("experiment[0].reference.value_unit")
        );
        assert!(e
            .message
            .starts_with("unknown value unit 'feet'; allowed: \"m\""));
    }
}
