//! `cargo xtask stabilisation`: the paper scheme, the paper preset with one
//! stabilising option at a time, and the stabilised preset, run side by side
//! on the cases of `studies/stabilisation.toml` (still water, experiment 1),
//! measured, compared with the paper row and with the targets of issue 10.
//! Writes `reports/stabilisation/` (`README.md`, `stabilisation.csv`,
//! `figures/`) as one folder that appears complete or not at all.
//!
//! The cases run with the solver directly, fanned out over the CPUs (one
//! thread each) with `isph_solver::team::fan_out`, through the stress task's
//! job runner; the still-water measures are the stress report's.

use crate::observe::nearest_neighbour;
use crate::plots::{line_panels, snapshot_grid, Line, Panel, SnapshotPanel};
use crate::stress::{
    self, e3, f, load, machine, noise_rms, outcome, settings, still_water, utc_now, Done, Job,
    Section,
};
use isph_harness::reference::{TimeUnit, ValueUnit, Window};
use isph_solver::{ParticleKind, Scene, Snapshot};
use serde::Deserialize;
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `cargo xtask stabilisation` was asked.
#[derive(Clone, Debug, Default)]
pub struct StabilisationOptions {
    /// The quick spacings and end times, into `reports/stabilisation-quick/`.
    pub quick: bool,
}

/// What the task wrote.
#[derive(Clone, Debug)]
pub struct StabilisationReport {
    pub readme: PathBuf,
    /// One line per target of issue 10 measured here.
    pub targets: Vec<String>,
    pub wall_s: f64,
}

impl StabilisationReport {
    /// The closing lines the task prints.
    pub fn headline(&self) -> String {
        let mut s = format!("report: {}\n", self.readme.display());
        for t in &self.targets {
            let _ = writeln!(s, "  {t}");
        }
        let _ = write!(s, "{:.0} s", self.wall_s);
        s
    }
}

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
    fn spacings(&self, quick: bool) -> Vec<f64> {
        match (&self.quick_spacings_m, quick) {
            (Some(q), true) => q.clone(),
            _ => self.spacings_m.clone(),
        }
    }
    fn end(&self, quick: bool) -> f64 {
        if quick {
            self.quick_end_time_s.unwrap_or(self.end_time_s)
        } else {
            self.end_time_s
        }
    }
    fn window(&self, quick: bool) -> f64 {
        let full = self.window_s.unwrap_or(1.0);
        if quick {
            self.quick_window_s.unwrap_or(full)
        } else {
            full
        }
    }
    fn settle(&self) -> f64 {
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

// ---------------------------------------------------------------------------
// Measures.

/// Sizes of the connected groups of the points, largest first; two points
/// are connected when closer than `link` (chains of such pairs form a group).
pub fn connected_sizes(x: &[f64], y: &[f64], link: f64) -> Vec<usize> {
    let n = x.len();
    let mut parent: Vec<usize> = (0..n).collect();
    fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let key = |i: usize| ((x[i] / link).floor() as i64, (y[i] / link).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for i in 0..n {
        grid.entry(key(i)).or_default().push(i);
    }
    let link2 = link * link;
    for i in 0..n {
        let (cx, cy) = key(i);
        for dx in -1..=1 {
            for dy in -1..=1 {
                let Some(list) = grid.get(&(cx + dx, cy + dy)) else {
                    continue;
                };
                for &j in list {
                    if j <= i {
                        continue;
                    }
                    let d2 = (x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2);
                    if d2 < link2 {
                        let (a, b) = (root(&mut parent, i), root(&mut parent, j));
                        if a != b {
                            parent[a.max(b)] = a.min(b);
                        }
                    }
                }
            }
        }
    }
    let mut size: HashMap<usize, usize> = HashMap::new();
    for i in 0..n {
        *size.entry(root(&mut parent, i)).or_default() += 1;
    }
    let mut v: Vec<usize> = size.into_values().collect();
    v.sort_unstable_by(|a, b| b.cmp(a));
    v
}

/// The fluid of one snapshot: % of the fluid particles outside the main
/// connected body (links shorter than 1.5 dr), the closest fluid pair over
/// dr, and the fluid particles marked free surface.
#[derive(Clone, Copy, Debug)]
pub struct BodyStats {
    pub fluid: usize,
    pub outside_pct: f64,
    pub closest_dr: f64,
    pub free_surface: usize,
}

pub fn body_stats(s: &Snapshot, dr: f64) -> BodyStats {
    let idx: Vec<usize> = (0..s.kind.len())
        .filter(|&i| s.kind[i] == ParticleKind::Fluid)
        .collect();
    let x: Vec<f64> = idx.iter().map(|&i| s.x[i]).collect();
    let y: Vec<f64> = idx.iter().map(|&i| s.y[i]).collect();
    let sizes = connected_sizes(&x, &y, 1.5 * dr);
    let main = sizes.first().copied().unwrap_or(0);
    let nn = nearest_neighbour(&idx, &s.x, &s.y, dr);
    BodyStats {
        fluid: idx.len(),
        outside_pct: if idx.is_empty() {
            f64::NAN
        } else {
            100.0 * (idx.len() - main) as f64 / idx.len() as f64
        },
        closest_dr: nn.iter().copied().fold(f64::INFINITY, f64::min) / dr,
        free_surface: idx.iter().filter(|&&i| s.free_surface[i]).count(),
    }
}

/// A front reference CSV (comment lines `#`, header `T,Z`; T in
/// sqrt(L/2g), Z in L) as (t s, x m) for `scene`, keeping the points short
/// of the right wall, as the convergence study's window does, less the
/// points fixed by the initial condition (the studies' rule).
pub fn read_front_reference(path: &Path, scene: &Scene) -> Result<Vec<(f64, f64)>, String> {
    let (tt, zz) = isph_harness::reference::RefTable::load(path)
        .and_then(|t| t.series("T", "Z"))
        .map_err(|e| e.to_string())?;
    let (time, value) = (TimeUnit::SqrtLOver2g, ValueUnit::L);
    let window = Window {
        below_right_wall: true,
        ..Window::default()
    };
    Ok(tt
        .iter()
        .zip(&zz)
        .filter(|(t, z)| window.scores(**t, **z, time, value, scene))
        .map(|(t, z)| (t / time.factor(scene), z * scene.column.width_m))
        .collect())
}

pub use isph_harness::metrics::mre_pct_of_points as mre_pct;

/// The snapshot written for time `t`: the first at or after it, at most
/// 5 ms after (a run that lands writes it at t exactly; one that
/// interpolates its samples, `numerics.sampling = "interpolate"`, at the
/// first step past t, a fraction of a millisecond later here).
fn snapshot_at(snaps: &[Snapshot], t: f64) -> Option<&Snapshot> {
    snaps
        .iter()
        .filter(|s| s.t_s >= t - 1e-6 && s.t_s <= t + 5e-3)
        .min_by(|a, b| a.t_s.total_cmp(&b.t_s))
}

// ---------------------------------------------------------------------------
// Tables: rows are variants, columns are measures.

/// How a measure is compared with the baseline's.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Cmp {
    /// variant / baseline
    Ratio,
    /// variant - baseline (for percentages and signed values)
    Diff,
}

struct Col {
    head: String,
    key: String,
    digits: usize,
    /// Scientific notation.
    sci: bool,
    cmp: Cmp,
}

fn col(head: impl Into<String>, key: impl Into<String>, digits: usize, cmp: Cmp) -> Col {
    Col {
        head: head.into(),
        key: key.into(),
        digits,
        sci: false,
        cmp,
    }
}

fn fmt_val(c: &Col, v: f64) -> String {
    if c.sci {
        e3(v)
    } else {
        f(v, c.digits)
    }
}

fn fmt_effect(c: &Col, v: f64, base: f64) -> String {
    if !v.is_finite() || !base.is_finite() {
        return "n/a".into();
    }
    match c.cmp {
        Cmp::Ratio => {
            if base == 0.0 {
                if v == 0.0 {
                    "x1".into()
                } else {
                    "n/a (paper 0)".into()
                }
            } else {
                format!("x{}", f(v / base, 2))
            }
        }
        Cmp::Diff => {
            let d = v - base;
            let s = if c.sci { e3(d) } else { f(d, c.digits) };
            if d > 0.0 {
                format!("+{s}")
            } else {
                s
            }
        }
    }
}

/// One table of a case at one spacing.
struct Table {
    cols: Vec<Col>,
    /// (variant, outcome, values)
    rows: Vec<(String, String, Vec<f64>)>,
}

impl Table {
    fn value(&self, variant: &str, key: &str) -> f64 {
        let Some(k) = self.cols.iter().position(|c| c.key == key) else {
            return f64::NAN;
        };
        self.rows
            .iter()
            .find(|r| r.0 == variant)
            .map_or(f64::NAN, |r| r.2[k])
    }

    fn markdown(&self) -> String {
        let mut md = String::from("| variant | outcome |");
        for c in &self.cols {
            let _ = write!(md, " {} |", c.head);
        }
        md.push_str("\n|---|---|");
        for _ in &self.cols {
            md.push_str("---|");
        }
        md.push('\n');
        for (name, oc, vals) in &self.rows {
            let _ = write!(md, "| `{name}` | {} |", oc.replace('|', "/"));
            for (c, v) in self.cols.iter().zip(vals) {
                let _ = write!(md, " {} |", fmt_val(c, *v));
            }
            md.push('\n');
        }
        md
    }

    /// Each variant's measures against the first row's.
    fn effects(&self) -> String {
        let Some((base_name, _, base)) = self.rows.first() else {
            return String::new();
        };
        let mut md = format!("| variant vs `{base_name}` |");
        for c in &self.cols {
            let _ = write!(
                md,
                " {} ({}) |",
                c.head,
                if c.cmp == Cmp::Ratio {
                    "ratio"
                } else {
                    "difference"
                }
            );
        }
        md.push_str("\n|---|");
        for _ in &self.cols {
            md.push_str("---|");
        }
        md.push('\n');
        for (name, _, vals) in self.rows.iter().skip(1) {
            let _ = write!(md, "| `{name}` |");
            for ((c, v), b) in self.cols.iter().zip(vals).zip(base) {
                let _ = write!(md, " {} |", fmt_effect(c, *v, *b));
            }
            md.push('\n');
        }
        md
    }
}

/// Steps, PPE iterations, wall time, cost and fallbacks of a run.
fn cost_cols() -> Vec<Col> {
    vec![
        col("steps", "steps", 0, Cmp::Ratio),
        col("mean PPE iterations", "ppe_iterations_mean", 1, Cmp::Ratio),
        col("wall (s)", "wall_s", 1, Cmp::Ratio),
        col(
            "µs per particle-step",
            "us_per_particle_step",
            2,
            Cmp::Ratio,
        ),
        col(
            "kernel-correction fallbacks",
            "kernel_correction_fallbacks",
            0,
            Cmp::Diff,
        ),
    ]
}

fn cost_vals(d: &Done) -> Vec<f64> {
    match d.ok() {
        Some(o) => {
            let ps = o.summary.steps as f64 * o.summary.particles.total as f64;
            vec![
                o.summary.steps as f64,
                o.summary.ppe_iterations.mean,
                d.wall_s,
                if ps > 0.0 {
                    d.wall_s * 1e6 / ps
                } else {
                    f64::NAN
                },
                o.summary.kernel_correction_fallbacks as f64,
            ]
        }
        None => vec![f64::NAN; 5],
    }
}

fn still_table(case: &CaseSpec, runs: &[(&VariantSpec, &Done)], quick: bool) -> Table {
    let mut cols = vec![
        col(
            "fastest particle after settling / sqrt(gH)",
            "vmax_settled_over_sqrt_gh",
            3,
            Cmp::Ratio,
        ),
        col(
            "largest RMS speed after settling / sqrt(gH)",
            "vrms_settled_over_sqrt_gh",
            3,
            Cmp::Ratio,
        ),
        col(
            "closest fluid pair / dr at the end",
            "closest_pair_end_dr",
            3,
            Cmp::Ratio,
        ),
        col(
            "largest single bottom-p error after settling (% of rho0 g H)",
            "max_sample_error_pct",
            2,
            Cmp::Ratio,
        ),
        col(
            "drift of the bottom-p error (points)",
            "drift_pct",
            2,
            Cmp::Diff,
        ),
        col(
            "largest window mean of the error (%)",
            "worst_window_pct",
            2,
            Cmp::Ratio,
        ),
        col("bounded (stress definition)", "bounded", 0, Cmp::Diff),
    ];
    cols[0].sci = true;
    cols[1].sci = true;
    cols.extend(cost_cols());
    let rows = runs
        .iter()
        .map(|(v, d)| {
            let mut vals = match still_water(d, case.settle(), case.window(quick)) {
                Some(w) => vec![
                    w.vmax_settled / w.sqrt_gh,
                    w.vrms_settled / w.sqrt_gh,
                    w.last.nn_min,
                    w.max_err,
                    w.drift,
                    w.worst_window,
                    f64::from(w.bounded as u8),
                ],
                None => vec![f64::NAN; 7],
            };
            vals.extend(cost_vals(d));
            (v.name.clone(), outcome(d), vals)
        })
        .collect();
    Table { cols, rows }
}

fn dam_table(case: &CaseSpec, runs: &[(&VariantSpec, &Done)], reference: &[(f64, f64)]) -> Table {
    let t_of = |d: &Done, t: f64| {
        let s = d.scene();
        t * (2.0 * s.fluid.gravity_m_s2 / s.column.width_m).sqrt()
    };
    let Some(first) = runs.first() else {
        return Table {
            cols: Vec::new(),
            rows: Vec::new(),
        };
    };
    let snap_times = first
        .1
        .job
        .scene
        .as_ref()
        .map(|s| s.snapshots.times_s.clone())
        .unwrap_or_default();
    let mut cols = Vec::new();
    for &t in &case.connected_at_s {
        let tt = f(t_of(first.1, t), 1);
        cols.push(col(
            format!("% fluid outside the main body, T = {tt}"),
            format!("outside_pct_t{t}"),
            2,
            Cmp::Diff,
        ));
        cols.push(col(
            format!("closest fluid pair / dr, T = {tt}"),
            format!("closest_pair_dr_t{t}"),
            3,
            Cmp::Ratio,
        ));
    }
    cols.push(col(
        "right-wall pressure noise (rho0 g H)",
        "pressure_noise_rho_g_h",
        3,
        Cmp::Ratio,
    ));
    cols.push(col(
        "front MRE up to the right wall (%)",
        "front_mre_pct",
        2,
        Cmp::Diff,
    ));
    cols.push(col(
        "front points used (a faulted run: those it reached)",
        "front_points",
        0,
        Cmp::Diff,
    ));
    for &t in &snap_times {
        cols.push(col(
            format!("free-surface particles, T = {}", f(t_of(first.1, t), 1)),
            format!("free_surface_t{t}"),
            0,
            Cmp::Ratio,
        ));
    }
    cols.extend(cost_cols());
    let sensor = case.pressure_sensor.clone().unwrap_or_default();
    let after = case.noise_after_s.unwrap_or(0.35);
    let rows = runs
        .iter()
        .map(|(v, d)| {
            let dr = d.dr();
            let mut vals = Vec::new();
            for &t in &case.connected_at_s {
                match snapshot_at(&d.snapshots, t) {
                    Some(s) => {
                        let b = body_stats(s, dr);
                        vals.push(b.outside_pct);
                        vals.push(b.closest_dr);
                    }
                    None => vals.extend([f64::NAN, f64::NAN]),
                }
            }
            let (noise, mre) = match d.ok() {
                Some(_) => {
                    let s = d.scene();
                    let rgh = s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * s.column.height_m;
                    let p: Vec<f64> = d
                        .series(&sensor)
                        .iter()
                        .filter(|q| q.0 >= after)
                        .map(|q| q.1)
                        .collect();
                    (
                        noise_rms(&p, 4) / rgh,
                        mre_pct(&d.series("front_x_m"), reference),
                    )
                }
                None => (f64::NAN, (f64::NAN, 0)),
            };
            vals.push(noise);
            vals.push(mre.0);
            vals.push(mre.1 as f64);
            for &t in &snap_times {
                vals.push(snapshot_at(&d.snapshots, t).map_or(f64::NAN, |s| {
                    s.free_surface
                        .iter()
                        .zip(&s.kind)
                        .filter(|(fs, k)| **fs && **k == ParticleKind::Fluid)
                        .count() as f64
                }));
            }
            vals.extend(cost_vals(d));
            (v.name.clone(), outcome(d), vals)
        })
        .collect();
    Table { cols, rows }
}

// ---------------------------------------------------------------------------
// Targets of issue 10 measured here.

#[derive(Clone, Copy)]
enum Bound {
    AtMost(f64),
    AtLeast(f64),
}

/// Three significant digits (plain notation between 0.001 and 1e5).
pub fn g3(v: f64) -> String {
    if !v.is_finite() {
        return f(v, 0);
    }
    if v == 0.0 {
        return "0".into();
    }
    let a = v.abs();
    if !(1e-3..1e5).contains(&a) {
        return format!("{v:.2e}");
    }
    let digits = (2 - a.log10().floor() as i64).max(0) as usize;
    format!("{v:.digits$}")
}

fn verdict(v: f64, b: Bound) -> String {
    if !v.is_finite() {
        return "not measured (no value)".into();
    }
    match b {
        Bound::AtMost(x) if v <= x => "met".into(),
        Bound::AtLeast(x) if v >= x => "met".into(),
        Bound::AtMost(x) => format!("**missed** by {} ({}x the bound)", g3(v - x), g3(v / x)),
        Bound::AtLeast(x) => format!("**missed** by {}", g3(x - v)),
    }
}

// ---------------------------------------------------------------------------
// The run.

struct Ran {
    case: usize,
    dr: f64,
    variant: usize,
    done: Done,
}

/// Run every case of `studies/stabilisation.toml` and write the report.
pub fn run_stabilisation(
    root: &Path,
    opts: &StabilisationOptions,
) -> Result<StabilisationReport, String> {
    let start = Instant::now();
    let file = root.join("studies/stabilisation.toml");
    let spec = load_spec(&file)?;
    let here = file.parent().unwrap_or(root).to_path_buf();
    // Every scene with every variant's overrides, checked before any run.
    let mut jobs = Vec::new();
    let mut keys = Vec::new();
    let mut errs = Vec::new();
    for (ci, c) in spec.cases.iter().enumerate() {
        let end = c.end(opts.quick);
        for dr in c.spacings(opts.quick) {
            for (vi, v) in spec.variants.iter().enumerate() {
                let mut sets = c.overrides.clone();
                sets.extend(v.overrides.iter().cloned());
                let scene = load(&here, &c.scene, &sets);
                match &scene {
                    Err(e) => errs.push(format!("case `{}`, variant `{}`: {e}", c.key, v.name)),
                    Ok(s) => {
                        for t in &c.connected_at_s {
                            if !s.snapshots.times_s.iter().any(|x| (x - t).abs() < 1e-9) {
                                errs.push(format!(
                                    "case `{}`: connected_at_s {t} is not a snapshot time of {} ({:?})",
                                    c.key, c.scene, s.snapshots.times_s
                                ));
                            }
                        }
                    }
                }
                jobs.push(Job {
                    section: Section::Study,
                    label: format!("{} dr {dr} {}", c.key, v.name),
                    param: None,
                    scene,
                    settings: settings(dr, end),
                    snapshot_interval: c.snapshot_interval_s,
                    disorder: c.kind == CaseKind::StillWater,
                    file: Some(here.join(&c.scene)),
                    keep_snapshots: c.kind == CaseKind::DamBreak,
                    preset: None,
                });
                keys.push((ci, dr, vi));
            }
        }
    }
    errs.dedup();
    if !errs.is_empty() {
        return Err(format!("{}:\n  {}", file.display(), errs.join("\n  ")));
    }
    let mut references = HashMap::new();
    for (ci, c) in spec.cases.iter().enumerate() {
        if let Some(rel) = &c.front_reference {
            let j = jobs
                .iter()
                .zip(&keys)
                .find(|(_, k)| k.0 == ci)
                .map(|(j, _)| j)
                .ok_or("no job")?;
            let s = j.scene.as_ref().map_err(|e| e.clone())?;
            references.insert(ci, read_front_reference(&here.join(rel), s)?);
        }
    }
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    // Longest first: end time over dr^2.
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    let cost = |j: &Job| j.settings.end_time_s.unwrap_or(1.0) / j.settings.spacing_m.powi(2);
    order.sort_by(|a, b| cost(&jobs[*b]).total_cmp(&cost(&jobs[*a])));
    let ordered: Vec<Job> = order.iter().map(|&i| jobs[i].clone()).collect();
    eprintln!(
        "stabilisation: {} runs ({} variants) on {cpus} threads, one thread each",
        ordered.len(),
        spec.variants.len()
    );
    let done = isph_solver::team::fan_out(&ordered, cpus, 1, |j| {
        let d = stress::run_job(j.clone());
        eprintln!(
            "  {:<55} {:>7.1} s{}",
            d.job.label,
            d.wall_s,
            match &d.out {
                Err(e) => format!("  refused: {}", e.chars().take(300).collect::<String>()),
                Ok(o) => o
                    .fault
                    .as_ref()
                    .map(|f| format!("  fault: {f}"))
                    .unwrap_or_default(),
            }
        );
        d
    });
    let ran: Vec<Ran> = order
        .iter()
        .zip(done)
        .map(|(&i, d)| Ran {
            case: keys[i].0,
            dr: keys[i].1,
            variant: keys[i].2,
            done: d,
        })
        .collect();
    let out_dir = root.join(if opts.quick {
        "reports/stabilisation-quick"
    } else {
        "reports/stabilisation"
    });
    std::fs::create_dir_all(root.join("reports")).map_err(|e| e.to_string())?;
    let total = start.elapsed().as_secs_f64();
    let mut targets = Vec::new();
    isph_io::publish_dir(&out_dir, |tmp| -> Result<(), Box<dyn std::error::Error>> {
        targets = write_report(tmp, root, &spec, &ran, &references, opts, total)?;
        Ok(())
    })
    .map_err(|e| format!("cannot write {}: {e}", out_dir.display()))?;
    Ok(StabilisationReport {
        readme: out_dir.join("README.md"),
        targets,
        wall_s: total,
    })
}

fn runs_of<'a>(
    spec: &'a StudySpec,
    ran: &'a [Ran],
    case: usize,
    dr: f64,
) -> Vec<(&'a VariantSpec, &'a Done)> {
    let mut v: Vec<(usize, &Done)> = ran
        .iter()
        .filter(|r| r.case == case && r.dr == dr)
        .map(|r| (r.variant, &r.done))
        .collect();
    v.sort_by_key(|p| p.0);
    v.into_iter().map(|(i, d)| (&spec.variants[i], d)).collect()
}

fn scheme_text(d: &Done) -> String {
    let Some(o) = d.ok() else {
        return "n/a".into();
    };
    let s = &o.summary.scheme;
    use isph_solver::scheme::{FreeSurface, PpeSource, Shifting};
    let fs = match s.free_surface {
        FreeSurface::Density { beta } => format!("density (beta {beta})"),
        FreeSurface::Divergence { threshold } => format!("divergence (< {threshold})"),
    } + match s.free_surface_pressure {
        isph_solver::FreeSurfacePressure::Zero => "",
        isph_solver::FreeSurfacePressure::AirGhost => ", air ghosts at p = 0",
    };
    let src = match s.ppe_source {
        PpeSource::DensityInvariant => "density_invariant".to_string(),
        PpeSource::DivergenceFree => "divergence_free".to_string(),
        PpeSource::Mixed { relaxation } => format!("mixed (relaxation {relaxation})"),
        PpeSource::Split { relaxation } => format!("split (relaxation {relaxation})"),
    };
    // Every parameter of the shift as the summary holds it.
    let sh = match s.shifting {
        Shifting::None => "none".to_string(),
        other => serde_json::to_value(other)
            .ok()
            .and_then(|v| v.as_object().cloned())
            .map(|o| {
                o.iter()
                    .map(|(k, v)| format!("{k} {v}"))
                    .collect::<Vec<_>>()
                    .join(", ")
                    .replace('"', "")
            })
            .unwrap_or_else(|| format!("{other:?}")),
    };
    format!(
        "{:?} | {fs} | {src} | {:?} | {} | {sh}",
        s.preset, s.pressure_gradient, s.kernel_correction
    )
    .to_lowercase()
}

#[allow(clippy::too_many_arguments)]
fn write_report(
    dir: &Path,
    root: &Path,
    spec: &StudySpec,
    ran: &[Ran],
    references: &HashMap<usize, Vec<(f64, f64)>>,
    opts: &StabilisationOptions,
    total_wall_s: f64,
) -> Result<Vec<String>, Box<dyn std::error::Error>> {
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    let base = spec.variants[0].name.clone();
    let stab = spec
        .variants
        .iter()
        .find(|v| v.name == "stabilised")
        .map(|v| v.name.clone());
    let built = isph_solver::source::source_hash_hex();
    let on_disk = format!(
        "{:016x}",
        isph_solver::source::source_hash_on_disk(&root.join("crates/solver"))
    );
    let mut md = String::new();
    let mut csv = String::from("case,dr_m,variant,metric,value\n");
    let _ = writeln!(
        md,
        "# Stabilisation: the paper scheme, one option at a time, the stabilised preset\n"
    );
    let _ = writeln!(
        md,
        "Written by `cargo xtask stabilisation{}` on {}{} from `studies/stabilisation.toml` \
         ({}). Every number below was computed by the runs of this report; \
         `stabilisation.csv` holds them all, `figures/` the plots.\n",
        if opts.quick { " --quick" } else { "" },
        utc_now(),
        if opts.quick {
            " (**quick mode**: the quick spacings and end times; the full report is \
             `reports/stabilisation/`)"
        } else {
            ""
        },
        spec.description
    );
    let _ = writeln!(
        md,
        "- solver source hash (built into the binary that ran): `{built}`{}\n\
         - solver version: `{}`\n- machine: {}\n\
         - {} runs, fanned out over the CPUs with one thread each (`team::fan_out`), so a \
         run's wall time is one thread's with another run beside it; total wall time {} s\n\
         - cubic kernel, h = 1.2 dr, every scene's numerics except the overrides listed\n",
        if on_disk == built {
            " (the same as the checkout's on disk when the report was written)".to_string()
        } else {
            format!(
                " (**the checkout's solver on disk was `{on_disk}` when the report was written**: \
                 it was edited after the build)"
            )
        },
        isph_solver::SOLVER_VERSION,
        machine(),
        ran.len(),
        f(total_wall_s, 0)
    );

    // Tables per case and spacing.
    let mut sections = String::new();
    let mut tables: Vec<(usize, f64, Table)> = Vec::new();
    for (ci, c) in spec.cases.iter().enumerate() {
        let spacings = c.spacings(opts.quick);
        for &dr in &spacings {
            let runs = runs_of(spec, ran, ci, dr);
            if runs.is_empty() {
                continue;
            }
            let first = runs[0].1;
            let end = c.end(opts.quick);
            let _ = writeln!(sections, "## {}, dr = {dr} m\n", c.title);
            let table = match c.kind {
                CaseKind::StillWater => {
                    let s = first.scene();
                    let _ = writeln!(
                        sections,
                        "`{}` ({} overrides: {}) to t = {end} s, snapshots every {} s. \
                         The stress report's still-water measures: bottom pressure from the \
                         `bottom_centre` sensor against rho0 g H = {} Pa; speeds from the \
                         snapshots (fastest and mass-weighted RMS of the fluid), **after \
                         settling** = t >= {} s; **closest pair** = the smallest distance \
                         between two fluid particles at the last snapshot, over dr; **drift** = \
                         mean error over the last {} s minus that over the first settled {} s \
                         (percentage points of rho0 g H); **bounded** = the stress report's \
                         definition (1 = yes).\n",
                        c.scene,
                        c.key,
                        if c.overrides.is_empty() {
                            "none".into()
                        } else {
                            c.overrides.join(", ")
                        },
                        c.snapshot_interval_s.unwrap_or(f64::NAN),
                        f(
                            s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * s.column.height_m,
                            1
                        ),
                        c.settle(),
                        c.window(opts.quick),
                        c.window(opts.quick),
                    );
                    still_table(c, &runs, opts.quick)
                }
                CaseKind::DamBreak => {
                    let reference = references.get(&ci).cloned().unwrap_or_default();
                    let _ = writeln!(
                        sections,
                        "`{}` to t = {end} s. **Outside the main body**: fluid particles not \
                         connected to the largest group, where chains of fluid particles closer \
                         than 1.5 dr connect; **closest pair** at the same snapshot; **pressure \
                         noise**: RMS of `{}` about its centred 9-sample (45 ms) moving average \
                         for t >= {} s (the stress report's measure), over rho0 g H of the column \
                         (H = {} m); **front MRE** against `{}` ({} points short of the right \
                         wall, less those fixed by the initial condition as in the studies, the \
                         model interpolated at their times; docs/method.md eq. 20); \
                         **free-surface particles**: fluid particles marked free surface at each \
                         snapshot. µs per particle-step = wall time / (steps x all particles).\n",
                        c.scene,
                        c.pressure_sensor.clone().unwrap_or_default(),
                        c.noise_after_s.unwrap_or(0.35),
                        first.scene().column.height_m,
                        c.front_reference.clone().unwrap_or_default(),
                        reference.len(),
                    );
                    dam_table(c, &runs, &reference)
                }
            };
            let _ = writeln!(sections, "{}", table.markdown());
            let _ = writeln!(
                sections,
                "Each option's effect (ratio or difference to the `{base}` row):\n\n{}",
                table.effects()
            );
            let faults: Vec<String> = runs
                .iter()
                .filter_map(|(v, d)| match &d.out {
                    Ok(o) => o
                        .fault
                        .as_ref()
                        .map(|fl| format!("- `{}`: fault: {fl}", v.name)),
                    Err(e) => Some(format!("- `{}`: refused: {e}", v.name)),
                })
                .collect();
            if !faults.is_empty() {
                let _ = writeln!(
                    sections,
                    "Faults (a result, not an error of the task; measures cover what the run \
                     reached):\n\n{}\n",
                    faults.join("\n")
                );
            }
            for (v, _, vals) in &table.rows {
                for (col, val) in table.cols.iter().zip(vals) {
                    let _ = writeln!(csv, "{},{dr},{v},{},{val}", c.key, col.key);
                }
            }
            // Figures.
            if let Some(st) = &stab {
                let pick = |name: &str| runs.iter().find(|r| r.0.name == name).map(|r| r.1);
                if let (Some(p), Some(s)) = (pick(&base), pick(st)) {
                    match c.kind {
                        CaseKind::StillWater => {
                            let file = format!("{}_bottom_pressure_dr{dr}.png", c.key);
                            still_figure(&figs.join(&file), c, p, s, &base, st, opts.quick)?;
                            let _ = writeln!(
                                sections,
                                "![bottom pressure, {base} and {st}](figures/{file})\n"
                            );
                        }
                        CaseKind::DamBreak if dr == min_of(&spacings) => {
                            let file = format!("{}_snapshots_dr{dr}.png", c.key);
                            snapshot_figure(&figs.join(&file), c, p, s, &base, st)?;
                            let _ = writeln!(
                                sections,
                                "Snapshots at the photograph times, `{base}` (left) and `{st}` \
                                 (right), particles coloured by pressure (one colour scale):\n\n\
                                 ![snapshots, {base} and {st}](figures/{file})\n"
                            );
                        }
                        CaseKind::DamBreak => {}
                    }
                }
            }
            tables.push((ci, dr, table));
        }
    }

    // Targets.
    let (target_md, lines) = targets(spec, &tables, &base, stab.as_deref(), opts.quick);
    let _ = writeln!(md, "{target_md}");

    // Variants as run.
    let _ = writeln!(
        md,
        "## Variants\n\nThe first is the baseline of every comparison. The scheme as run is \
         read back from the run's summary (`summary.scheme`), at the first case's first \
         spacing.\n\n| variant | overrides | preset | free surface | PPE source | pressure \
         gradient | kernel correction | shifting |\n|---|---|---|---|---|---|---|---|"
    );
    for (vi, v) in spec.variants.iter().enumerate() {
        let d = ran.iter().find(|r| r.variant == vi && r.case == 0);
        let _ = writeln!(
            md,
            "| `{}` | {} | {} |",
            v.name,
            if v.overrides.is_empty() {
                "none".to_string()
            } else {
                v.overrides
                    .iter()
                    .map(|o| format!("`{o}`"))
                    .collect::<Vec<_>>()
                    .join(", ")
            },
            d.map_or("not run".into(), |r| scheme_text(&r.done))
        );
    }
    let _ = writeln!(md);
    md.push_str(&sections);
    isph_io::write_atomic(&dir.join("stabilisation.csv"), csv.as_bytes())?;
    isph_io::write_atomic(&dir.join("README.md"), md.as_bytes())?;
    Ok(lines)
}

fn min_of(v: &[f64]) -> f64 {
    v.iter().copied().fold(f64::INFINITY, f64::min)
}

/// The targets of issue 10 that these runs measure, for both presets.
fn targets(
    spec: &StudySpec,
    tables: &[(usize, f64, Table)],
    base: &str,
    stab: Option<&str>,
    quick: bool,
) -> (String, Vec<String>) {
    let mut md = String::from("## Targets of issue 10\n\n");
    let _ = writeln!(
        md,
        "The issue's targets for the stabilised preset that these runs measure, with the \
         value of both presets{}. Targets measured elsewhere: the CFL sweep, the 4x finer \
         column, the 5 s long run (`cargo xtask stress`, both presets), the Lobovsky wall \
         pressure (`cargo xtask study validation`, both presets), convergence to itself (the \
         convergence study with `numerics.scheme` overridden), the bench's cost at dr = \
         0.003. Why the stabilised preset misses the targets it misses, measured: \
         docs/stabilisation.md, \"The targets the stabilised preset misses, and why\".\n",
        if quick {
            " (**quick mode: shorter still water and dr = 0.006 only, so these are not the \
             issue's conditions**)"
        } else {
            ""
        }
    );
    let Some(stab) = stab else {
        md.push_str("No `stabilised` variant in the study file: no targets.\n");
        return (md, Vec::new());
    };
    let _ = writeln!(
        md,
        "| target | bound | `{base}` | verdict | `{stab}` | verdict |\n|---|---|---|---|---|---|"
    );
    let mut lines = Vec::new();
    let mut row = |what: String, bound: Bound, p: f64, s: f64, pv: String, sv: String| {
        let b = match bound {
            Bound::AtMost(x) => format!("<= {x}"),
            Bound::AtLeast(x) => format!(">= {x}"),
        };
        let _ = writeln!(md, "| {what} | {b} | {} | {pv} | {} | {sv} |", g3(p), g3(s));
        lines.push(format!(
            "{what}: {base} {} ({pv}), {stab} {} ({sv})",
            g3(p),
            g3(s)
        ));
    };
    let find = |kind: CaseKind| -> Option<&(usize, f64, Table)> {
        // The finest spacing of the first case of that kind.
        let ci = spec.cases.iter().position(|c| c.kind == kind)?;
        tables
            .iter()
            .filter(|t| t.0 == ci)
            .min_by(|a, b| a.1.total_cmp(&b.1))
    };
    if let Some((ci, dr, t)) = find(CaseKind::StillWater) {
        let at = format!("still water, dr = {dr}, {} s", spec.cases[*ci].end(quick));
        for (key, what, bound, abs) in [
            (
                "vmax_settled_over_sqrt_gh",
                "fastest particle after settling / sqrt(gH)",
                Bound::AtMost(0.05),
                false,
            ),
            (
                "vrms_settled_over_sqrt_gh",
                "RMS speed after settling / sqrt(gH)",
                Bound::AtMost(0.01),
                false,
            ),
            (
                "closest_pair_end_dr",
                "closest pair / dr",
                Bound::AtLeast(0.5),
                false,
            ),
            (
                "max_sample_error_pct",
                "largest single bottom-pressure sample error (%)",
                Bound::AtMost(10.0),
                false,
            ),
            (
                "drift_pct",
                "|drift| of the bottom-pressure error (points)",
                Bound::AtMost(1.0),
                true,
            ),
        ] {
            let g = |v: &str| {
                let x = t.value(v, key);
                if abs {
                    x.abs()
                } else {
                    x
                }
            };
            let (p, s) = (g(base), g(stab));
            row(
                format!("{at}: {what}"),
                bound,
                p,
                s,
                verdict(p, bound),
                verdict(s, bound),
            );
        }
    }
    if let Some((ci, dr, t)) = find(CaseKind::DamBreak) {
        let c = &spec.cases[*ci];
        let at = format!("experiment 1, dr = {dr}");
        for &tt in &c.connected_at_s {
            let key = format!("outside_pct_t{tt}");
            let (p, s) = (t.value(base, &key), t.value(stab, &key));
            let b = Bound::AtMost(1.0);
            let name = t
                .cols
                .iter()
                .find(|c| c.key == key)
                .map_or(key.clone(), |c| c.head.clone());
            row(
                format!("{at}: {name}"),
                b,
                p,
                s,
                verdict(p, b),
                verdict(s, b),
            );
        }
        // Noise: at least 3x lower than the paper's.
        let (p, s) = (
            t.value(base, "pressure_noise_rho_g_h"),
            t.value(stab, "pressure_noise_rho_g_h"),
        );
        let b = Bound::AtLeast(3.0);
        row(
            format!("{at}: right-wall pressure noise (rho0 g H); the bound is on `{base}` noise / this noise"),
            b,
            p,
            s,
            "the reference".into(),
            format!("ratio {}: {}", f(p / s, 2), verdict(p / s, b)),
        );
        // Cost per particle-step at most 1.3x the paper's.
        let (p, s) = (
            t.value(base, "us_per_particle_step"),
            t.value(stab, "us_per_particle_step"),
        );
        let b = Bound::AtMost(1.3);
        row(
            format!("{at}: µs per particle-step (one thread, beside another run); the bound is on this / `{base}`"),
            b,
            p,
            s,
            "the reference".into(),
            format!("ratio {}: {}", f(s / p, 2), verdict(s / p, b)),
        );
        let (p, s) = (t.value(base, "wall_s"), t.value(stab, "wall_s"));
        let b = Bound::AtMost(30.0);
        row(
            format!("{at}: wall time to 1 s (s; here one thread beside another run, the bench measures it on the whole machine)"),
            b,
            p,
            s,
            "not comparable: one thread beside another run (the bench measures it)".into(),
            "not comparable: one thread beside another run (the bench measures it)".into(),
        );
    }
    (md, lines)
}

fn still_figure(
    path: &Path,
    c: &CaseSpec,
    paper: &Done,
    stab: &Done,
    pn: &str,
    sn: &str,
    quick: bool,
) -> Result<(), Box<dyn std::error::Error>> {
    let series = |d: &Done| {
        still_water(d, c.settle(), c.window(quick))
            .map(|w| w.err)
            .unwrap_or_default()
    };
    let (a, b) = (series(paper), series(stab));
    let lim = a
        .iter()
        .chain(&b)
        .map(|p| p.1.abs())
        .filter(|v| v.is_finite())
        .fold(1.0, f64::max)
        * 1.05;
    let panel = |name: &str, pts: Vec<(f64, f64)>, k: usize| Panel {
        title: format!("bottom pressure error, {name}"),
        x_desc: "t (s)".into(),
        y_desc: "(p - rho0 g H) / rho0 g H (%)".into(),
        lines: vec![Line::new(name, pts, k)],
        y_range: Some((-lim, lim)),
        ..Panel::fitted()
    };
    line_panels(path, &[panel(pn, a, 0), panel(sn, b, 1)], (620, 400))
}

fn snapshot_figure(
    path: &Path,
    c: &CaseSpec,
    paper: &Done,
    stab: &Done,
    pn: &str,
    sn: &str,
) -> Result<(), Box<dyn std::error::Error>> {
    let s = paper.scene();
    let l = s.column.width_m;
    let to_t = |t: f64| t * (2.0 * s.fluid.gravity_m_s2 / l).sqrt();
    let mut panels: Vec<SnapshotPanel> = Vec::new();
    for &t in &s.snapshots.times_s {
        for (name, d) in [(pn, paper), (sn, stab)] {
            let pts = snapshot_at(&d.snapshots, t)
                .map(|sn| {
                    (0..sn.x.len())
                        .filter(|&i| sn.kind[i] != ParticleKind::Dummy)
                        .map(|i| {
                            (
                                sn.x[i],
                                sn.y[i],
                                sn.pressure[i],
                                sn.kind[i] == ParticleKind::Fluid,
                            )
                        })
                        .collect()
                })
                .unwrap_or_default();
            let title = match snapshot_at(&d.snapshots, t) {
                Some(_) => format!("{name}, T = {} (t = {t} s)", f(to_t(t), 1)),
                None => format!("{name}, T = {}: not reached", f(to_t(t), 1)),
            };
            panels.push((title, pts));
        }
    }
    snapshot_grid(
        path,
        &format!("{}, dr = {} m: {pn} and {sn}", c.title, paper.dr()),
        &panels,
        2,
        (s.tank.length_m / l, s.tank.height_m / l),
        l,
    )
}

#[cfg(test)]
mod tests {

    #[test]
    fn a_snapshot_is_found_at_its_time_or_the_first_step_past_it() {
        let at = |t: f64| Snapshot {
            t_s: t,
            id: vec![],
            kind: vec![],
            x: vec![],
            y: vec![],
            vx: vec![],
            vy: vec![],
            pressure: vec![],
            density: vec![],
            free_surface: vec![],
        };
        let landed = [at(0.2), at(0.3)];
        assert_eq!(snapshot_at(&landed, 0.3).map(|s| s.t_s), Some(0.3));
        // interpolated sampling: written at the first step past the time
        let past = [at(0.20031), at(0.30042)];
        assert_eq!(snapshot_at(&past, 0.3).map(|s| s.t_s), Some(0.30042));
        assert_eq!(snapshot_at(&past, 0.2).map(|s| s.t_s), Some(0.20031));
        // never one from before the time, nor one far after it
        assert!(snapshot_at(&[at(0.29)], 0.3).is_none());
        assert!(snapshot_at(&[at(0.31)], 0.3).is_none());
    }
    use super::*;

    #[test]
    fn connected_groups_of_a_hand_built_point_set() {
        // A 5 x 4 block at spacing 1, a pair 3 away from it, a lone point:
        // links shorter than 1.5 connect the block (diagonals 1.41 too).
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..5 {
            for j in 0..4 {
                x.push(i as f64);
                y.push(j as f64);
            }
        }
        x.extend([8.0, 9.2, 20.0]);
        y.extend([0.0, 0.0, 20.0]);
        assert_eq!(connected_sizes(&x, &y, 1.5), vec![20, 2, 1]);
        // A chain of links each shorter than 1.5 is one group, however long.
        let cx: Vec<f64> = (0..50).map(|k| 1.4 * k as f64).collect();
        let cy = vec![0.0; 50];
        assert_eq!(connected_sizes(&cx, &cy, 1.5), vec![50]);
        // Exactly 1.5 apart is not connected.
        assert_eq!(connected_sizes(&[0.0, 1.5], &[0.0, 0.0], 1.5), vec![1, 1]);
        assert!(connected_sizes(&[], &[], 1.5).is_empty());
    }

    #[test]
    fn body_stats_count_the_particles_outside_and_the_closest_pair() {
        let dr = 0.01;
        let mut s = Snapshot::default();
        let mut push = |x: f64, y: f64, kind: ParticleKind, fs: bool| {
            s.id.push(s.id.len() as u32);
            s.kind.push(kind);
            s.x.push(x);
            s.y.push(y);
            s.vx.push(0.0);
            s.vy.push(0.0);
            s.pressure.push(0.0);
            s.density.push(1000.0);
            s.free_surface.push(fs);
        };
        // 9 x 10 fluid block, the top row free surface; one droplet away;
        // wall particles next to the droplet do not connect it.
        for i in 0..9 {
            for j in 0..10 {
                push(i as f64 * dr, j as f64 * dr, ParticleKind::Fluid, j == 9);
            }
        }
        push(0.5, 0.5, ParticleKind::Fluid, true);
        push(0.51, 0.5, ParticleKind::Wall, false);
        // One particle of the block pushed to 0.25 dr of its neighbour.
        s.x[0] = 0.75 * dr;
        let b = body_stats(&s, dr);
        assert_eq!(b.fluid, 91);
        assert!(
            (b.outside_pct - 100.0 / 91.0).abs() < 1e-12,
            "{}",
            b.outside_pct
        );
        assert!((b.closest_dr - 0.25).abs() < 1e-9, "{}", b.closest_dr);
        assert_eq!(b.free_surface, 10);
    }

    #[test]
    fn mre_of_a_known_offset_and_the_reference_units() {
        // Model x = 2 t; reference 10 % above at t = 1, 2, exact at 3; one
        // point outside the model's span is left out.
        let model: Vec<(f64, f64)> = (0..31).map(|k| (0.1 * k as f64, 0.2 * k as f64)).collect();
        let reference = vec![(1.0, 2.2), (2.0, 4.4), (3.0, 6.0), (5.0, 10.0)];
        let (m, n) = mre_pct(&model, &reference);
        assert_eq!(n, 3);
        let want = (0.2 / 2.2 + 0.4 / 4.4) / 3.0 * 100.0;
        assert!((m - want).abs() < 1e-9, "{m} vs {want}");
        // T in sqrt(L/2g), Z in L; points at or past the wall dropped, and
        // the point at T = 0, fixed by the initial condition.
        let dir = std::env::temp_dir().join(format!("isph-stab-ref-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("front.csv");
        std::fs::write(&p, "# comment\nT,Z\n0.0,1.0\n1.0,2.0\n2.0,3.0\n3.0,4.0\n").unwrap();
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let scene =
            isph_io::load_scene(&root.join("studies/scenes/koshizuka_oka_1996.toml")).unwrap();
        let (l, g) = (scene.column.width_m, scene.fluid.gravity_m_s2);
        assert!((l - 0.146).abs() < 1e-12 && (scene.tank.length_m - 4.0 * l).abs() < 1e-12);
        let r = read_front_reference(&p, &scene).unwrap();
        assert_eq!(
            r.len(),
            2,
            "T = 0 is the initial state and Z = 4 the wall: dropped"
        );
        assert!((r[0].0 - (l / (2.0 * g)).sqrt()).abs() < 1e-12);
        assert!((r[1].0 - 2.0 * (l / (2.0 * g)).sqrt()).abs() < 1e-12);
        assert!((r[1].1 - 3.0 * l).abs() < 1e-12);
        std::fs::write(&p, "T,X\n0,1\n").unwrap();
        let e = read_front_reference(&p, &scene).unwrap_err();
        assert!(e.contains("no column 'Z'"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn effects_are_ratios_or_differences_to_the_first_row() {
        let t = Table {
            cols: vec![col("a", "a", 2, Cmp::Ratio), col("b", "b", 2, Cmp::Diff)],
            rows: vec![
                ("paper".into(), "ok".into(), vec![2.0, 1.0]),
                ("x".into(), "ok".into(), vec![1.0, 3.5]),
            ],
        };
        let e = t.effects();
        assert!(e.contains("| `x` | x0.50 | +2.50 |"), "{e}");
        assert_eq!(t.value("x", "b"), 3.5);
        assert!(t.value("y", "b").is_nan());
        assert_eq!(verdict(0.5, Bound::AtMost(1.0)), "met");
        assert!(verdict(3.0, Bound::AtMost(1.0)).contains("missed** by 2.00 (3.00x"));
        assert!(verdict(0.2, Bound::AtLeast(0.5)).contains("missed** by 0.300"));
        assert_eq!(g3(0.0123456), "0.0123");
        assert_eq!(g3(123.456), "123");
        assert_eq!(g3(1.5e-5), "1.50e-5");
        assert_eq!(g3(f64::NAN), "n/a");
    }

    #[test]
    fn the_shipped_study_file_is_valid() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let spec = load_spec(&root.join("studies/stabilisation.toml")).unwrap();
        assert_eq!(spec.variants[0].name, "paper");
        assert!(spec.variants[0].overrides.is_empty());
        assert_eq!(spec.variants.last().unwrap().name, "stabilised");
        assert_eq!(spec.variants.len(), 15);
        for c in &spec.cases {
            let scene = root.join("studies").join(&c.scene);
            for v in &spec.variants {
                let mut sets = c.overrides.clone();
                sets.extend(v.overrides.iter().cloned());
                let s = load(&root.join("studies"), &c.scene, &sets)
                    .unwrap_or_else(|e| panic!("{} {}: {e}", scene.display(), v.name));
                // The preset's CFL against the paper's, side by side.
                let cfl = s.numerics.cfl_number();
                match v.name.as_str() {
                    "stabilised" => assert_eq!(cfl, isph_solver::scene::STABILISED_CFL),
                    "stabilised+cfl=0.2" => assert_eq!(cfl, 0.2),
                    _ => {}
                }
            }
        }
    }

    #[test]
    fn a_bad_study_file_names_every_problem() {
        let dir = std::env::temp_dir().join(format!("isph-stab-spec-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("s.toml");
        std::fs::write(
            &p,
            "name = \"s\"\ndescription = \"d\"\n\
             [[variant]]\nname = \"a\"\noverrides = [\"nokey\"]\n\
             [[variant]]\nname = \"a\"\n\
             [[case]]\nkey = \"w\"\nkind = \"still_water\"\ntitle = \"t\"\nscene = \"x.toml\"\n\
             spacings_m = [0.0]\nend_time_s = 1.0\n",
        )
        .unwrap();
        let e = load_spec(&p).unwrap_err();
        assert!(e.contains("s.toml"), "{e}");
        assert!(e.contains("listed twice"), "{e}");
        assert!(e.contains("not of the form key=value"), "{e}");
        assert!(e.contains("positive spacings"), "{e}");
        assert!(e.contains("snapshot_interval_s"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
