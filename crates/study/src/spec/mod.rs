//! Study files (TOML): the grid of experiments x spacings x kernels x
//! override sweeps, the probes scored and the reference series of each.
//! Everything is checked here, before any case runs; every error names the
//! file, the line and the field. `parse.rs` reads a file, one function per
//! section; this file holds what a study is.

mod parse;
#[cfg(test)]
mod tests;

use crate::error::{line_of, StudyError, StudyErrors};
pub use isph_harness::reference::{RefTable, TimeUnit, ValueUnit, Window};
use isph_solver::{KernelKind, Scene};
use serde::Deserialize;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use toml::Spanned;

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStudy {
    name: String,
    #[serde(default)]
    description: String,
    spacings_m: Spanned<Vec<f64>>,
    #[serde(default)]
    quick_spacings_m: Option<Spanned<Vec<f64>>>,
    kernels: Vec<Spanned<String>>,
    #[serde(default)]
    end_time_s: Option<toml::Value>,
    #[serde(default)]
    paper_tables: Option<String>,
    #[serde(default)]
    overrides: BTreeMap<Spanned<String>, Spanned<Vec<toml::Value>>>,
    #[serde(default)]
    convergence: ConvergenceSettings,
    #[serde(default)]
    report: BTreeMap<String, String>,
    #[serde(rename = "experiment")]
    experiments: Spanned<Vec<RawExperiment>>,
}

/// How convergence is judged.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct ConvergenceSettings {
    /// |GCI_23 / (r^p GCI_12) - 1| below this counts as asymptotic.
    #[serde(default = "d_asym")]
    pub asymptotic_tolerance: f64,
    /// Observed orders outside [lo, hi] are not taken as asymptotic.
    #[serde(default = "d_band")]
    pub order_band: [f64; 2],
}
fn d_band() -> [f64; 2] {
    [0.5, 3.0]
}
fn d_asym() -> f64 {
    0.1
}
impl Default for ConvergenceSettings {
    fn default() -> Self {
        ConvergenceSettings {
            asymptotic_tolerance: d_asym(),
            order_band: d_band(),
        }
    }
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawExperiment {
    key: Spanned<String>,
    title: String,
    scene: Spanned<String>,
    #[serde(default)]
    end_time_s: Option<toml::Value>,
    #[serde(default)]
    overrides: BTreeMap<Spanned<String>, Spanned<toml::Value>>,
    #[serde(default)]
    paper: PaperLinks,
    #[serde(rename = "probe", default)]
    probes: Vec<RawProbe>,
    /// This experiment's spacings, instead of the study's.
    #[serde(default)]
    spacings_m: Option<Vec<f64>>,
    #[serde(default)]
    quick_spacings_m: Option<Vec<f64>>,
    /// An exact solution to verify against (`crate::verification`).
    #[serde(default)]
    exact: Option<crate::verification::Exact>,
}

/// Where the paper's numbers for an experiment are in paper_tables.json.
#[derive(Clone, Debug, Default, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PaperLinks {
    /// Key of the error table (e.g. "table1_experiment1_koshizuka_oka").
    pub table: Option<String>,
    /// Key of the table of kernels (e.g. "table4_...").
    pub kernel_table: Option<String>,
    /// Spacing of the kernel table (m).
    pub kernel_spacing_m: Option<f64>,
    /// Key inside table 3 (CPU seconds).
    pub cpu: Option<String>,
    /// Paper figure numbers, for captions.
    #[serde(default)]
    pub figures: BTreeMap<String, String>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProbe {
    name: Spanned<String>,
    label: String,
    #[serde(default)]
    paper_row: Option<String>,
    #[serde(default)]
    no_reference: Option<String>,
    #[serde(rename = "reference", default)]
    references: Vec<RawReference>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawReference {
    name: String,
    file: Spanned<String>,
    time_column: Spanned<String>,
    value_column: Spanned<String>,
    time_unit: Spanned<String>,
    value_unit: Spanned<String>,
    role: Spanned<String>,
    #[serde(default)]
    window: Window,
    #[serde(default)]
    note: String,
    #[serde(default)]
    pressure: Option<Spanned<PressureSpec>>,
}

/// How a pressure reference is scored (`pressure = { ... }` of a reference
/// whose value unit is a pressure), times in the reference's time unit.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct PressureSpec {
    /// Impact arrival: the first time the signal exceeds this fraction of
    /// rho g H (H the column height).
    pub arrival_fraction: f64,
    /// The first peak: the largest value within this time after the arrival.
    pub peak_window: f64,
    /// Width of the centred moving average applied to model and reference.
    pub filter_width: f64,
    /// [start, end] of the post-impact window whose mean is reported.
    pub plateau: [f64; 2],
    /// Why these values (printed in the report).
    #[serde(default)]
    pub why: String,
}

impl PressureSpec {
    /// The settings in the reference's units.
    pub fn settings(&self, unit: ValueUnit, scene: &Scene) -> crate::pressure::PressureSettings {
        let rho_g_h = scene.fluid.density_kg_m3 * scene.fluid.gravity_m_s2 * scene.column.height_m;
        crate::pressure::PressureSettings {
            arrival_threshold: self.arrival_fraction * rho_g_h * unit.factor(scene),
            peak_window: self.peak_window,
            filter_width: self.filter_width,
            plateau: self.plateau,
        }
    }
}

/// What a reference is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Role {
    /// The reference of the paper-layout tables.
    Primary,
    /// Scored too, reported beside the primary.
    Secondary,
    /// Another model's result: plotted only, never an error reference.
    Peer,
}

impl Role {
    pub fn name(self) -> &'static str {
        match self {
            Role::Primary => "primary",
            Role::Secondary => "secondary",
            Role::Peer => "peer",
        }
    }
}

/// A reference series, loaded and checked.
#[derive(Clone, Debug, PartialEq)]
pub struct Reference {
    pub name: String,
    pub file: PathBuf,
    /// File name relative to the study's root, for reports.
    pub display_file: String,
    pub time_column: String,
    pub value_column: String,
    pub time_unit: TimeUnit,
    pub value_unit: ValueUnit,
    pub role: Role,
    pub window: Window,
    pub note: String,
    /// How a pressure reference is scored (pressure units only).
    pub pressure: Option<PressureSpec>,
    pub comments: Vec<String>,
    pub t: Vec<f64>,
    pub v: Vec<f64>,
}

impl Reference {
    /// Whether the point at reference time `t` is fixed by the initial
    /// condition (`TimeUnit::fixed_by_initial_condition`).
    pub fn fixed_by_initial_condition(&self, t: f64, scene: &Scene) -> bool {
        self.time_unit.fixed_by_initial_condition(t, scene)
    }

    /// Whether (t, v) is inside the declared window (tank length, L).
    fn in_window(&self, t: f64, v: f64, scene: &Scene) -> bool {
        self.window.contains_for(t, v, self.value_unit, scene)
    }

    /// Reference points inside the valid window for a scene, less the
    /// points fixed by the initial condition: the points scored.
    pub fn window_points(&self, scene: &Scene) -> (Vec<f64>, Vec<f64>) {
        self.t
            .iter()
            .zip(&self.v)
            .filter(|(t, v)| {
                self.window
                    .scores(**t, **v, self.time_unit, self.value_unit, scene)
            })
            .map(|(t, v)| (*t, *v))
            .unzip()
    }

    /// The points inside the window that the initial-condition rule leaves
    /// out, as (t, v).
    pub fn initial_condition_points(&self, scene: &Scene) -> Vec<(f64, f64)> {
        self.t
            .iter()
            .zip(&self.v)
            .filter(|(t, v)| {
                self.in_window(**t, **v, scene) && self.fixed_by_initial_condition(**t, scene)
            })
            .map(|(t, v)| (*t, *v))
            .collect()
    }
}

/// `end_time_s` of a study or an experiment: seconds, or "auto".
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum EndTime {
    Seconds(f64),
    /// Stop at the end of the last reference window (see
    /// `Experiment::end_time_s`).
    Auto,
}

impl EndTime {
    const ALLOWED: &'static str = "allowed: a time in seconds > 0, or \"auto\" (stop at the end of the last reference window)";
    fn parse(v: &toml::Value) -> Result<EndTime, String> {
        let t = match v {
            toml::Value::String(s) if s == "auto" => return Ok(EndTime::Auto),
            toml::Value::Float(f) => *f,
            toml::Value::Integer(i) => *i as f64,
            other => return Err(format!("is {other}; {}", Self::ALLOWED)),
        };
        if t.is_finite() && t > 0.0 {
            Ok(EndTime::Seconds(t))
        } else {
            Err(format!("is {t}; {}", Self::ALLOWED))
        }
    }
}

impl Experiment {
    /// The simulated end time of a case of this experiment whose scene (after
    /// sweeps) is `scene`: the experiment's `end_time_s`, else the study's,
    /// else the scene's. "auto" is the latest valid point of any scored
    /// reference, in simulated time (less the scene's time shift), plus one
    /// probe sample interval so that the point is bracketed by samples,
    /// capped at the scene's end time; None if no scored reference has a
    /// point in its window.
    pub fn end_time_s(&self, study: &Study, scene: &Scene) -> Option<f64> {
        match self.end_time_s.or(study.end_time_s) {
            None => Some(scene.end_time_s),
            Some(EndTime::Seconds(t)) => Some(t),
            Some(EndTime::Auto) => {
                let last = self
                    .probes
                    .iter()
                    .filter_map(|p| p.window_end(scene))
                    .fold(None, |acc: Option<f64>, x| {
                        Some(acc.map_or(x, |a| a.max(x)))
                    })?;
                let end = last - scene.numerics.time_shift_s + scene.probes.sample_interval_s;
                Some(end.min(scene.end_time_s))
            }
        }
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct ProbeSpec {
    pub name: String,
    pub label: String,
    pub paper_row: Option<String>,
    /// Note printed where no reference exists.
    pub no_reference: Option<String>,
    pub references: Vec<Reference>,
}

impl ProbeSpec {
    pub fn primary(&self) -> Option<&Reference> {
        self.references.iter().find(|r| r.role == Role::Primary)
    }
    pub fn scored(&self) -> impl Iterator<Item = &Reference> {
        self.references.iter().filter(|r| r.role != Role::Peer)
    }
    /// Why the probe has no reference, for reports.
    pub fn no_reference_text(&self) -> &str {
        (self.no_reference.as_deref()).unwrap_or("no published reference")
    }

    /// End of the window in which the probe is scored, and compared with
    /// itself: the latest valid reference time (s) of its scored
    /// references; None without one.
    pub fn window_end(&self, scene: &Scene) -> Option<f64> {
        self.scored()
            .filter_map(|r| {
                let (t, _) = r.window_points(scene);
                t.last().map(|x| x / r.time_unit.factor(scene))
            })
            .fold(None, |acc: Option<f64>, x| {
                Some(acc.map_or(x, |a| a.max(x)))
            })
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Experiment {
    pub key: String,
    pub title: String,
    pub scene_file: PathBuf,
    pub display_scene: String,
    /// Scene as a TOML table after the experiment's fixed overrides.
    pub base: toml::Table,
    /// The same, as a scene (no sweep applied).
    pub scene: Scene,
    pub end_time_s: Option<EndTime>,
    pub fixed_overrides: Vec<(String, toml::Value)>,
    pub paper: PaperLinks,
    pub probes: Vec<ProbeSpec>,
    /// Spacings of this experiment when it has its own (else the study's).
    pub spacings_m: Option<Vec<f64>>,
    pub quick_spacings_m: Option<Vec<f64>>,
    /// The exact solution its cases are verified against, if any.
    pub exact: Option<crate::verification::Exact>,
}

#[derive(Clone, Debug, PartialEq)]
pub struct Study {
    pub name: String,
    pub description: String,
    pub file: PathBuf,
    /// Folder that relative paths in reports are given against.
    pub root: PathBuf,
    pub spacings_m: Vec<f64>,
    pub quick_spacings_m: Vec<f64>,
    pub kernels: Vec<KernelKind>,
    pub end_time_s: Option<EndTime>,
    pub paper_tables: Option<PathBuf>,
    /// Sweeps: dotted scene key and its values (cartesian product).
    pub sweeps: Vec<(String, Vec<toml::Value>)>,
    pub convergence: ConvergenceSettings,
    /// `[report]`: sentences of this study's report about its paper, by the
    /// section they belong to (`convergence`); `{paper:a.b}` is replaced by
    /// that value of `paper_tables`.
    pub report_text: BTreeMap<String, String>,
    pub experiments: Vec<Experiment>,
}

pub use isph_io::scene_file::set_path_in_table as set_dotted;

/// A scene from a TOML table, with every problem as text.
pub fn scene_from_table(table: &toml::Table) -> Result<Scene, String> {
    let scene: Scene = toml::Value::Table(table.clone())
        .try_into()
        .map_err(|e: toml::de::Error| e.message().to_string())?;
    scene.validate().map_err(|errs| {
        errs.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    })?;
    Ok(scene)
}
