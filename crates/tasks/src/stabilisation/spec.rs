//! The study file `studies/stabilisation.toml`: variants and cases.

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
    pub spacings_m: Vec<f64>,
    pub quick_spacings_m: Option<Vec<f64>>,
    pub end_time_s: f64,
    pub quick_end_time_s: Option<f64>,
    /// Overrides of every variant of this case (before the variant's own).
    #[serde(default)]
    pub overrides: Vec<String>,
    /// Snapshots every this many seconds (still water).
    pub snapshot_interval_s: Option<f64>,
    /// Still water: "after settling" is t >= settle_s; drift windows.
    pub settle_s: Option<f64>,
    pub window_s: Option<f64>,
    pub quick_window_s: Option<f64>,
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
        match (&self.quick_spacings_m, quick) {
            (Some(q), true) => q.clone(),
            _ => self.spacings_m.clone(),
        }
    }
    pub(super) fn end(&self, quick: bool) -> f64 {
        if quick {
            self.quick_end_time_s.unwrap_or(self.end_time_s)
        } else {
            self.end_time_s
        }
    }
    pub(super) fn window(&self, quick: bool) -> f64 {
        let full = self.window_s.unwrap_or(1.0);
        if quick {
            self.quick_window_s.unwrap_or(full)
        } else {
            full
        }
    }
    pub(super) fn settle(&self) -> f64 {
        self.settle_s.unwrap_or(0.5)
    }
}

/// Read and check a study file (every problem named, with the file).
pub fn load_spec(path: &Path) -> Result<StudySpec, String> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| format!("cannot read {}: {e}", path.display()))?;
    let spec: StudySpec = toml::from_str(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut errs = Vec::new();
    if spec.variants.is_empty() {
        errs.push("no [[variant]]: the first variant is the baseline".to_string());
    }
    if spec.cases.is_empty() {
        errs.push("no [[case]]".to_string());
    }
    let mut names = std::collections::HashSet::new();
    for v in &spec.variants {
        if !names.insert(v.name.as_str()) {
            errs.push(format!("variant `{}` is listed twice", v.name));
        }
        if v.name.is_empty() || v.name.contains(',') || v.name.contains('|') {
            errs.push(format!(
                "variant name `{}`: empty, or with ',' or '|' (it names table rows and CSV cells)",
                v.name
            ));
        }
        for o in &v.overrides {
            if let Err(e) = isph_io::parse_override(o) {
                errs.push(format!("variant `{}`: {e}", v.name));
            }
        }
    }
    let mut keys = std::collections::HashSet::new();
    for c in &spec.cases {
        let at = format!("case `{}`", c.key);
        if !keys.insert(c.key.as_str()) {
            errs.push(format!("{at} is listed twice"));
        }
        for (what, list) in [
            ("spacings_m", Some(&c.spacings_m)),
            ("quick_spacings_m", c.quick_spacings_m.as_ref()),
        ] {
            if let Some(l) = list {
                if l.is_empty() || l.iter().any(|d| !(d.is_finite() && *d > 0.0)) {
                    errs.push(format!("{at}: {what} must be positive spacings, got {l:?}"));
                }
            }
        }
        for (what, v) in [
            ("end_time_s", Some(c.end_time_s)),
            ("quick_end_time_s", c.quick_end_time_s),
        ] {
            if let Some(v) = v {
                if !(v.is_finite() && v > 0.0) {
                    errs.push(format!("{at}: {what} must be positive, got {v}"));
                }
            }
        }
        for o in &c.overrides {
            if let Err(e) = isph_io::parse_override(o) {
                errs.push(format!("{at}: {e}"));
            }
        }
        match c.kind {
            CaseKind::StillWater => {
                if !c.snapshot_interval_s.is_some_and(|v| v > 0.0) {
                    errs.push(format!(
                        "{at}: a still_water case needs snapshot_interval_s > 0 (speeds and disorder are measured on snapshots)"
                    ));
                }
            }
            CaseKind::DamBreak => {
                if c.connected_at_s.is_empty() {
                    errs.push(format!("{at}: a dam_break case needs connected_at_s"));
                }
                if c.front_reference.is_none() {
                    errs.push(format!("{at}: a dam_break case needs front_reference"));
                }
                if c.pressure_sensor.is_none() {
                    errs.push(format!("{at}: a dam_break case needs pressure_sensor"));
                }
            }
        }
    }
    if errs.is_empty() {
        Ok(spec)
    } else {
        Err(format!("{}:\n  {}", path.display(), errs.join("\n  ")))
    }
}
