//! Study files (TOML): the grid of experiments x spacings x kernels x
//! override sweeps, the probes scored and the reference series of each.
//! Everything is checked here, before any case runs; every error names the
//! file, the line and the field.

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
    /// condition: at or before the model's t = 0 (the reference time in s
    /// at most the scene's time shift), the model's value is its initial
    /// state, which matches such a point by construction, not a prediction.
    pub fn fixed_by_initial_condition(&self, t: f64, scene: &Scene) -> bool {
        t / self.time_unit.factor(scene) <= scene.numerics.time_shift_s + 1e-12
    }

    /// Whether (t, v) is inside the declared window (tank length, L).
    fn in_window(&self, t: f64, v: f64, scene: &Scene) -> bool {
        let wall = scene.tank.length_m * self.value_unit.factor(scene);
        self.window.contains(t, v, wall)
    }

    /// Reference points inside the valid window for a scene, less the
    /// points fixed by the initial condition: the points scored.
    pub fn window_points(&self, scene: &Scene) -> (Vec<f64>, Vec<f64>) {
        self.t
            .iter()
            .zip(&self.v)
            .filter(|(t, v)| {
                self.in_window(**t, **v, scene) && !self.fixed_by_initial_condition(**t, scene)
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
                    .filter_map(|p| crate::analysis::self_window_end(p, scene))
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

fn toml_error(file: &Path, text: &str, e: &toml::de::Error) -> StudyError {
    let line = e.span().map(|s| line_of(text, s.start));
    let err = StudyError::new(file, e.message().trim().to_string()).with_line(line);
    // A value of the wrong type: name the key on that line too.
    match line.and_then(|l| isph_io::locate::field_at_line(text, l)) {
        Some(field) => err.field(field),
        None => err,
    }
}

fn rel_display(root: &Path, p: &Path) -> String {
    let canon = |p: &Path| p.canonicalize().unwrap_or_else(|_| p.to_path_buf());
    let (r, q) = (canon(root), canon(p));
    q.strip_prefix(&r)
        .map(|x| x.display().to_string())
        .unwrap_or_else(|_| p.display().to_string())
}

impl Study {
    /// The study file relative to the root, for reports.
    pub fn display_path(&self) -> String {
        rel_display(&self.root, &self.file)
    }

    /// Read and check a study file; `root` is the folder reports name paths
    /// against (the repository).
    pub fn load(file: &Path, root: &Path) -> Result<Study, StudyErrors> {
        let text = std::fs::read_to_string(file)
            .map_err(|e| StudyError::new(file, format!("cannot read study file: {e}")))?;
        Study::parse(file, &text, root)
    }

    pub fn parse(file: &Path, text: &str, root: &Path) -> Result<Study, StudyErrors> {
        let raw: RawStudy = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        let dir = file.parent().unwrap_or(Path::new(".")).to_path_buf();
        let mut errs = Vec::new();
        let at = |span: std::ops::Range<usize>| line_of(text, span.start);
        let err = |span: std::ops::Range<usize>, field: &str, msg: String| {
            StudyError::new(file, msg).at_line(at(span)).field(field)
        };

        if raw.name.trim().is_empty()
            || !raw
                .name
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '-')
        {
            errs.push(
                StudyError::new(
                    file,
                    format!("is '{}'; allowed: letters, digits, '_' and '-'", raw.name),
                )
                .field("name"),
            );
        }
        let check_spacings = |v: &Spanned<Vec<f64>>, field: &str, errs: &mut Vec<StudyError>| {
            if v.get_ref().is_empty() {
                errs.push(err(
                    v.span(),
                    field,
                    "is empty; allowed: at least one spacing".into(),
                ));
            }
            for (k, d) in v.get_ref().iter().enumerate() {
                if !(d.is_finite() && *d > 0.0 && *d < 1.0) {
                    errs.push(err(
                        v.span(),
                        &format!("{field}[{k}]"),
                        format!("is {d}; allowed: a spacing in m, 0 < dr < 1"),
                    ));
                }
            }
            let mut s = v.get_ref().clone();
            s.sort_by(f64::total_cmp);
            s.dedup();
            if s.len() != v.get_ref().len() {
                errs.push(err(v.span(), field, "lists a spacing twice".into()));
            }
        };
        check_spacings(&raw.spacings_m, "spacings_m", &mut errs);
        if let Some(q) = &raw.quick_spacings_m {
            check_spacings(q, "quick_spacings_m", &mut errs);
        }
        let mut kernels = Vec::new();
        for (k, name) in raw.kernels.iter().enumerate() {
            match name.get_ref().parse::<KernelKind>() {
                Ok(kind) if kernels.contains(&kind) => errs.push(err(
                    name.span(),
                    &format!("kernels[{k}]"),
                    format!("'{}' is listed twice", name.get_ref()),
                )),
                Ok(kind) => kernels.push(kind),
                Err(msg) => errs.push(err(name.span(), &format!("kernels[{k}]"), msg)),
            }
        }
        if raw.kernels.is_empty() {
            errs.push(
                StudyError::new(file, "is empty; allowed: cubic, beta, quintic, wendland")
                    .field("kernels"),
            );
        }
        let study_end = match raw.end_time_s.as_ref().map(EndTime::parse).transpose() {
            Ok(e) => e,
            Err(m) => {
                errs.push(StudyError::new(file, m).field("end_time_s"));
                None
            }
        };
        let [lo, hi] = raw.convergence.order_band;
        if !(lo.is_finite() && hi.is_finite() && lo >= 0.0 && hi > lo) {
            errs.push(
                StudyError::new(
                    file,
                    format!("is [{lo}, {hi}]; allowed: [lo, hi] with 0 <= lo < hi"),
                )
                .field("convergence.order_band"),
            );
        }
        let tol = raw.convergence.asymptotic_tolerance;
        if !(tol.is_finite() && tol > 0.0) {
            errs.push(
                StudyError::new(file, format!("is {tol}; allowed: > 0"))
                    .field("convergence.asymptotic_tolerance"),
            );
        }
        let paper_tables = raw.paper_tables.as_ref().map(|p| dir.join(p));
        if let Some(p) = &paper_tables {
            match std::fs::read_to_string(p) {
                Err(e) => errs.push(
                    StudyError::new(file, format!("cannot read {}: {e}", p.display()))
                        .field("paper_tables"),
                ),
                Ok(s) => {
                    if let Err(e) = serde_json::from_str::<serde_json::Value>(&s) {
                        errs.push(
                            StudyError::new(p, format!("not valid JSON: {e}")).at_line(e.line()),
                        );
                    }
                }
            }
        }
        let mut sweeps = Vec::new();
        for (key, values) in &raw.overrides {
            if values.get_ref().is_empty() {
                errs.push(err(
                    values.span(),
                    &format!("overrides.{}", key.get_ref()),
                    "is an empty list; allowed: one or more values to sweep".into(),
                ));
            }
            sweeps.push((key.get_ref().clone(), values.get_ref().clone()));
        }
        if raw.experiments.get_ref().is_empty() {
            errs.push(err(
                raw.experiments.span(),
                "experiment",
                "no [[experiment]]; allowed: one or more".into(),
            ));
        }

        let mut experiments = Vec::new();
        let mut keys = Vec::new();
        for (ei, re) in raw.experiments.get_ref().iter().enumerate() {
            let ef = |f: &str| format!("experiment[{ei}].{f}");
            let key = re.key.get_ref().clone();
            if keys.contains(&key) {
                errs.push(err(
                    re.key.span(),
                    &ef("key"),
                    format!("'{key}' is used twice"),
                ));
            }
            keys.push(key.clone());
            let scene_file = dir.join(re.scene.get_ref());
            let scene_text = match std::fs::read_to_string(&scene_file) {
                Ok(t) => t,
                Err(e) => {
                    errs.push(err(
                        re.scene.span(),
                        &ef("scene"),
                        format!("cannot read scene file {}: {e}", scene_file.display()),
                    ));
                    continue;
                }
            };
            // A parse of the scene file itself first, for its own line numbers.
            if let Err(e) = toml::from_str::<Scene>(&scene_text) {
                errs.push(toml_error(&scene_file, &scene_text, &e));
                continue;
            }
            let mut base: toml::Table = toml::from_str(&scene_text).expect("parsed above");
            let mut fixed = Vec::new();
            for (k, v) in &re.overrides {
                if let Err(m) = set_dotted(&mut base, k.get_ref(), v.get_ref().clone()) {
                    errs.push(err(k.span(), &ef(&format!("overrides.{}", k.get_ref())), m));
                }
                fixed.push((k.get_ref().clone(), v.get_ref().clone()));
            }
            let exp_end = match re.end_time_s.as_ref().map(EndTime::parse).transpose() {
                Ok(e) => e,
                Err(m) => {
                    errs.push(StudyError::new(file, m).field(ef("end_time_s")));
                    None
                }
            };
            let scene = match scene_from_table(&base) {
                Ok(s) => s,
                Err(m) => {
                    errs.push(err(
                        re.scene.span(),
                        &ef("overrides"),
                        format!(
                            "scene {} after the experiment's overrides: {m}",
                            scene_file.display()
                        ),
                    ));
                    continue;
                }
            };
            // Every sweep value must give a valid scene.
            for ((key, values), (rk, rv)) in sweeps.iter().zip(&raw.overrides) {
                for (vi, v) in values.iter().enumerate() {
                    let mut t = base.clone();
                    let r = set_dotted(&mut t, key, v.clone())
                        .and_then(|_| scene_from_table(&t).map(|_| ()));
                    if let Err(m) = r {
                        errs.push(err(
                            rk.span().start..rv.span().end,
                            &format!("overrides.{key}[{vi}]"),
                            format!("value {v} in scene {}: {m}", scene_file.display()),
                        ));
                    }
                }
            }
            let names = scene.probe_names();
            let mut probes = Vec::new();
            for (pi, rp) in re.probes.iter().enumerate() {
                let pf = |f: &str| ef(&format!("probe[{pi}].{f}"));
                if !names.contains(rp.name.get_ref()) {
                    errs.push(err(
                        rp.name.span(),
                        &pf("name"),
                        format!(
                            "unknown probe '{}'; scene {} has: {}",
                            rp.name.get_ref(),
                            scene_file.display(),
                            names.join(", ")
                        ),
                    ));
                }
                let mut refs = Vec::new();
                for (ri, rr) in rp.references.iter().enumerate() {
                    let rf = |f: &str| pf(&format!("reference[{ri}].{f}"));
                    let tu = TimeUnit::parse(rr.time_unit.get_ref());
                    if tu.is_none() {
                        errs.push(err(
                            rr.time_unit.span(),
                            &rf("time_unit"),
                            format!(
                                "unknown time unit '{}'; allowed: {}",
                                rr.time_unit.get_ref(),
                                TimeUnit::ALLOWED
                            ),
                        ));
                    }
                    let vu = ValueUnit::parse(rr.value_unit.get_ref());
                    if vu.is_none() {
                        errs.push(err(
                            rr.value_unit.span(),
                            &rf("value_unit"),
                            format!(
                                "unknown value unit '{}'; allowed: {}",
                                rr.value_unit.get_ref(),
                                ValueUnit::ALLOWED
                            ),
                        ));
                    }
                    // A pressure unit for a pressure probe, a length unit
                    // for a length probe; the pressure measures with a
                    // pressure unit only, and always with one.
                    let probe_is_pressure = rp.name.get_ref().ends_with("_pa");
                    if let Some(u) = vu {
                        if u.is_pressure() != probe_is_pressure {
                            errs.push(err(
                                rr.value_unit.span(),
                                &rf("value_unit"),
                                format!(
                                    "'{}' is a {} unit, but probe '{}' records a {}; allowed: {}",
                                    rr.value_unit.get_ref(),
                                    if u.is_pressure() {
                                        "pressure"
                                    } else {
                                        "length"
                                    },
                                    rp.name.get_ref(),
                                    if probe_is_pressure {
                                        "pressure (Pa)"
                                    } else {
                                        "length (m)"
                                    },
                                    ValueUnit::ALLOWED
                                ),
                            ));
                        }
                        if u.is_pressure() && rr.window.below_right_wall {
                            errs.push(err(
                                rr.value_unit.span(),
                                &rf("window.below_right_wall"),
                                "applies to a length (a front position), not to a pressure".into(),
                            ));
                        }
                        match (&rr.pressure, u.is_pressure()) {
                            (None, true) => errs.push(err(
                                rr.value_unit.span(),
                                &rf("pressure"),
                                "is missing: a pressure reference is scored by impact measures (its MRE is undefined, the signal crosses zero); give pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] } (times in the reference's time unit)".into(),
                            )),
                            (Some(ps), false) => errs.push(err(
                                ps.span(),
                                &rf("pressure"),
                                format!(
                                    "is for a pressure reference; value unit '{}' is a length",
                                    rr.value_unit.get_ref()
                                ),
                            )),
                            (Some(ps), true) => {
                                let ps_span = ps.span();
                                let ps = ps.get_ref();
                                let mut bad = |field: &str, msg: String| {
                                    errs.push(err(
                                        ps_span.clone(),
                                        &rf(&format!("pressure.{field}")),
                                        msg,
                                    ))
                                };
                                let pos = |x: f64| x.is_finite() && x > 0.0;
                                if !pos(ps.arrival_fraction) {
                                    bad("arrival_fraction", format!("is {}; allowed: > 0 (a fraction of rho g H)", ps.arrival_fraction));
                                }
                                if !pos(ps.peak_window) {
                                    bad("peak_window", format!("is {}; allowed: > 0", ps.peak_window));
                                }
                                if !pos(ps.filter_width) {
                                    bad("filter_width", format!("is {}; allowed: > 0", ps.filter_width));
                                }
                                let [a, b] = ps.plateau;
                                if !(a.is_finite() && b.is_finite() && a < b) {
                                    bad("plateau", format!("is [{a}, {b}]; allowed: [start, end] with start < end"));
                                }
                            }
                            (None, false) => {}
                        }
                    }
                    let role = match rr.role.get_ref().as_str() {
                        "primary" => Some(Role::Primary),
                        "secondary" => Some(Role::Secondary),
                        "peer" => Some(Role::Peer),
                        other => {
                            errs.push(err(
                                rr.role.span(),
                                &rf("role"),
                                format!("unknown role '{other}'; allowed: \"primary\" (scored, used in the paper tables), \"secondary\" (scored), \"peer\" (another model: plotted, never scored)"),
                            ));
                            None
                        }
                    };
                    let path = dir.join(rr.file.get_ref());
                    let series = RefTable::load(&path).and_then(|t| {
                        let (ts, vs) = t.series_with(
                            rr.time_column.get_ref(),
                            rr.value_column.get_ref(),
                            vu.is_some_and(ValueUnit::is_pressure),
                        )?;
                        Ok((t, ts, vs))
                    });
                    let (table, ts, vs) = match series {
                        Ok(x) => x,
                        Err(e) => {
                            let mut e2 = e.clone();
                            e2.message = format!(
                                "{} (named by {}:{} {})",
                                e.message,
                                file.display(),
                                at(rr.file.span()),
                                rf("file")
                            );
                            errs.push(e2);
                            continue;
                        }
                    };
                    if let (Some(tu), Some(vu), Some(role)) = (tu, vu, role) {
                        refs.push(Reference {
                            name: rr.name.clone(),
                            display_file: rel_display(root, &path),
                            file: path,
                            time_column: rr.time_column.get_ref().clone(),
                            value_column: rr.value_column.get_ref().clone(),
                            time_unit: tu,
                            value_unit: vu,
                            role,
                            window: rr.window.clone(),
                            note: rr.note.clone(),
                            pressure: rr.pressure.as_ref().map(|p| p.get_ref().clone()),
                            comments: table.comments,
                            t: ts,
                            v: vs,
                        });
                    }
                }
                if refs.iter().filter(|r| r.role == Role::Primary).count() > 1 {
                    errs.push(err(
                        rp.name.span(),
                        &pf("reference"),
                        "more than one reference has role \"primary\"".into(),
                    ));
                }
                let mut seen = Vec::new();
                for r in &refs {
                    if seen.contains(&&r.name) {
                        errs.push(err(
                            rp.name.span(),
                            &pf("reference"),
                            format!("reference name '{}' is used twice", r.name),
                        ));
                    }
                    seen.push(&r.name);
                }
                probes.push(ProbeSpec {
                    name: rp.name.get_ref().clone(),
                    label: rp.label.clone(),
                    paper_row: rp.paper_row.clone(),
                    no_reference: rp.no_reference.clone(),
                    references: refs,
                });
            }
            experiments.push(Experiment {
                key,
                title: re.title.clone(),
                display_scene: rel_display(root, &scene_file),
                scene_file,
                base,
                scene,
                end_time_s: exp_end,
                fixed_overrides: fixed,
                paper: re.paper.clone(),
                probes,
            });
        }
        if !errs.is_empty() {
            return Err(StudyErrors(errs));
        }
        let spacings_m = raw.spacings_m.into_inner();
        let quick_spacings_m = match raw.quick_spacings_m {
            Some(q) => q.into_inner(),
            None => {
                let mut s = spacings_m.clone();
                s.sort_by(|a, b| b.total_cmp(a));
                s.truncate(2);
                s
            }
        };
        Ok(Study {
            name: raw.name,
            description: raw.description,
            file: file.to_path_buf(),
            root: root.to_path_buf(),
            spacings_m,
            quick_spacings_m,
            kernels,
            end_time_s: study_end,
            paper_tables,
            sweeps,
            convergence: raw.convergence,
            report_text: raw.report,
            experiments,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn repo() -> PathBuf {
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../..")
            .canonicalize()
            .unwrap()
    }

    /// A study text in studies/ (so that relative paths resolve), parsed.
    fn parse(text: &str) -> Result<Study, StudyErrors> {
        let root = repo();
        Study::parse(&root.join("studies/test.toml"), text, &root)
    }

    const GOOD: &str = r#"
name = "t"
spacings_m = [0.006, 0.008]
kernels = ["cubic"]

[[experiment]]
key = "exp1"
title = "x"
scene = "scenes/koshizuka_oka_1996.toml"

[[experiment.probe]]
name = "front_x_m"
label = "front"

[[experiment.probe.reference]]
name = "ko"
file = "../reference_data/koshizuka_oka_1996_front_exp.csv"
time_column = "T"
time_unit = "sqrt(L/2g)"
value_column = "Z"
value_unit = "L"
role = "primary"
window = { below_right_wall = true }
"#;

    fn one_error(text: &str) -> StudyError {
        let errs = parse(text).unwrap_err().0;
        assert!(!errs.is_empty());
        errs[0].clone()
    }

    #[test]
    fn the_shipped_study_parses() {
        let root = repo();
        let s = Study::load(&root.join("studies/convergence.toml"), &root).unwrap();
        assert_eq!(s.spacings_m, [0.003, 0.004, 0.006, 0.008]);
        assert_eq!(s.quick_spacings_m, [0.006, 0.008]);
        assert_eq!(
            s.kernels,
            [KernelKind::Cubic, KernelKind::Beta, KernelKind::Quintic]
        );
        assert_eq!(s.experiments.len(), 2);
        let front = &s.experiments[0].probes[0];
        assert_eq!(front.primary().unwrap().name, "koshizuka_oka_exp");
        // Martin & Moyce's front only while Z < 0.584 / 0.146 = 4
        let mm = front
            .references
            .iter()
            .find(|r| r.name == "martin_moyce_front")
            .unwrap();
        let (t, z) = mm.window_points(&s.experiments[0].scene);
        assert_eq!(z.last().copied(), Some(3.89));
        assert_eq!(t.len(), 14);
        // the left-wall height only until tau = 4.4
        let h = &s.experiments[0].probes[2].references[0];
        let (t, _) = h.window_points(&s.experiments[0].scene);
        assert_eq!(t.last().copied(), Some(4.2));
        // Cruchaga: the 0.3 s reading is at the wall (0.42 m) and is excluded
        let c = &s.experiments[1].probes[0].references[0];
        // and its t = 0 reading is the initial column, fixed by construction
        let (t, _) = c.window_points(&s.experiments[1].scene);
        assert_eq!(t, [0.1, 0.2]);
        assert_eq!(
            c.initial_condition_points(&s.experiments[1].scene),
            [(0.0, 0.114)]
        );
    }

    #[test]
    fn points_fixed_by_the_initial_condition_are_left_out() {
        let root = repo();
        let s = Study::load(&root.join("studies/convergence.toml"), &root).unwrap();
        let exp = &s.experiments[0];
        let ko = exp.probes[0].primary().unwrap();
        // Koshizuka & Oka: 9 points, (T = 0, Z = 1) is the initial column
        assert_eq!(ko.t.len(), 9);
        let (t, z) = ko.window_points(&exp.scene);
        assert_eq!(t.len(), 8);
        assert!(t.iter().all(|t| *t > 0.0) && z[0] > 1.0, "{t:?}");
        assert_eq!(ko.initial_condition_points(&exp.scene), [(0.0, 1.0)]);
        // The rule follows the model's time origin: with a time shift of
        // 0.05 s (T = 0.58), the point at T = 0.381 is before the model's
        // start too, and the one at T = 0.769 is not.
        let mut shifted = exp.scene.clone();
        shifted.numerics.time_shift_s = 0.05;
        let (t, _) = ko.window_points(&shifted);
        assert_eq!(t.len(), 7);
        assert_eq!(t[0], 0.769);
        // Martin & Moyce's front starts at T = 0.41: nothing left out
        let mm = &exp.probes[0].references[2];
        assert!(mm.initial_condition_points(&exp.scene).is_empty());
    }

    #[test]
    fn the_validation_study_scores_pressure_in_its_own_units() {
        let root = repo();
        let s = Study::load(&root.join("studies/validation.toml"), &root).unwrap();
        let exp = &s.experiments[0];
        let r = exp.probes[0].primary().unwrap();
        assert_eq!(r.time_unit, TimeUnit::SqrtHOverG);
        assert_eq!(r.value_unit, ValueUnit::RhoGH);
        // H = 0.3 m, g = 9.81: t sqrt(g/H) = 7 at 1.2241 s, the scene's end
        let ft = r.time_unit.factor(&exp.scene);
        assert!((ft - (9.81f64 / 0.3).sqrt()).abs() < 1e-12);
        assert!((exp.scene.end_time_s * ft - 7.0).abs() < 1e-3);
        // p / (rho g H) with rho g H = 1000 * 9.81 * 0.3 = 2943 Pa
        assert!((1.0 / r.value_unit.factor(&exp.scene) - 2943.0).abs() < 1e-9);
        // repeated times of the digitised impact front are kept
        assert_eq!(r.t.len(), 61);
        assert!(r.t.windows(2).any(|w| w[0] == w[1]));
        let set = r
            .pressure
            .as_ref()
            .unwrap()
            .settings(r.value_unit, &exp.scene);
        assert_eq!(set.arrival_threshold, 0.5);
        assert_eq!(set.plateau, [3.5, 5.5]);
        // a threshold in Pa is the same fraction of rho g H
        let pa = r
            .pressure
            .as_ref()
            .unwrap()
            .settings(ValueUnit::Pascal, &exp.scene);
        assert!((pa.arrival_threshold - 0.5 * 2943.0).abs() < 1e-9);
    }

    const PRESSURE: &str = r#"
name = "t"
spacings_m = [0.006]
kernels = ["cubic"]

[[experiment]]
key = "lob"
title = "x"
scene = "scenes/lobovsky_2014_h300.toml"

[[experiment.probe]]
name = "pressure_s1_y0.003_pa"
label = "p"

[[experiment.probe.reference]]
name = "lob"
file = "../reference_data/lobovsky_2014_h300_sensor1.csv"
time_column = "t_sqrt_g_over_H"
time_unit = "sqrt(H/g)"
value_column = "p_over_rho_g_H"
value_unit = "rho g H"
role = "primary"
pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] }
"#;

    #[test]
    fn pressure_units_and_measures_are_checked() {
        assert!(parse(PRESSURE).is_ok());
        // a length unit for a pressure probe
        let e = one_error(&PRESSURE.replace("value_unit = \"rho g H\"", "value_unit = \"L\""));
        assert_eq!(
            e.field.as_deref(),
            Some("experiment[0].probe[0].reference[0].value_unit"),
            "{e}"
        );
        assert!(e.message.contains("records a pressure"), "{e}");
        // a pressure unit for a length probe
        let e = one_error(&GOOD.replace("value_unit = \"L\"", "value_unit = \"Pa\""));
        assert!(e.message.contains("records a length"), "{e}");
        // the measures are required, and checked
        let e = one_error(&PRESSURE.replace(
            "pressure = { arrival_fraction = 0.5, peak_window = 0.5, filter_width = 0.1, plateau = [3.5, 5.5] }",
            "",
        ));
        assert_eq!(
            e.field.as_deref(),
            Some("experiment[0].probe[0].reference[0].pressure"),
            "{e}"
        );
        assert!(e.message.contains("MRE is undefined"), "{e}");
        let e = one_error(&PRESSURE.replace("plateau = [3.5, 5.5]", "plateau = [5.5, 3.5]"));
        assert_eq!(
            e.field.as_deref(),
            Some("experiment[0].probe[0].reference[0].pressure.plateau"),
            "{e}"
        );
        assert_eq!(e.line, Some(23), "{e}");
        let e = one_error(&PRESSURE.replace("filter_width = 0.1", "filter_width = 0.0"));
        assert!(
            e.field
                .as_deref()
                .unwrap()
                .ends_with("pressure.filter_width"),
            "{e}"
        );
        let e = one_error(&PRESSURE.replace("filter_width = 0.1", "filter_wdth = 0.1"));
        assert!(e.message.contains("filter_wdth"), "{e}");
        // a length reference may not repeat a time; the message says who may
        let e = one_error(
            &GOOD
                .replace(
                    "koshizuka_oka_1996_front_exp.csv",
                    "lobovsky_2014_h300_sensor1.csv",
                )
                .replace("time_column = \"T\"", "time_column = \"t_sqrt_g_over_H\"")
                .replace("value_column = \"Z\"", "value_column = \"p_over_rho_g_H\""),
        );
        assert!(
            e.message.contains("only a pressure reference may repeat"),
            "{e}"
        );
        // the new time unit is listed among the allowed ones
        let e = one_error(&GOOD.replace("time_unit = \"sqrt(L/2g)\"", "time_unit = \"T\""));
        assert!(e.message.contains("sqrt(H/g)"), "{e}");
    }

    #[test]
    fn every_shipped_study_parses_and_plans() {
        let root = repo();
        let mut n = 0;
        for e in std::fs::read_dir(root.join("studies")).unwrap().flatten() {
            let p = e.path();
            let stem = p.file_stem().unwrap().to_string_lossy().to_string();
            if p.extension().is_some_and(|x| x == "toml")
                && !crate::NOT_STUDIES.contains(&stem.as_str())
            {
                let s = Study::load(&p, &root).unwrap_or_else(|e| panic!("{e}"));
                assert_eq!(
                    s.name,
                    stem,
                    "{}: name differs from the file name",
                    p.display()
                );
                let cases = crate::case::plan(&s, false).unwrap_or_else(|e| panic!("{e}"));
                let quick = crate::case::plan(&s, true).unwrap_or_else(|e| panic!("{e}"));
                assert!(!cases.is_empty() && quick.len() <= cases.len());
                n += 1;
            }
        }
        assert!(n >= 1);
    }

    #[test]
    fn auto_end_time_is_the_last_valid_reference_point_plus_a_sample() {
        let s = parse(&GOOD.replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\"]\nend_time_s = \"auto\"",
        ))
        .unwrap();
        assert_eq!(s.end_time_s, Some(EndTime::Auto));
        let exp = &s.experiments[0];
        let scene = &exp.scene;
        let r = &exp.probes[0].references[0];
        let (t, z) = r.window_points(scene);
        // The last Koshizuka & Oka point short of the right wall, in s.
        assert!(*z.last().unwrap() < 4.0);
        let t_last =
            t.last().unwrap() / (2.0 * scene.fluid.gravity_m_s2 / scene.column.width_m).sqrt();
        let end = exp.end_time_s(&s, scene).unwrap();
        assert!(
            (end - (t_last + scene.probes.sample_interval_s)).abs() < 1e-12,
            "{end} vs {t_last}"
        );
        assert!(end < scene.end_time_s);
        // A time shift moves the simulated end by as much.
        let mut shifted = scene.clone();
        shifted.numerics.time_shift_s = 0.05;
        let e2 = exp.end_time_s(&s, &shifted).unwrap();
        assert!((end - e2 - 0.05).abs() < 1e-12);
        // The scene's snapshots after the auto end are dropped, not an error.
        let cases = crate::case::plan(&s, false).unwrap();
        assert!(cases.iter().all(|c| (c.end_time_s - end).abs() < 1e-12));
        assert!(cases[0].scene.snapshots.times_s.iter().all(|t| *t <= end));
        // An experiment's number overrides the study's "auto".
        let s = parse(
            &GOOD
                .replace(
                    "kernels = [\"cubic\"]",
                    "kernels = [\"cubic\"]\nend_time_s = \"auto\"",
                )
                .replace("title = \"x\"", "title = \"x\"\nend_time_s = 0.5"),
        )
        .unwrap();
        assert_eq!(
            s.experiments[0].end_time_s(&s, &s.experiments[0].scene),
            Some(0.5)
        );
    }

    #[test]
    fn a_bad_end_time_names_the_field_and_what_is_allowed() {
        for bad in ["\"soon\"", "-1.0", "[1]"] {
            let e = one_error(&GOOD.replace(
                "kernels = [\"cubic\"]",
                &format!("kernels = [\"cubic\"]\nend_time_s = {bad}"),
            ));
            assert_eq!(e.field.as_deref(), Some("end_time_s"), "{e}");
            assert!(e.to_string().contains("\"auto\""), "{e}");
        }
    }

    #[test]
    fn good_minimal_study() {
        let s = parse(GOOD).unwrap();
        assert_eq!(s.experiments[0].probes[0].references[0].t.len(), 9);
    }

    #[test]
    fn unknown_kernel_names_line_and_field() {
        let e = one_error(&GOOD.replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\", \"gaussian\"]",
        ));
        assert_eq!(e.line, Some(4));
        assert_eq!(e.field.as_deref(), Some("kernels[1]"));
        assert!(e.message.contains("unknown kernel 'gaussian'"), "{e}");
        assert!(e.to_string().contains("test.toml:4"), "{e}");
    }

    #[test]
    fn unknown_probe_lists_the_scenes_probes() {
        let e = one_error(&GOOD.replace("name = \"front_x_m\"", "name = \"front_y_m\""));
        assert_eq!(e.line, Some(12));
        assert_eq!(e.field.as_deref(), Some("experiment[0].probe[0].name"));
        assert!(
            e.message.contains("unknown probe 'front_y_m'")
                && e.message.contains("gauge_x0.300_height_m"),
            "{e}"
        );
    }

    #[test]
    fn toml_syntax_and_unknown_fields_have_lines() {
        let e =
            one_error(&GOOD.replace("spacings_m = [0.006, 0.008]", "spacings_m = [0.006, 0.008"));
        assert!(e.line.is_some(), "{e}");
        let e = one_error(&GOOD.replace("title = \"x\"", "title = \"x\"\ntitel = \"y\""));
        assert_eq!(e.line, Some(9), "{e}");
        assert!(e.message.contains("titel"), "{e}");
        let e = one_error(&GOOD.replace("spacings_m = [0.006, 0.008]", "spacings_m = \"fine\""));
        assert_eq!(e.line, Some(3), "{e}");
    }

    #[test]
    fn bad_spacings_units_and_roles() {
        let e = one_error(&GOOD.replace("[0.006, 0.008]", "[0.006, -0.008]"));
        assert_eq!(e.field.as_deref(), Some("spacings_m[1]"));
        let e = one_error(&GOOD.replace("time_unit = \"sqrt(L/2g)\"", "time_unit = \"T\""));
        assert_eq!(e.line, Some(19));
        assert!(
            e.message.contains("sqrt(L/g)"),
            "allowed values are listed: {e}"
        );
        let e = one_error(&GOOD.replace("role = \"primary\"", "role = \"main\""));
        assert_eq!(
            e.field.as_deref(),
            Some("experiment[0].probe[0].reference[0].role")
        );
    }

    #[test]
    fn missing_reference_file_and_column() {
        let e = one_error(&GOOD.replace("koshizuka_oka_1996_front_exp.csv", "nope.csv"));
        assert!(e.file.ends_with("nope.csv"), "{e}");
        assert!(
            e.message.contains("cannot read") && e.message.contains("test.toml:17"),
            "{e}"
        );
        let e = one_error(&GOOD.replace("value_column = \"Z\"", "value_column = \"X\""));
        assert!(e.file.ends_with("koshizuka_oka_1996_front_exp.csv"));
        assert_eq!(e.line, Some(7), "the CSV's header line: {e}");
        assert_eq!(e.field.as_deref(), Some("X"));
    }

    #[test]
    fn malformed_reference_csv_is_reported_before_anything_runs() {
        let dir = std::env::temp_dir().join(format!("isph-spec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let bad = dir.join("bad.csv");
        std::fs::write(&bad, "# provenance\nT,Z\n0,1\n0.5,1.2\n0.4,1.3\n").unwrap();
        let text = GOOD.replace(
            "../reference_data/koshizuka_oka_1996_front_exp.csv",
            bad.to_str().unwrap(),
        );
        let e = one_error(&text);
        assert_eq!(e.line, Some(5));
        assert!(e.message.contains("does not increase"), "{e}");
        std::fs::write(&bad, "# provenance only\n").unwrap();
        let e = one_error(&text);
        assert!(e.message.contains("no header"), "{e}");
        std::fs::write(&bad, "T,Z\n0,1\n0.1,x1\n").unwrap();
        let e = one_error(&text);
        assert_eq!((e.line, e.field.as_deref()), (Some(3), Some("Z")), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn overrides_are_checked_against_the_scene() {
        let e = one_error(&format!("{GOOD}\n").replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfl\" = [0.2, 1.5]",
        ));
        assert_eq!(e.field.as_deref(), Some("overrides.numerics.cfl[1]"), "{e}");
        assert!(e.message.contains("numerics.cfl"), "{e}");
        assert_eq!(e.line, Some(6));
        let e = one_error(&GOOD.replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfll\" = [0.2]",
        ));
        assert!(e.message.contains("cfll"), "{e}");
        let s = parse(&GOOD.replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\"]\n[overrides]\n\"numerics.cfl\" = [0.1, 0.3]",
        ))
        .unwrap();
        assert_eq!(s.sweeps.len(), 1);
        let cases = crate::case::plan(&s, false).unwrap();
        assert_eq!(cases.len(), 4);
        assert!(cases
            .iter()
            .any(|c| c.scene.numerics.cfl == 0.3 && c.variant == "numerics.cfl=0.3"));
    }

    #[test]
    fn case_ids_are_stable_and_depend_on_the_configuration() {
        let s = parse(GOOD).unwrap();
        let a = crate::case::plan(&s, false).unwrap();
        let b = crate::case::plan(&s, false).unwrap();
        assert_eq!(a.len(), 2);
        assert_eq!(a[0].id, b[0].id);
        assert_ne!(a[0].id, a[1].id);
        let s2 = parse(&GOOD.replace(
            "kernels = [\"cubic\"]",
            "kernels = [\"cubic\"]\nend_time_s = 0.5",
        ))
        .unwrap();
        let c = crate::case::plan(&s2, false).unwrap();
        assert_ne!(a[0].id, c[0].id, "the end time is part of the id");
        assert!(a[0].config_json.contains(isph_solver::SOLVER_VERSION));
        // a spacing too coarse for the column is caught before anything runs
        let e = crate::case::plan(
            &parse(&GOOD.replace("[0.006, 0.008]", "[0.05]")).unwrap(),
            false,
        )
        .unwrap_err();
        assert!(e.0[0].message.contains("too coarse"), "{}", e);
    }
}
