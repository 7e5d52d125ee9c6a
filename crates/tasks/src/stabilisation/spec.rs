//! The study file `studies/stabilisation.toml`: variants and cases.

use isph_harness::case_file::{CaseFile, PerPlan};
use isph_harness::error::InputError;
use serde::Deserialize;
use std::path::Path;

// ---------------------------------------------------------------------------
// The study file.

/// `studies/stabilisation.toml`.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StudySpec {
    pub name: String,
    pub description: String,
    #[serde(rename = "variant")]
    pub variants: Vec<VariantSpec>,
    #[serde(rename = "case")]
    pub cases: Vec<CaseSpec>,
}

/// A named list of scene overrides; the first variant is the baseline.
#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VariantSpec {
    pub name: String,
    #[serde(default)]
    pub overrides: Vec<String>,
}

#[derive(Clone, Copy, Debug, Deserialize, PartialEq, Eq)]
#[serde(rename_all = "snake_case")]
pub enum CaseKind {
    StillWater,
    DamBreak,
}

#[derive(Clone, Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct CaseSpec {
    pub key: String,
    pub kind: CaseKind,
    pub title: String,
    /// Scene file, relative to the study file.
    pub scene: String,
    /// `[..]` or `{ full = [..], quick = [..] }` (`PerPlan`), as every
    /// case file writes a value of the full and the quick plan.
    pub spacings_m: PerPlan<Vec<f64>>,
    pub end_time_s: PerPlan<f64>,
    /// Overrides of every variant of this case (before the variant's own).
    #[serde(default)]
    pub overrides: Vec<String>,
    /// Snapshots every this many seconds (still water).
    pub snapshot_interval_s: Option<f64>,
    /// Still water: "after settling" is t >= settle_s; drift windows.
    pub settle_s: Option<f64>,
    pub window_s: Option<PerPlan<f64>>,
    /// Dam break: snapshot times at which the connected body is measured.
    #[serde(default)]
    pub connected_at_s: Vec<f64>,
    /// Dam break: front reference CSV (T in sqrt(L/2g), Z in L), relative
    /// to the study file.
    pub front_reference: Option<String>,
    /// Dam break: probe whose noise is measured, and from when.
    pub pressure_sensor: Option<String>,
    pub noise_after_s: Option<f64>,
}

impl CaseSpec {
    pub(super) fn spacings(&self, quick: bool) -> Vec<f64> {
        self.spacings_m.get(quick).clone()
    }
    pub(super) fn end(&self, quick: bool) -> f64 {
        *self.end_time_s.get(quick)
    }
    pub(super) fn window(&self, quick: bool) -> f64 {
        self.window_s.as_ref().map_or(1.0, |w| *w.get(quick))
    }
    pub(super) fn settle(&self) -> f64 {
        self.settle_s.unwrap_or(0.5)
    }
}

/// Read and check the study file `rel` of the repository `root` with the
/// case-file reader the stress, bench and study files share; every problem
/// is named, each with the file, the field and what is allowed.
pub fn load_spec(root: &Path, rel: &str) -> Result<StudySpec, String> {
    let file = CaseFile::new(root, rel);
    let spec: StudySpec = file.read().map_err(|e| e.to_string())?;
    let mut errs: Vec<InputError> = Vec::new();
    let mut check = |r: Result<(), InputError>| {
        if let Err(e) = r {
            errs.push(e);
        }
    };
    if spec.variants.is_empty() {
        check(Err(file.err(
            "variant",
            "is missing; allowed: one or more [[variant]], the first the baseline",
        )));
    }
    if spec.cases.is_empty() {
        check(Err(
            file.err("case", "is missing; allowed: one or more [[case]]")
        ));
    }
    let overrides = |field: &str, list: &[String]| -> Result<(), InputError> {
        file.overrides(field, list)?;
        for (k, o) in list.iter().enumerate() {
            isph_io::parse_override(o).map_err(|m| file.err(&format!("{field}[{k}]"), m))?;
        }
        Ok(())
    };
    let mut names = std::collections::HashSet::new();
    for (k, v) in spec.variants.iter().enumerate() {
        let f = |x: &str| format!("variant[{k}].{x}");
        if !names.insert(v.name.as_str()) {
            check(Err(
                file.err(&f("name"), format!("`{}` is listed twice", v.name))
            ));
        }
        if v.name.is_empty() || v.name.contains(',') || v.name.contains('|') {
            check(Err(file.err(
                &f("name"),
                format!("is `{}`; allowed: a non-empty name without ',' or '|' (it names table rows and CSV cells)", v.name),
            )));
        }
        check(overrides(&f("overrides"), &v.overrides));
    }
    let mut keys = std::collections::HashSet::new();
    for (k, c) in spec.cases.iter().enumerate() {
        let f = |x: &str| format!("case[{k}].{x}");
        if !keys.insert(c.key.as_str()) {
            check(Err(
                file.err(&f("key"), format!("`{}` is listed twice", c.key))
            ));
        }
        check(file.scene(&f("scene"), &c.scene).map(drop));
        // Each value written checked once: a value of both plans is one
        // field, a { full, quick } one two.
        for (suffix, list) in c.spacings_m.each() {
            let sf = f(&format!("spacings_m{suffix}"));
            check(file.list(&sf, list, |x, v| file.spacing(x, v)).map(drop));
        }
        for (suffix, &end) in c.end_time_s.each() {
            check(
                file.positive(&f(&format!("end_time_s{suffix}")), end)
                    .map(drop),
            );
        }
        for (suffix, &w) in c.window_s.iter().flat_map(PerPlan::each) {
            check(file.positive(&f(&format!("window_s{suffix}")), w).map(drop));
        }
        check(overrides(&f("overrides"), &c.overrides));
        match c.kind {
            CaseKind::StillWater => check(match c.snapshot_interval_s {
                Some(v) => file.positive(&f("snapshot_interval_s"), v).map(drop),
                None => Err(file.err(
                    &f("snapshot_interval_s"),
                    "is missing; allowed: a time > 0 in s (a still_water case's speeds and disorder are measured on snapshots)",
                )),
            }),
            CaseKind::DamBreak => {
                if c.connected_at_s.is_empty() {
                    check(Err(file.err(&f("connected_at_s"), "is missing; allowed: snapshot times of the scene (a dam_break case measures its connected body there)")));
                }
                match &c.front_reference {
                    Some(r) => check(file.existing_file(&f("front_reference"), r, "reference CSV").map(drop)),
                    None => check(Err(file.err(&f("front_reference"), "is missing; allowed: a front CSV, relative to this file"))),
                }
                if c.pressure_sensor.is_none() {
                    check(Err(file.err(&f("pressure_sensor"), "is missing; allowed: a pressure probe's column name")));
                }
            }
        }
    }
    if errs.is_empty() {
        Ok(spec)
    } else {
        let lines: Vec<String> = errs.iter().map(|e| e.to_string()).collect();
        Err(lines.join("\n"))
    }
}
