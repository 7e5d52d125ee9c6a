//! Scene files: TOML text -> `toml::Value` (+ overrides) -> `Scene`, with
//! every error naming file, line and field.

use crate::error::{InputError, Problem};
use crate::locate::{self, Seg};
use isph_solver::Scene;
use std::path::Path;

/// Read and parse a scene file (no deserialisation into `Scene` yet).
pub fn load_scene_value(path: &Path) -> Result<toml::Value, InputError> {
    read_source(path).map(|(_, value)| value)
}

/// Read, parse, deserialise and validate a scene file.
pub fn load_scene(path: &Path) -> Result<Scene, InputError> {
    load_scene_with_overrides(path, &[])
}

/// As [`load_scene`], with dotted-key overrides applied before
/// deserialisation (what `--set` and the study sweeps use).
pub fn load_scene_with_overrides(
    path: &Path,
    overrides: &[(String, toml::Value)],
) -> Result<Scene, InputError> {
    let (text, mut value) = read_source(path)?;
    apply_overrides(&mut value, overrides).map_err(|mut e| {
        e.file = path.to_path_buf();
        e
    })?;
    scene_from_value_with_overrides(path, Some(&text), value, overrides)
}

/// Deserialise and validate a parsed scene. `source_text`, when given, is
/// the file's text, used to find the line of each problem.
pub fn scene_from_value(
    path: &Path,
    source_text: Option<&str>,
    value: toml::Value,
) -> Result<Scene, InputError> {
    scene_from_value_with_overrides(path, source_text, value, &[])
}

/// As [`scene_from_value`]; problems in a field that one of `overrides`
/// set are blamed on that override instead of a line of the file.
pub fn scene_from_value_with_overrides(
    path: &Path,
    source_text: Option<&str>,
    value: toml::Value,
    overrides: &[(String, toml::Value)],
) -> Result<Scene, InputError> {
    let locate = |field: &str, message: String| -> Problem {
        if let Some((key, v)) = overrides.iter().find(|(k, _)| related(k, field)) {
            return Problem {
                line: None,
                field: Some(field.to_string()),
                message: format!("{message} (set by override `{key} = {v}`)"),
            };
        }
        Problem {
            line: source_text.and_then(|s| locate::find_line(s, field)),
            field: Some(field.to_string()),
            message,
        }
    };
    let scene: Scene = match serde_path_to_error::deserialize(value) {
        Ok(scene) => scene,
        Err(e) => {
            let at = path_of(e.path());
            let (field, message) = explain(&at, e.inner().message());
            return Err(InputError {
                file: path.to_path_buf(),
                problems: vec![locate(&field, message)],
            });
        }
    };
    match scene.validate() {
        Ok(()) => Ok(scene),
        Err(errs) => Err(InputError {
            file: path.to_path_buf(),
            problems: errs
                .into_iter()
                .map(|e| locate(&e.field, e.message))
                .collect(),
        }),
    }
}

/// Set each dotted key (`numerics.cfl`, `probes.pressure[0].x_m`) to its
/// value; missing tables on the way are created. Whether the key names a
/// field of `Scene` is checked when the document is deserialised.
pub fn apply_overrides(
    value: &mut toml::Value,
    overrides: &[(String, toml::Value)],
) -> Result<(), InputError> {
    for (key, new) in overrides {
        set_path(value, key, new.clone()).map_err(|message| {
            InputError::new(
                Path::new("override"),
                None,
                Some(key.clone()),
                format!("cannot apply override `{key} = {new}`: {message}"),
            )
        })?;
    }
    Ok(())
}

/// `numerics.cfl=0.3` -> (`numerics.cfl`, 0.3). The value is read as a
/// TOML value; anything that is not one is taken as a bare string (so
/// `gate.kind=lifted` works).
pub fn parse_override(text: &str) -> Result<(String, toml::Value), String> {
    let (key, raw) = text
        .split_once('=')
        .ok_or_else(|| format!("`{text}` is not of the form key=value (e.g. numerics.cfl=0.3)"))?;
    let key = key.trim();
    if locate::parse_path(key).is_none() {
        return Err(format!(
            "`{key}` is not a dotted field path (e.g. numerics.cfl or probes.gauges_x_m[0])"
        ));
    }
    let raw = raw.trim();
    let value = toml::from_str::<toml::Table>(&format!("v = {raw}"))
        .ok()
        .and_then(|mut t| t.remove("v"))
        .unwrap_or_else(|| toml::Value::String(raw.to_string()));
    Ok((key.to_string(), value))
}

/// The file's text and its parsed document: for callers that apply
/// overrides themselves and still want line numbers in errors (pass the
/// text to [`scene_from_value_with_overrides`]).
pub fn load_scene_source(path: &Path) -> Result<(String, toml::Value), InputError> {
    read_source(path)
}

fn read_source(path: &Path) -> Result<(String, toml::Value), InputError> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| InputError::whole_file(path, format!("cannot read scene file: {e}")))?;
    match text.parse::<toml::Table>() {
        Ok(table) => Ok((text, toml::Value::Table(table))),
        Err(e) => {
            let line = e.span().map(|s| locate::line_of_offset(&text, s.start));
            let field = line.and_then(|l| locate::field_at_line(&text, l));
            let message = e.message().trim().replace('\n', "; ");
            Err(InputError::new(
                path,
                line,
                field,
                format!("malformed TOML: {message}"),
            ))
        }
    }
}

/// Set the field at a dotted path (`numerics.cfl`, `probes.pressure[0].x_m`)
/// of a TOML document to `new`; missing tables on the way are created, an
/// array index must name an element that exists. The one implementation of
/// scene overrides: `isph run --set`, study files and the stress task.
pub fn set_path(root: &mut toml::Value, key: &str, new: toml::Value) -> Result<(), String> {
    let segs = locate::parse_path(key).ok_or_else(|| "not a dotted field path".to_string())?;
    let mut cur = root;
    for (k, seg) in segs.iter().enumerate() {
        let last = k + 1 == segs.len();
        let here = locate::format_path(&segs[..k]);
        cur = match seg {
            Seg::Key(name) => {
                let kind = cur.type_str();
                let table = cur
                    .as_table_mut()
                    .ok_or_else(|| format!("`{here}` is a {kind}, not a table"))?;
                if last {
                    table.insert(name.clone(), new);
                    return Ok(());
                }
                let fresh = match segs[k + 1] {
                    Seg::Key(_) => toml::Value::Table(Default::default()),
                    Seg::Index(_) => toml::Value::Array(Vec::new()),
                };
                table.entry(name.clone()).or_insert(fresh)
            }
            Seg::Index(i) => {
                let kind = cur.type_str();
                let array = cur
                    .as_array_mut()
                    .ok_or_else(|| format!("`{here}` is a {kind}, not an array"))?;
                let len = array.len();
                let slot = array
                    .get_mut(*i)
                    .ok_or_else(|| format!("`{here}` has {len} elements; index {i} is outside"))?;
                if last {
                    *slot = new;
                    return Ok(());
                }
                slot
            }
        };
    }
    Ok(())
}

/// [`set_path`] on a document held as a table.
pub fn set_path_in_table(
    table: &mut toml::Table,
    key: &str,
    new: toml::Value,
) -> Result<(), String> {
    let mut root = toml::Value::Table(std::mem::take(table));
    let r = set_path(&mut root, key, new);
    if let toml::Value::Table(t) = root {
        *table = t;
    }
    r
}

/// Whether an override of `key` explains a problem in `field`: one path is
/// a prefix of the other.
fn related(key: &str, field: &str) -> bool {
    let (Some(a), Some(b)) = (locate::parse_path(key), locate::parse_path(field)) else {
        return false;
    };
    let n = a.len().min(b.len());
    a[..n] == b[..n]
}

fn path_of(path: &serde_path_to_error::Path) -> Vec<Seg> {
    use serde_path_to_error::Segment;
    path.iter()
        .filter_map(|s| match s {
            Segment::Seq { index } => Some(Seg::Index(*index)),
            Segment::Map { key } => Some(Seg::Key(key.clone())),
            Segment::Enum { variant } => Some(Seg::Key(variant.clone())),
            Segment::Unknown => None,
        })
        .collect()
}

/// Turn a serde message at `at` into (field, message saying what is allowed).
fn explain(at: &[Seg], message: &str) -> (String, String) {
    let here = locate::format_path(at);
    let quoted = |s: &str| s.split('`').nth(1).map(str::to_string);
    if let Some(rest) = message.strip_prefix("missing field ") {
        let name = quoted(rest).unwrap_or_else(|| rest.to_string());
        let mut path = at.to_vec();
        path.push(Seg::Key(name.clone()));
        let table = if here.is_empty() {
            "the top level".to_string()
        } else {
            format!("[{here}]")
        };
        return (
            locate::format_path(&path),
            format!("required field is missing; add `{name} = ...` to {table}"),
        );
    }
    if message.starts_with("unknown field") {
        let allowed = message
            .split_once(", expected ")
            .map(|(_, a)| a.trim_start_matches("one of ").to_string())
            .unwrap_or_else(|| "none here".to_string());
        return (
            here,
            format!("unknown field (misspelt?); allowed here: {allowed}"),
        );
    }
    if message.starts_with("unknown variant") {
        let found = quoted(message).unwrap_or_default();
        let allowed = message
            .split_once(", expected ")
            .map(|(_, a)| a.trim_start_matches("one of ").to_string())
            .unwrap_or_default();
        return (
            here,
            format!("unknown value \"{found}\"; allowed: {allowed}"),
        );
    }
    if let Some(rest) = message.strip_prefix("invalid type: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return (
                here,
                format!(
                    "wrong type: found {found}; allowed: {}",
                    plain_type(expected)
                ),
            );
        }
    }
    if let Some(rest) = message.strip_prefix("invalid value: ") {
        if let Some((found, expected)) = rest.split_once(", expected ") {
            return (
                here,
                format!("found {found}; allowed: {}", plain_type(expected)),
            );
        }
    }
    (here, message.to_string())
}

/// serde's names of expected types in the words of a scene file.
fn plain_type(expected: &str) -> String {
    match expected.trim() {
        "f64" | "f32" => "a number".into(),
        "usize" | "u64" | "u32" => "a whole number >= 0".into(),
        "a boolean" => "true or false".into(),
        "a string" => "a quoted string".into(),
        "a sequence" => "an array [ ... ]".into(),
        other if other.starts_with("struct ") => "a table".into(),
        other if other.starts_with("a sequence") => "an array [ ... ]".into(),
        other => other.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::path::PathBuf;

    const GOOD: &str = r#"name = "t"
end_time_s = 1.0

[tank]
length_m = 0.584
height_m = 0.3

[column]
width_m = 0.146
height_m = 0.292

[probes]
gauges_x_m = [0.3]

[numerics]
cfl = 0.2
"#;

    /// A scene file in a fresh temp folder.
    fn scene_file(name: &str, text: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("isph-io-scene-{}-{name}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join(format!("{name}.toml"));
        std::fs::write(&path, text).unwrap();
        path
    }

    fn error_of(name: &str, text: &str) -> (PathBuf, InputError) {
        let path = scene_file(name, text);
        let err = load_scene(&path).unwrap_err();
        (path, err)
    }

    fn assert_names(err: &InputError, path: &Path, line: usize, field: &str, words: &[&str]) {
        let shown = err.to_string();
        let prefix = format!("{}:{line}: field `{field}`: ", path.display());
        assert!(
            shown.starts_with(&prefix),
            "expected `{prefix}...`, got: {shown}"
        );
        for w in words {
            assert!(shown.contains(w), "expected {w:?} in: {shown}");
        }
    }

    #[test]
    fn good_scene_loads() {
        let path = scene_file("good", GOOD);
        let scene = load_scene(&path).unwrap();
        assert_eq!(scene.name, "t");
        assert_eq!(scene.probes.gauges_x_m, vec![0.3]);
    }

    #[test]
    fn every_shipped_scene_loads() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../studies/scenes");
        let mut n = 0;
        for rel in isph_harness::testing::walk(&dir) {
            let path = dir.join(rel);
            if path.extension().is_some_and(|e| e == "toml") {
                load_scene(&path).unwrap_or_else(|e| panic!("{e}"));
                n += 1;
            }
        }
        assert!(n >= 8, "found only {n} scenes in {}", dir.display());
    }

    #[test]
    fn unknown_field_names_line_field_and_the_allowed_ones() {
        let (p, e) = error_of("unknown", &GOOD.replace("cfl = 0.2", "cfll = 0.2"));
        assert_names(
            &e,
            &p,
            16,
            "numerics.cfll",
            &["unknown field", "`cfl`", "`h_over_dr`"],
        );
    }

    #[test]
    fn unknown_table_is_caught() {
        let (p, e) = error_of("table", &format!("{GOOD}\n[numerix]\ncfl = 0.3\n"));
        assert_names(&e, &p, 18, "numerix", &["unknown field", "`numerics`"]);
    }

    #[test]
    fn wrong_type_says_what_type_is_allowed() {
        let (p, e) = error_of("type", &GOOD.replace("cfl = 0.2", "cfl = \"fast\""));
        assert_names(
            &e,
            &p,
            16,
            "numerics.cfl",
            &["wrong type", "\"fast\"", "a number"],
        );
        let (p, e) = error_of("type2", &GOOD.replace("[0.3]", "[0.3, true]"));
        assert_names(
            &e,
            &p,
            13,
            "probes.gauges_x_m[1]",
            &["wrong type", "a number"],
        );
    }

    #[test]
    fn missing_required_field_points_at_its_table() {
        let (p, e) = error_of("missing", &GOOD.replace("height_m = 0.3\n", ""));
        assert_names(
            &e,
            &p,
            4,
            "tank.height_m",
            &["required field is missing", "[tank]"],
        );
        let (p, e) = error_of("missing_top", &GOOD.replace("end_time_s = 1.0\n", ""));
        let shown = e.to_string();
        assert!(
            shown.starts_with(&format!("{}: field `end_time_s`", p.display())),
            "{shown}"
        );
    }

    #[test]
    fn validate_failures_name_their_line() {
        let (p, e) = error_of("cfl", &GOOD.replace("cfl = 0.2", "cfl = 1.5"));
        assert_names(
            &e,
            &p,
            16,
            "numerics.cfl",
            &["is 1.5", "allowed: 0 < cfl <= 1"],
        );
        let (p, e) = error_of("gauge", &GOOD.replace("[0.3]", "[0.9]"));
        assert_names(
            &e,
            &p,
            13,
            "probes.gauges_x_m[0]",
            &["0.9", "inside the tank"],
        );
    }

    #[test]
    fn several_validate_failures_are_all_reported() {
        let text = GOOD
            .replace("cfl = 0.2", "cfl = 1.5")
            .replace("end_time_s = 1.0", "end_time_s = -1.0");
        let (p, e) = error_of("several", &text);
        let lines = e.lines();
        assert!(lines
            .iter()
            .any(|l| l.starts_with(&format!("{}:2: field `end_time_s`", p.display()))));
        assert!(lines
            .iter()
            .any(|l| l.starts_with(&format!("{}:16: field `numerics.cfl`", p.display()))));
    }

    #[test]
    fn unknown_enum_value_lists_the_allowed_ones() {
        let (p, e) = error_of("enum", &format!("{GOOD}\n[gate]\nkind = \"lifed\"\n"));
        assert_names(
            &e,
            &p,
            19,
            "gate.kind",
            &["\"lifed\"", "`lifted`", "`instant`"],
        );
    }

    #[test]
    fn malformed_toml_gives_the_line() {
        let (p, e) = error_of("malformed", &GOOD.replace("cfl = 0.2", "cfl = 0.2.3"));
        assert_names(&e, &p, 16, "numerics.cfl", &["malformed TOML"]);
        let (p, e) = error_of("malformed2", &GOOD.replace("[column]", "[column"));
        let shown = e.to_string();
        assert!(
            shown.starts_with(&format!("{}:8: ", p.display())),
            "{shown}"
        );
        assert!(shown.contains("malformed TOML"), "{shown}");
    }

    #[test]
    fn unreadable_file_is_named() {
        let path = std::env::temp_dir().join("isph-io-no-such-dir/none.toml");
        let e = load_scene(&path).unwrap_err();
        let shown = e.to_string();
        assert!(shown.starts_with(&path.display().to_string()), "{shown}");
        assert!(shown.contains("cannot read scene file"), "{shown}");
    }

    #[test]
    fn overrides_set_values_and_create_tables() {
        let path = scene_file("ovr", GOOD);
        let sets = vec![
            parse_override("numerics.cfl=0.3").unwrap(),
            parse_override("probes.gauges_x_m = [0.2, 0.4]").unwrap(),
            parse_override("fluid.gravity_m_s2=9.0").unwrap(),
            parse_override("gate.kind=instant").unwrap(),
        ];
        let scene = load_scene_with_overrides(&path, &sets).unwrap();
        assert_eq!(scene.numerics.cfl, Some(0.3));
        assert_eq!(scene.probes.gauges_x_m, vec![0.2, 0.4]);
        assert_eq!(scene.fluid.gravity_m_s2, 9.0);
        assert_eq!(scene.gate.kind, isph_solver::scene::GateKind::Instant);

        let mut v = load_scene_value(&path).unwrap();
        apply_overrides(
            &mut v,
            &[parse_override("probes.gauges_x_m[0]=0.25").unwrap()],
        )
        .unwrap();
        let scene = scene_from_value(&path, None, v).unwrap();
        assert_eq!(scene.probes.gauges_x_m, vec![0.25]);
    }

    #[test]
    fn set_path_creates_tables_indexes_arrays_and_refuses_the_rest() {
        let mut t: toml::Table =
            toml::from_str("name = \"x\"\n[tank]\nlength_m = 1.0\n[probes]\ng = [1.0, 2.0]")
                .unwrap();
        set_path_in_table(&mut t, "numerics.cfl", toml::Value::Float(0.1)).unwrap();
        assert_eq!(t["numerics"]["cfl"].as_float(), Some(0.1));
        set_path_in_table(&mut t, "probes.g[1]", toml::Value::Float(3.0)).unwrap();
        assert_eq!(t["probes"]["g"][1].as_float(), Some(3.0));
        let e = set_path_in_table(&mut t, "name.x", toml::Value::Float(0.1)).unwrap_err();
        assert!(e.contains("is a string, not a table"), "{e}");
        assert!(set_path_in_table(&mut t, "probes.g[2]", toml::Value::Float(0.1)).is_err());
        assert!(set_path_in_table(&mut t, "a..b", toml::Value::Float(0.1)).is_err());
        assert_eq!(
            t["name"].as_str(),
            Some("x"),
            "a failed set leaves the rest"
        );
    }

    #[test]
    fn bad_override_names_the_override() {
        let path = scene_file("badovr", GOOD);
        for (set, field) in [
            ("numerics.cfll=0.3", "numerics.cfll"),
            ("numerix.cfl=0.3", "numerix"),
            ("numerics.cfl=2.0", "numerics.cfl"),
            ("numerics.cfl=fast", "numerics.cfl"),
        ] {
            let e = load_scene_with_overrides(&path, &[parse_override(set).unwrap()]).unwrap_err();
            let shown = e.to_string();
            let key = set.split('=').next().unwrap();
            assert!(
                shown.starts_with(&format!("{}: field `{field}`", path.display())),
                "{set}: {shown}"
            );
            assert!(
                shown.contains(&format!("override `{key} = ")),
                "{set}: {shown}"
            );
        }
        // Through a value that is not a table, or past the end of an array.
        for set in ["numerics.cfl.x=1", "probes.gauges_x_m[3]=0.1", "name[0]=1"] {
            let e = load_scene_with_overrides(&path, &[parse_override(set).unwrap()]).unwrap_err();
            let shown = e.to_string();
            assert!(shown.contains("cannot apply override"), "{set}: {shown}");
            assert!(
                shown.starts_with(&path.display().to_string()),
                "{set}: {shown}"
            );
        }
        assert!(parse_override("numerics.cfl").is_err());
        assert!(parse_override("=3").is_err());
        assert!(parse_override("a..b=3").is_err());
    }
}
