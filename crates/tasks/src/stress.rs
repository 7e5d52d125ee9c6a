//! `cargo xtask stress`: where the solver's numerics hold and where they
//! fail, measured. Runs the stress cases with the solver directly (rayon over
//! cases) and writes `reports/stress/` (`README.md`, `stress.csv`, figures)
//! as one folder that appears complete or not at all.
//!
//! Sections: still water for 10 s; a CFL sweep with a stated stability
//! definition; the energy budget of the dam break; a long run to 5 s; harder
//! scenes (studies/scenes/stress/*.toml); PPE tolerance and free-surface beta
//! sweeps.

use crate::observe::{SnapStats, Watcher};
use crate::plots::{line_panels, Line, Panel};
use isph_solver::kernel::CubicSpline;
use isph_solver::scene::PressureSensor;
use isph_solver::{KernelKind, ParticleKind, RunOutput, RunSettings, Scene, Snapshot};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What `cargo xtask stress` was asked.
#[derive(Clone, Debug, Default)]
pub struct StressOptions {
    /// Shorter end times and fewer sweep points (a minute or two), written to
    /// `reports/stress-quick/`.
    pub quick: bool,
    /// The scheme preset(s) every case runs with.
    pub scheme: SchemeChoice,
}

/// Which presets `cargo xtask stress` runs (`--scheme`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum SchemeChoice {
    Paper,
    Stabilised,
    /// Both, the paper's report with a side-by-side table at its top.
    #[default]
    Both,
}

impl SchemeChoice {
    /// "paper", "stabilised" or "both".
    pub fn parse(text: &str) -> Result<SchemeChoice, String> {
        match text {
            "paper" => Ok(SchemeChoice::Paper),
            "stabilised" => Ok(SchemeChoice::Stabilised),
            "both" => Ok(SchemeChoice::Both),
            _ => Err(format!(
                "unknown scheme `{text}`: expected paper, stabilised or both"
            )),
        }
    }
    fn presets(self) -> &'static [&'static str] {
        match self {
            SchemeChoice::Paper => &["paper"],
            SchemeChoice::Stabilised => &["stabilised"],
            SchemeChoice::Both => &["paper", "stabilised"],
        }
    }
}

/// The headline numbers of a stress run of one preset.
#[derive(Clone, Debug)]
pub struct StressReport {
    /// `numerics.scheme` of every case.
    pub preset: String,
    pub out_dir: PathBuf,
    pub readme: PathBuf,
    /// Largest CFL number of the sweep such that it and every smaller one
    /// are stable (definition in the report); None if even the smallest is not.
    pub largest_stable_cfl: Option<f64>,
    /// Still water: change of the bottom pressure error (percentage points of
    /// rho0 g H) from the first settled second to the last second.
    pub hydrostatic_drift_pct: f64,
    /// Still water: largest |bottom pressure error| after settling (% of rho0 g H).
    pub hydrostatic_max_error_pct: f64,
    /// Dam break in the closed (0.6 m walls) tank: largest growth of total
    /// mechanical energy over its initial value (%; negative: it never grew).
    pub energy_max_growth_pct: f64,
    /// The same in the paper's tank, counting the energy of removed water.
    pub energy_max_growth_open_pct: f64,
    /// Harder scenes: (scene, outcome in words).
    pub harder: Vec<(String, String)>,
    /// The side-by-side measures of the "Both presets" table.
    pub side: Side,
    pub wall_s: f64,
}

/// The headline measures of one preset, as the "Both presets" table shows them.
#[derive(Clone, Debug, Default)]
pub struct Side {
    pub still_bounded: Option<bool>,
    pub vmax_settled_over_sqrt_gh: f64,
    pub vrms_settled_over_sqrt_gh: f64,
    pub closest_pair_end_dr: f64,
    pub max_sample_error_pct: f64,
    pub drift_pct: f64,
    pub largest_stable_cfl: Option<f64>,
    /// Smallest CFL of the sweep that is stable (by the same definition).
    pub smallest_stable_cfl: Option<f64>,
    pub long_settled: Option<bool>,
    pub fine_outcome: String,
    pub fine_wall_s: f64,
    pub fine_memory_mb: Option<f64>,
}

impl StressReport {
    /// The closing lines `cargo xtask stress` prints.
    pub fn headline(&self) -> String {
        let mut s = format!("preset {}: report {}\n", self.preset, self.readme.display());
        let _ = writeln!(
            s,
            "largest stable CFL: {}",
            self.largest_stable_cfl
                .map_or("none".to_string(), |c| c.to_string())
        );
        let _ = writeln!(
            s,
            "still water: bottom pressure drift {:.3} percentage points of rho0 g H \
             (largest single-sample error {:.2} %)",
            self.hydrostatic_drift_pct, self.hydrostatic_max_error_pct
        );
        let _ = writeln!(
            s,
            "energy budget: max growth of total mechanical energy {:.3e} % (closed tank), \
             {:.3e} % (paper tank, removed water counted)",
            self.energy_max_growth_pct, self.energy_max_growth_open_pct
        );
        for (scene, outcome) in &self.harder {
            let _ = writeln!(s, "  {scene}: {outcome}");
        }
        let _ = write!(s, "{:.0} s", self.wall_s);
        s
    }
}

// ---------------------------------------------------------------------------
// Stated tolerances (the report quotes each).

/// Stable: total mechanical energy never above (1 + this) times its initial value.
pub const ENERGY_TOL: f64 = 0.01;
/// Stable: front within this many spacings of the smallest-CFL run's front.
pub const FRONT_BAND_DR: f64 = 3.0;
/// Stable: water removed over the walls within this fraction of the fluid
/// particles of the smallest-CFL run's count.
pub const ESCAPE_TOL: f64 = 0.01;
/// Stable: the PPE met its tolerance on at least this fraction of steps.
pub const PPE_CONVERGED_MIN: f64 = 0.99;
/// Still water bounded: the bottom pressure error averaged over every window
/// (1 s; 0.2 s in quick mode) after settling within +- this (%). Single
/// samples spike higher (the density-invariant source), hence windows.
pub const HYDRO_ERR_TOL_PCT: f64 = 5.0;
/// Still water bounded: RMS spurious speed after settling below this fraction of sqrt(g H).
pub const HYDRO_SPEED_TOL: f64 = 0.05;
/// Still water bounded: nearest-neighbour spread (std / dr) at the end below this.
pub const HYDRO_NN_STD_TOL: f64 = 0.2;
/// Long run settled: kinetic energy below this fraction of the initial energy.
pub const SETTLED_KE_TOL: f64 = 0.01;
/// Long run settled: free-surface top heights within this many spacings (max - min).
pub const SETTLED_FLAT_DR: f64 = 4.0;

/// Time-step floor of the CFL sweep (s): 20x below the smallest regular
/// step of the sweep (CFL 0.05 at 3 m/s), so a runaway ends as a fault
/// instead of crawling on at microsecond steps.
pub const CFL_DT_FLOOR: f64 = 5e-6;

const HYDRO_DR: f64 = 0.004;
const EXP1_DR: f64 = 0.006;
const FINE_DR: f64 = 0.00075;

// ---------------------------------------------------------------------------
// Jobs.

#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub(crate) enum Section {
    Hydro,
    HydroSweep,
    Cfl,
    Energy,
    Long,
    Harder,
    Sweep,
    /// A case of another task (`cargo xtask stabilisation`).
    Study,
}

#[derive(Clone, Debug)]
pub(crate) struct Job {
    pub(crate) section: Section,
    pub(crate) label: String,
    /// The swept value, where there is one.
    pub(crate) param: Option<(String, f64)>,
    pub(crate) scene: Result<Scene, String>,
    pub(crate) settings: RunSettings,
    pub(crate) snapshot_interval: Option<f64>,
    pub(crate) disorder: bool,
    /// Scene file, for the harder scenes.
    pub(crate) file: Option<PathBuf>,
    /// Keep every snapshot of the run in `Done::snapshots`.
    pub(crate) keep_snapshots: bool,
    /// The scheme preset the stress task set (`numerics.scheme`), if any.
    pub(crate) preset: Option<&'static str>,
}

pub(crate) struct Done {
    pub(crate) job: Job,
    pub(crate) out: Result<RunOutput, String>,
    pub(crate) stats: Vec<SnapStats>,
    pub(crate) last: Option<Snapshot>,
    /// Every snapshot, when the job asked for them (`keep_snapshots`).
    pub(crate) snapshots: Vec<Snapshot>,
    pub(crate) wall_s: f64,
    pub(crate) rss_added_mb: Option<f64>,
}

impl Done {
    pub(crate) fn ok(&self) -> Option<&RunOutput> {
        self.out.as_ref().ok()
    }
    pub(crate) fn series(&self, name: &str) -> Vec<(f64, f64)> {
        self.ok().map(|o| series(o, name)).unwrap_or_default()
    }
    pub(crate) fn dr(&self) -> f64 {
        self.job.settings.spacing_m
    }
    pub(crate) fn scene(&self) -> &Scene {
        self.job.scene.as_ref().expect("a run implies a scene")
    }
}

pub(crate) fn series(out: &RunOutput, name: &str) -> Vec<(f64, f64)> {
    match out.probe_names.iter().position(|n| n == name) {
        Some(k) => out.samples.iter().map(|s| (s.t_s, s.values[k])).collect(),
        None => Vec::new(),
    }
}

pub(crate) fn load(root: &Path, rel: &str, sets: &[String]) -> Result<Scene, String> {
    let overrides = sets
        .iter()
        .map(|s| isph_io::parse_override(s))
        .collect::<Result<Vec<_>, String>>()?;
    isph_io::load_scene_with_overrides(&root.join(rel), &overrides).map_err(|e| e.to_string())
}

pub(crate) fn settings(dr: f64, end: f64) -> RunSettings {
    RunSettings {
        spacing_m: dr,
        kernel: KernelKind::Cubic,
        end_time_s: Some(end),
    }
}

pub(crate) fn run_job(job: Job) -> Done {
    let start = Instant::now();
    let mut scene = match &job.scene {
        Ok(s) => s.clone(),
        Err(e) => {
            let e = e.clone();
            return Done {
                job,
                out: Err(e),
                stats: Vec::new(),
                last: None,
                snapshots: Vec::new(),
                wall_s: 0.0,
                rss_added_mb: None,
            };
        }
    };
    let dr = job.settings.spacing_m;
    let end = job.settings.end_time_s.unwrap_or(scene.end_time_s);
    // The run's end time is the scene's, so that snapshot times validate.
    scene.end_time_s = end;
    if let Some(every) = job.snapshot_interval {
        let n = (end / every + 1e-9).floor() as usize;
        // k * every may round a hair past the end time: clamp it there.
        scene.snapshots.times_s = (0..=n).map(|k| (k as f64 * every).min(end)).collect();
    }
    let h = scene.numerics.h_over_dr * dr;
    let mass = isph_solver::geometry::lattice_mass::<CubicSpline>(scene.fluid.density_kg_m3, dr, h);
    // Specific energies (mass 1); scaled by the particle mass afterwards.
    let mut w = Watcher::new(dr, scene.fluid.gravity_m_s2, 1.0, job.disorder);
    w.keep = job.keep_snapshots;
    let out = isph_solver::run(&scene, &job.settings, &mut w).map_err(|errs| {
        errs.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    });
    let mut stats = w.stats.clone();
    for s in &mut stats {
        s.removed_energy *= mass;
    }
    Done {
        rss_added_mb: w.rss_added_mb(),
        last: w.last.take(),
        snapshots: std::mem::take(&mut w.snapshots),
        job,
        out,
        stats,
        wall_s: start.elapsed().as_secs_f64(),
    }
}

// ---------------------------------------------------------------------------
// Measures.

/// Mean of the y of the points with x in [a, b].
pub(crate) fn mean_in(pts: &[(f64, f64)], a: f64, b: f64) -> f64 {
    let v: Vec<f64> = pts
        .iter()
        .filter(|(t, _)| *t >= a && *t <= b)
        .map(|p| p.1)
        .collect();
    if v.is_empty() {
        f64::NAN
    } else {
        v.iter().sum::<f64>() / v.len() as f64
    }
}

pub(crate) fn std_of(v: &[f64]) -> f64 {
    if v.len() < 2 {
        return f64::NAN;
    }
    let m = v.iter().sum::<f64>() / v.len() as f64;
    (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / (v.len() - 1) as f64).sqrt()
}

/// Least-squares slope of y over x.
pub(crate) fn slope(pts: &[(f64, f64)]) -> f64 {
    let n = pts.len() as f64;
    if pts.len() < 2 {
        return f64::NAN;
    }
    let mx = pts.iter().map(|p| p.0).sum::<f64>() / n;
    let my = pts.iter().map(|p| p.1).sum::<f64>() / n;
    let sxy: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let sxx: f64 = pts.iter().map(|p| (p.0 - mx) * (p.0 - mx)).sum();
    sxy / sxx
}

/// RMS of a series about its centred moving average over `half` samples
/// either side: the high-frequency part, i.e. the noise.
pub fn noise_rms(v: &[f64], half: usize) -> f64 {
    if v.len() < 2 * half + 1 {
        return f64::NAN;
    }
    let mut sum2 = 0.0;
    let mut n = 0;
    for i in half..v.len() - half {
        let avg = v[i - half..=i + half].iter().sum::<f64>() / (2 * half + 1) as f64;
        sum2 += (v[i] - avg).powi(2);
        n += 1;
    }
    (sum2 / n as f64).sqrt()
}

/// Total mechanical energy over time: (t, kinetic, potential, removed).
fn energy(d: &Done) -> Vec<(f64, f64, f64, f64)> {
    let ke = d.series("kinetic_energy_j_per_m");
    let pe = d.series("potential_energy_j_per_m");
    let mut out = Vec::new();
    let mut k = 0;
    for ((t, kv), (_, pv)) in ke.iter().zip(&pe) {
        while k + 1 < d.stats.len() && d.stats[k + 1].t_s <= t + 1e-9 {
            k += 1;
        }
        let removed = d
            .stats
            .get(k)
            .filter(|s| s.t_s <= t + 1e-9)
            .map_or(0.0, |s| s.removed_energy);
        out.push((*t, *kv, *pv, removed));
    }
    out
}

/// Largest growth of total energy (KE + PE + removed) over the initial (fraction).
fn max_growth(e: &[(f64, f64, f64, f64)]) -> f64 {
    let Some(first) = e.first() else {
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    // After the initial sample (where the growth is 0 by definition).
    e.iter()
        .skip(1)
        .map(|(_, k, p, r)| (k + p + r - e0) / e0)
        .fold(f64::NEG_INFINITY, f64::max)
}

/// Largest rise of the total energy over any interval, E(t) - min_{s<t} E(s),
/// over E0 (fraction): a local gain that the growth over E0 can hide.
fn max_rise(e: &[(f64, f64, f64, f64)]) -> f64 {
    let Some(first) = e.first() else {
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    let mut low = f64::INFINITY;
    let mut rise: f64 = 0.0;
    for (_, k, p, r) in e {
        let total = k + p + r;
        low = low.min(total);
        rise = rise.max(total - low);
    }
    rise / e0
}

/// Largest |front - reference front| over samples at the same times, while
/// the reference front is short of the right wall.
fn front_deviation(a: &[(f64, f64)], reference: &[(f64, f64)], wall_x: f64, dr: f64) -> f64 {
    let mut worst: f64 = 0.0;
    let mut n = 0;
    for ((ta, fa), (tb, fb)) in a.iter().zip(reference) {
        if (ta - tb).abs() > 1e-9 || *fb >= wall_x - 2.0 * dr {
            continue;
        }
        worst = worst.max((fa - fb).abs());
        n += 1;
    }
    if a.len() < reference.len() {
        // A run that stopped early has not followed the reference.
        return f64::INFINITY;
    }
    if n == 0 {
        f64::NAN
    } else {
        worst
    }
}

/// Top of the water in columns of width 2 dr across the tank (away from the
/// walls): (x centre, highest fluid y).
fn surface_tops(s: &Snapshot, length: f64, dr: f64) -> Vec<(f64, f64)> {
    let w = 2.0 * dr;
    let nb = (length / w).floor() as usize;
    let mut top = vec![f64::NEG_INFINITY; nb];
    for i in 0..s.x.len() {
        if s.kind[i] != ParticleKind::Fluid {
            continue;
        }
        let b = (s.x[i] / w).floor();
        if b >= 0.0 && (b as usize) < nb {
            let b = b as usize;
            top[b] = top[b].max(s.y[i]);
        }
    }
    (0..nb)
        .map(|b| ((b as f64 + 0.5) * w, top[b]))
        .filter(|(x, y)| y.is_finite() && *x > 4.0 * dr && *x < length - 4.0 * dr)
        .collect()
}

fn all_finite(out: &RunOutput) -> bool {
    out.samples
        .iter()
        .all(|s| s.t_s.is_finite() && s.values.iter().all(|v| v.is_finite()))
}

// ---------------------------------------------------------------------------
// Formatting.

pub(crate) fn f(v: f64, digits: usize) -> String {
    if v.is_nan() {
        return "n/a".into();
    }
    if v.is_infinite() {
        return if v > 0.0 { "inf".into() } else { "-inf".into() };
    }
    let s = format!("{v:.digits$}");
    if s.trim_start_matches('-')
        .chars()
        .all(|c| c == '0' || c == '.')
    {
        s.trim_start_matches('-').to_string()
    } else {
        s
    }
}

pub(crate) fn e3(v: f64) -> String {
    if v.is_finite() {
        format!("{v:.2e}")
    } else {
        f(v, 0)
    }
}

fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "**no**"
    }
}

fn case_hash(j: &Job) -> u64 {
    let text = format!(
        "{}|{}|{}|{:?}|{:?}",
        j.scene
            .as_ref()
            .map(|s| serde_json::to_string(s).unwrap_or_default())
            .unwrap_or_else(|e| e.clone()),
        j.settings.spacing_m,
        j.settings.kernel.name(),
        j.settings.end_time_s,
        j.snapshot_interval,
    );
    isph_harness::hash::fnv1a64(text.as_bytes())
}

pub(crate) use isph_harness::date::utc_now_minutes as utc_now;
pub(crate) use isph_harness::machine::one_line as machine;


/// Long-format rows of stress.csv: section, case, metric, value.
#[derive(Default)]
struct Csv(Vec<(String, String, String, f64)>);
impl Csv {
    fn put(&mut self, section: &str, case: &str, metric: &str, value: f64) {
        self.0
            .push((section.into(), case.into(), metric.into(), value));
    }
    fn text(&self) -> String {
        let mut s = String::from("section,case,metric,value\n");
        for (a, b, c, v) in &self.0 {
            let _ = writeln!(s, "{a},{b},{c},{v}");
        }
        s
    }
}

// ---------------------------------------------------------------------------
// The plan.

struct Plan {
    hydro_end: f64,
    hydro_snap: f64,
    hydro_settle: f64,
    hydro_sweep_end: f64,
    cfls: Vec<f64>,
    cfl_end: f64,
    energy_end: f64,
    long_end: f64,
    harder_cap: Option<f64>,
    /// End time of the fine column (replaces its scene's).
    fine_end: f64,
    sweep_end: f64,
    tols: Vec<f64>,
    betas: Vec<f64>,
}

impl Plan {
    fn new(quick: bool) -> Plan {
        if quick {
            Plan {
                hydro_end: 1.0,
                hydro_snap: 0.05,
                hydro_settle: 0.3,
                hydro_sweep_end: 0.5,
                cfls: vec![0.05, 0.2, 0.5, 1.0],
                cfl_end: 0.35,
                energy_end: 0.5,
                long_end: 1.0,
                harder_cap: Some(0.2),
                // One sample interval (0.005 s): the shortest end time allowed.
                fine_end: 0.005,
                sweep_end: 0.4,
                tols: vec![1e-3, 1e-6],
                betas: vec![0.95, 0.98],
            }
        } else {
            Plan {
                hydro_end: 10.0,
                hydro_snap: 0.1,
                hydro_settle: 0.5,
                hydro_sweep_end: 1.0,
                cfls: vec![0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.8, 1.0],
                cfl_end: 1.0,
                energy_end: 2.0,
                long_end: 5.0,
                harder_cap: None,
                // The target of issue 10: the 4x finer column runs to 0.1 s.
                fine_end: 0.1,
                sweep_end: 1.0,
                tols: vec![1e-2, 1e-3, 1e-4, 1e-6, 1e-8],
                betas: vec![0.9, 0.95, 0.98, 0.99],
            }
        }
    }
}

const HYDRO: &str = "studies/scenes/hydrostatic_tank.toml";
const EXP1: &str = "studies/scenes/koshizuka_oka_1996.toml";

fn jobs(root: &Path, p: &Plan, preset: &'static str) -> Vec<Job> {
    // Every scene of this preset's jobs gets `numerics.scheme = preset`.
    let load = |root: &Path, rel: &str, sets: &[String]| {
        let mut sets = sets.to_vec();
        sets.push(format!("numerics.scheme=\"{preset}\""));
        load(root, rel, &sets)
    };
    let mut v = Vec::new();
    let job = |section, label: String, scene, settings, snap| Job {
        section,
        label,
        param: None,
        scene,
        settings,
        snapshot_interval: snap,
        disorder: false,
        file: None,
        keep_snapshots: false,
        preset: Some(preset),
    };
    // Still water.
    let mut h = job(
        Section::Hydro,
        "still water".into(),
        load(root, HYDRO, &["probes.energy=true".into()]),
        settings(HYDRO_DR, p.hydro_end),
        Some(p.hydro_snap),
    );
    h.disorder = true;
    v.push(h);
    // Long run: experiment 1 as it is, plus a bottom pressure sensor mid-tank.
    let long_scene = load(root, EXP1, &["probes.energy=true".into()]).map(|mut s| {
        s.probes.pressure.push(PressureSensor {
            name: "bottom_mid".into(),
            x_m: 0.5 * s.tank.length_m,
            y_m: 0.0,
        });
        s
    });
    v.push(job(
        Section::Long,
        "experiment 1 to the end".into(),
        long_scene,
        settings(EXP1_DR, p.long_end),
        Some(0.005),
    ));
    // Energy budget in a closed tank (walls raised so no water leaves).
    v.push(job(
        Section::Energy,
        "closed tank (walls 0.6 m)".into(),
        load(
            root,
            EXP1,
            &["probes.energy=true".into(), "tank.height_m=0.6".into()],
        ),
        settings(EXP1_DR, p.energy_end),
        Some(0.005),
    ));
    // CFL sweep: dt_max raised to 0.01 s so that the CFL bound is the one
    // that binds in the surge (the force bound is 0.25 sqrt(h/g) = 6.8 ms).
    for &c in &p.cfls {
        let mut j = job(
            Section::Cfl,
            format!("cfl {c}"),
            load(
                root,
                EXP1,
                &[
                    "probes.energy=true".into(),
                    format!("numerics.cfl={c}"),
                    "numerics.dt_max_s=0.01".into(),
                    format!("numerics.dt_min_s={CFL_DT_FLOOR}"),
                ],
            ),
            settings(EXP1_DR, p.cfl_end),
            Some(0.005),
        );
        j.param = Some(("cfl".into(), c));
        v.push(j);
    }
    // Sweeps of the PPE tolerance and beta, on the dam break and still water.
    for (sec, rel, dr, end, extra) in [
        (Section::Sweep, EXP1, EXP1_DR, p.sweep_end, vec![]),
        (
            Section::HydroSweep,
            HYDRO,
            HYDRO_DR,
            p.hydro_sweep_end,
            vec![],
        ),
    ] {
        let mut points: Vec<(String, f64)> = p
            .tols
            .iter()
            .map(|t| ("numerics.ppe_tolerance".to_string(), *t))
            .collect();
        points.extend(
            p.betas
                .iter()
                .filter(|b| (**b - 0.98).abs() > 1e-12)
                .map(|b| ("numerics.free_surface_beta".to_string(), *b)),
        );
        for (key, val) in points {
            let mut sets: Vec<String> = extra.clone();
            sets.push(format!("{key}={val}"));
            let mut j = job(
                sec,
                format!("{key} = {val}"),
                load(root, rel, &sets),
                settings(dr, end),
                None,
            );
            j.param = Some((key, val));
            v.push(j);
        }
    }
    // Harder scenes (the fine column is run on its own, after the rest).
    for (name, dr) in [
        ("tall_column", EXP1_DR),
        ("fast_gate", EXP1_DR),
        ("obstacle", EXP1_DR),
        ("fine_column", FINE_DR),
    ] {
        let rel = format!("studies/scenes/stress/{name}.toml");
        let scene = load(root, &rel, &[]);
        let end = scene.as_ref().map(|s| s.end_time_s).unwrap_or(1.0);
        let end = match (name, p.harder_cap) {
            ("fine_column", _) => p.fine_end,
            (_, Some(cap)) => cap.min(end),
            _ => end,
        };
        let mut j = job(
            Section::Harder,
            name.into(),
            scene,
            settings(dr, end),
            Some(0.005),
        );
        j.file = Some(root.join(rel));
        v.push(j);
    }
    v
}

/// Run every stress case, for each preset asked, and write the reports:
/// the paper preset's in `reports/stress/` (with the "Both presets" table
/// at its top when both ran), the stabilised one's in its `stabilised/`.
pub fn run_stress(root: &Path, opts: &StressOptions) -> Result<Vec<StressReport>, String> {
    let start = Instant::now();
    let plan = Plan::new(opts.quick);
    let presets = opts.scheme.presets();
    let all: Vec<Job> = presets.iter().flat_map(|p| jobs(root, &plan, p)).collect();
    let (fine, rest): (Vec<Job>, Vec<Job>) = all
        .into_iter()
        .partition(|j| j.section == Section::Harder && j.label == "fine_column");
    let cpus = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    // Longest first, for a better balance.
    let mut order = rest;
    let cost = |j: &Job| {
        let end = j.settings.end_time_s.unwrap_or(1.0);
        let cfl = match &j.param {
            Some((k, v)) if k == "cfl" => 0.2 / v,
            _ => 1.0,
        };
        end * cfl / j.settings.spacing_m.powi(2)
    };
    order.sort_by(|a, b| cost(b).total_cmp(&cost(a)));
    eprintln!(
        "stress: {} cases ({}) on {cpus} threads, then the fine column alone",
        order.len(),
        presets.join(" and ")
    );
    // One case per CPU, each on one thread (see `fan_out`).
    let mut done: Vec<Done> = isph_solver::team::fan_out(&order, cpus, 1, |j| {
        let d = run_job(j.clone());
        eprintln!(
            "  {:<11} {:<40} {:>7.1} s{}",
            d.job.preset.unwrap_or(""),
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
    for j in fine {
        // Alone, with every CPU.
        let d = isph_solver::team::fan_out(&[j], 1, cpus, |j| run_job(j.clone()))
            .pop()
            .expect("one result");
        eprintln!(
            "  {:<11} {:<40} {:>7.1} s{}",
            d.job.preset.unwrap_or(""),
            d.job.label,
            d.wall_s,
            d.ok()
                .and_then(|o| o.fault.as_ref())
                .map(|f| format!("  fault: {f}"))
                .unwrap_or_default()
        );
        done.push(d);
    }
    let out_dir = root
        .join("reports")
        .join(if opts.quick { "stress-quick" } else { "stress" });
    let stab_dir = out_dir.join("stabilised");
    std::fs::create_dir_all(root.join("reports")).map_err(|e| e.to_string())?;
    let total = start.elapsed().as_secs_f64();
    let (paper, stab): (Vec<Done>, Vec<Done>) = done
        .into_iter()
        .partition(|d| d.job.preset == Some("paper"));
    let err =
        |dir: &Path, e: &dyn std::fmt::Display| format!("cannot write {}: {e}", dir.display());
    let mut reports = Vec::new();
    match opts.scheme {
        SchemeChoice::Stabilised => {
            // Only the subfolder is replaced; the paper's report stays.
            std::fs::create_dir_all(&out_dir).map_err(|e| err(&out_dir, &e))?;
            isph_io::publish_dir(&stab_dir, |tmp| -> Result<(), Box<dyn std::error::Error>> {
                let (r, md) =
                    write_report(tmp, &stab_dir, &stab, &plan, opts, "stabilised", total)?;
                let md = md.replacen(BOTH_MARK, STAB_NOTE, 1);
                isph_io::write_atomic(&tmp.join("README.md"), md.as_bytes())?;
                reports.push(r);
                Ok(())
            })
            .map_err(|e| err(&stab_dir, &e))?;
        }
        SchemeChoice::Paper | SchemeChoice::Both => {
            isph_io::publish_dir(&out_dir, |tmp| -> Result<(), Box<dyn std::error::Error>> {
                let (p, mut md) = write_report(tmp, &out_dir, &paper, &plan, opts, "paper", total)?;
                let sub = tmp.join("stabilised");
                if opts.scheme == SchemeChoice::Both {
                    std::fs::create_dir_all(&sub)?;
                    let (s, smd) =
                        write_report(&sub, &stab_dir, &stab, &plan, opts, "stabilised", total)?;
                    let smd = smd.replacen(BOTH_MARK, STAB_NOTE, 1);
                    isph_io::write_atomic(&sub.join("README.md"), smd.as_bytes())?;
                    md = md.replacen(BOTH_MARK, &both_table(&p, &s, opts.quick), 1);
                    reports.push(p);
                    reports.push(s);
                } else {
                    // Keep the stabilised report of an earlier run as it was.
                    let old = stab_dir.clone();
                    if old.is_dir() {
                        copy_dir(&old, &sub)?;
                    }
                    md = md.replacen(
                        BOTH_MARK,
                        "Paper preset only (`--scheme paper`); the stabilised preset's report in \
                         `stabilised/` is kept from an earlier run.\n\n",
                        1,
                    );
                    reports.push(p);
                }
                isph_io::write_atomic(&tmp.join("README.md"), md.as_bytes())?;
                Ok(())
            })
            .map_err(|e| err(&out_dir, &e))?;
        }
    }
    Ok(reports)
}

/// Where the "Both presets" table goes in the paper's README.
const BOTH_MARK: &str = "<!-- both presets -->\n";
/// What the stabilised README says in its place.
const STAB_NOTE: &str = "Both presets side by side: the table at the top of \
                         [the paper preset's report](../README.md).\n\n";

fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for e in std::fs::read_dir(from)? {
        let e = e?;
        let target = to.join(e.file_name());
        if e.file_type()?.is_dir() {
            copy_dir(&e.path(), &target)?;
        } else {
            std::fs::copy(e.path(), &target)?;
        }
    }
    Ok(())
}

/// The headline measures of both presets side by side.
fn both_table(p: &StressReport, s: &StressReport, quick: bool) -> String {
    let mut md = String::from(
        "## Both presets

",
    );
    let _ = writeln!(
        md,
        "Every case below ran with `numerics.scheme = \"paper\"` (this report) and with \
         `numerics.scheme = \"stabilised\"` ([`stabilised/README.md`](stabilised/README.md), the \
         same sections){}. The headline measures, each defined in its section:\n",
        if quick { " (quick mode)" } else { "" }
    );
    let _ = writeln!(md, "| measure | paper | stabilised |\n|---|---|---|");
    let b = |v: Option<bool>| v.map_or("n/a".to_string(), |x| yes(x).to_string());
    let c = |v: Option<f64>| v.map_or("none".to_string(), |x| x.to_string());
    let mem = |v: Option<f64>| v.map_or("not measured".to_string(), |x| format!("{} MB", f(x, 0)));
    let rows: Vec<(&str, String, String)> = vec![
        (
            "still water: bounded?",
            b(p.side.still_bounded),
            b(s.side.still_bounded),
        ),
        (
            "still water: fastest particle after settling / sqrt(gH)",
            e3(p.side.vmax_settled_over_sqrt_gh),
            e3(s.side.vmax_settled_over_sqrt_gh),
        ),
        (
            "still water: largest RMS speed after settling / sqrt(gH)",
            e3(p.side.vrms_settled_over_sqrt_gh),
            e3(s.side.vrms_settled_over_sqrt_gh),
        ),
        (
            "still water: closest pair / dr at the end",
            f(p.side.closest_pair_end_dr, 3),
            f(s.side.closest_pair_end_dr, 3),
        ),
        (
            "still water: largest single bottom-pressure sample error (%)",
            f(p.side.max_sample_error_pct, 2),
            f(s.side.max_sample_error_pct, 2),
        ),
        (
            "still water: drift of the bottom-pressure error (points)",
            f(p.side.drift_pct, 2),
            f(s.side.drift_pct, 2),
        ),
        (
            "CFL sweep: largest stable CFL",
            c(p.side.largest_stable_cfl),
            c(s.side.largest_stable_cfl),
        ),
        (
            "CFL sweep: smallest stable CFL",
            c(p.side.smallest_stable_cfl),
            c(s.side.smallest_stable_cfl),
        ),
        (
            "long run: close to hydrostatic?",
            b(p.side.long_settled),
            b(s.side.long_settled),
        ),
        (
            "fine column (dr = 0.00075 m): outcome",
            p.side.fine_outcome.replace('|', "/"),
            s.side.fine_outcome.replace('|', "/"),
        ),
        (
            "fine column: wall time (s)",
            f(p.side.fine_wall_s, 1),
            f(s.side.fine_wall_s, 1),
        ),
        (
            "fine column: memory added (peak resident set)",
            mem(p.side.fine_memory_mb),
            mem(s.side.fine_memory_mb),
        ),
    ];
    for (name, a, bb) in rows {
        let _ = writeln!(md, "| {name} | {a} | {bb} |");
    }
    md.push('\n');
    md
}

// ---------------------------------------------------------------------------
// The report.

fn by(done: &[Done], s: Section) -> Vec<&Done> {
    let mut v: Vec<&Done> = done.iter().filter(|d| d.job.section == s).collect();
    v.sort_by(|a, b| {
        let ka = a.job.param.as_ref().map(|p| (p.0.clone(), p.1));
        let kb = b.job.param.as_ref().map(|p| (p.0.clone(), p.1));
        match (ka, kb) {
            (Some(x), Some(y)) => x.0.cmp(&y.0).then(x.1.total_cmp(&y.1)),
            _ => a.job.label.cmp(&b.job.label),
        }
    });
    v
}

pub(crate) fn outcome(d: &Done) -> String {
    match &d.out {
        Err(e) => format!("refused before running: {e}"),
        Ok(o) => match &o.fault {
            Some(fl) => format!("fault: {fl}"),
            None => format!("ran to t = {} s", f(o.summary.t_reached_s, 3)),
        },
    }
}

/// Write one preset's `stress.csv` and figures into `dir`; returns the
/// headline numbers and the README text (with `BOTH_MARK` after its intro).
fn write_report(
    dir: &Path,
    final_dir: &Path,
    done: &[Done],
    plan: &Plan,
    opts: &StressOptions,
    preset: &str,
    total_wall_s: f64,
) -> Result<(StressReport, String), Box<dyn std::error::Error>> {
    let figs = dir.join("figures");
    std::fs::create_dir_all(&figs)?;
    let mut md = String::new();
    let mut csv = Csv::default();
    let quick_note = if opts.quick {
        " (**quick mode**: shortened end times and sweeps; the full report is `reports/stress/`)"
    } else {
        ""
    };
    let _ = writeln!(
        md,
        "# Stress tests: where the numerics hold and fail ({preset} preset)\n"
    );
    let _ = writeln!(
        md,
        "Written by `cargo xtask stress{}` on {}{quick_note}. Every case runs \
         the solver directly (cubic kernel, h = 1.2 dr, the scene's numerics unless \
         stated) with the **{preset}** scheme preset (`numerics.scheme = \"{preset}\"` \
         added to every case); `stress.csv` holds every number below, `figures/` the plots.\n",
        if opts.quick { " --quick" } else { "" },
        utc_now()
    );
    md.push_str(BOTH_MARK);

    // ---------------- still water
    let hydro = by(done, Section::Hydro)[0];
    let (drift, max_err) = section_hydro(&mut md, &mut csv, hydro, plan, &figs)?;

    // ---------------- CFL sweep
    let (largest, smallest) = section_cfl(&mut md, &mut csv, &by(done, Section::Cfl), &figs)?;

    // ---------------- energy budget + long run
    let closed = by(done, Section::Energy)[0];
    let long = by(done, Section::Long)[0];
    let (growth_closed, growth_open) = section_energy(&mut md, &mut csv, closed, long, &figs)?;
    let long_settled = section_long(&mut md, &mut csv, long, &figs)?;

    // ---------------- harder scenes
    let harder = section_harder(&mut md, &mut csv, &by(done, Section::Harder), plan, &figs)?;

    // ---------------- sweeps
    section_sweeps(
        &mut md,
        &mut csv,
        &by(done, Section::Sweep),
        &by(done, Section::HydroSweep),
        plan,
        &figs,
    )?;

    // ---------------- reproducibility
    let mut h = 0xcbf2_9ce4_8422_2325u64;
    for d in done {
        h = isph_harness::hash::fnv1a64_from(&case_hash(&d.job).to_le_bytes(), h);
    }
    let threads: Vec<usize> = done
        .iter()
        .filter_map(|d| d.ok().map(|o| o.summary.threads))
        .collect();
    let _ = writeln!(md, "## Reproducibility\n");
    let _ = writeln!(
        md,
        "- solver: `{}`\n- configuration hash (FNV-1a 64 of every case's scene, spacing, kernel, end time): `{h:016x}`\n\
         - machine: {}\n- rayon threads per run: {}; {} cases, total wall time {} s\n\
         - runs are bit-identical whatever the thread count (solver design, checked by the solver's tests); \
         per-case hashes are in `stress.csv` (`config_hash_lo32`).\n",
        isph_solver::SOLVER_VERSION,
        machine(),
        threads.iter().max().copied().unwrap_or(0),
        done.len(),
        f(total_wall_s, 0),
    );
    for d in done {
        let name = d.job.label.replace(',', ";");
        csv.put(
            "all",
            &name,
            "config_hash_lo32",
            (case_hash(&d.job) & 0xffff_ffff) as f64,
        );
        csv.put("all", &name, "wall_s", d.wall_s);
        if let Some(o) = d.ok() {
            csv.put("all", &name, "steps", o.summary.steps as f64);
            csv.put("all", &name, "t_reached_s", o.summary.t_reached_s);
            csv.put("all", &name, "fault", f64::from(o.fault.is_some() as u8));
        }
    }
    isph_io::write_atomic(&dir.join("stress.csv"), csv.text().as_bytes())?;
    let win = if plan.hydro_end > 5.0 { 1.0 } else { 0.2 };
    let w = still_water(hydro, plan.hydro_settle, win);
    let fine = by(done, Section::Harder)
        .into_iter()
        .find(|d| d.job.label == "fine_column");
    let side = Side {
        still_bounded: w.as_ref().map(|w| w.bounded),
        vmax_settled_over_sqrt_gh: w.as_ref().map_or(f64::NAN, |w| w.vmax_settled / w.sqrt_gh),
        vrms_settled_over_sqrt_gh: w.as_ref().map_or(f64::NAN, |w| w.vrms_settled / w.sqrt_gh),
        closest_pair_end_dr: w.as_ref().map_or(f64::NAN, |w| w.last.nn_min),
        max_sample_error_pct: w.as_ref().map_or(f64::NAN, |w| w.max_err),
        drift_pct: w.as_ref().map_or(f64::NAN, |w| w.drift),
        largest_stable_cfl: largest,
        smallest_stable_cfl: smallest,
        long_settled,
        fine_outcome: fine.map_or("not run".into(), outcome),
        fine_wall_s: fine.map_or(f64::NAN, |d| d.wall_s),
        fine_memory_mb: fine.and_then(|d| d.rss_added_mb),
    };
    let report = StressReport {
        preset: preset.to_string(),
        side,
        out_dir: final_dir.to_path_buf(),
        readme: final_dir.join("README.md"),
        largest_stable_cfl: largest,
        hydrostatic_drift_pct: drift,
        hydrostatic_max_error_pct: max_err,
        energy_max_growth_pct: growth_closed,
        energy_max_growth_open_pct: growth_open,
        harder,
        wall_s: total_wall_s,
    };
    Ok((report, md))
}

/// The still-water measures of a run of the hydrostatic tank (the
/// `bottom_centre` sensor, snapshots with disorder): the definitions of the
/// stress report's section 1, shared with `cargo xtask stabilisation`.
#[derive(Clone, Debug)]
pub(crate) struct StillWater {
    /// rho0 g H (Pa) and sqrt(g H) (m/s), H the water depth.
    pub(crate) p_ref: f64,
    pub(crate) sqrt_gh: f64,
    /// Time reached (s).
    pub(crate) end: f64,
    /// Bottom pressure error over time, % of rho0 g H.
    pub(crate) err: Vec<(f64, f64)>,
    /// Largest |error| of a single sample at t >= settle (%).
    pub(crate) max_err: f64,
    /// Mean error over the first settled window and over the last window (%),
    /// and their difference (percentage points).
    pub(crate) early: f64,
    pub(crate) late: f64,
    pub(crate) drift: f64,
    /// Least-squares slope of the settled error (%/s) and its std (%).
    pub(crate) trend: f64,
    pub(crate) noise: f64,
    /// Mean error of every consecutive window after settling, and the
    /// largest |mean|.
    pub(crate) windows: Vec<f64>,
    pub(crate) worst_window: f64,
    /// Largest speed (m/s) over the whole run and after settling; largest
    /// RMS speed likewise.
    pub(crate) vmax: f64,
    pub(crate) vmax_settled: f64,
    pub(crate) vrms: f64,
    pub(crate) vrms_settled: f64,
    /// The snapshot of the fastest particle after settling, the first and the last.
    pub(crate) worst: SnapStats,
    pub(crate) first: SnapStats,
    pub(crate) last: SnapStats,
    /// No fault, every window within HYDRO_ERR_TOL_PCT, RMS speed within
    /// HYDRO_SPEED_TOL sqrt(gH), disorder within HYDRO_NN_STD_TOL.
    pub(crate) bounded: bool,
}

/// The still-water measures after `settle` s, with windows of `win` s;
/// None if the run was refused.
pub(crate) fn still_water(d: &Done, settle: f64, win: f64) -> Option<StillWater> {
    let o = d.ok()?;
    let s = d.scene();
    let depth = s.column.height_m;
    let rho0 = s.fluid.density_kg_m3;
    let g = s.fluid.gravity_m_s2;
    let p_ref = rho0 * g * depth;
    let end = o.summary.t_reached_s;
    let err: Vec<(f64, f64)> = d
        .series("pressure_bottom_centre_pa")
        .into_iter()
        .map(|(t, p)| (t, 100.0 * (p - p_ref) / p_ref))
        .collect();
    let settled: Vec<(f64, f64)> = err.iter().copied().filter(|p| p.0 >= settle).collect();
    // NaN, not 0, for a run that stopped before any settled sample or window.
    let max_of = |v: &mut dyn Iterator<Item = f64>| v.fold(f64::NAN, f64::max);
    let max_err = max_of(&mut settled.iter().map(|p| p.1.abs()));
    let early = mean_in(&err, settle, settle + win);
    let late = mean_in(&err, end - win, end);
    // The last window must start after the first settled one does.
    let drift = if end - win >= settle {
        late - early
    } else {
        f64::NAN
    };
    let trend = slope(&settled);
    let noise = std_of(&settled.iter().map(|p| p.1).collect::<Vec<_>>());
    let sqrt_gh = (g * depth).sqrt();
    let st = &d.stats;
    let vmax = st.iter().map(|s| s.max_speed).fold(0.0, f64::max);
    let vmax_settled = max_of(&mut st.iter().filter(|s| s.t_s >= settle).map(|s| s.max_speed));
    let vrms = st.iter().map(|s| s.rms_speed).fold(0.0, f64::max);
    let worst = st
        .iter()
        .filter(|s| s.t_s >= settle)
        .max_by(|a, b| a.max_speed.total_cmp(&b.max_speed))
        .cloned()
        .unwrap_or_default();
    let last = st.last().cloned().unwrap_or_default();
    let first = st.first().cloned().unwrap_or_default();
    let mut windows = Vec::new();
    let mut a = settle;
    while a + win <= end + 1e-9 {
        windows.push(mean_in(&err, a, a + win));
        a += win;
    }
    let worst_window = max_of(&mut windows.iter().map(|v| v.abs()));
    let vrms_settled = max_of(&mut st.iter().filter(|s| s.t_s >= settle).map(|s| s.rms_speed));
    let bounded = o.fault.is_none()
        && worst_window <= HYDRO_ERR_TOL_PCT
        && vrms_settled <= HYDRO_SPEED_TOL * sqrt_gh
        && last.nn_std <= HYDRO_NN_STD_TOL;
    Some(StillWater {
        p_ref,
        sqrt_gh,
        end,
        err,
        max_err,
        early,
        late,
        drift,
        trend,
        noise,
        windows,
        worst_window,
        vmax,
        vmax_settled,
        vrms,
        vrms_settled,
        worst,
        first,
        last,
        bounded,
    })
}

fn section_hydro(
    md: &mut String,
    csv: &mut Csv,
    d: &Done,
    plan: &Plan,
    figs: &Path,
) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 1. Still water\n");
    let Some(o) = d.ok() else {
        let _ = writeln!(md, "The still-water case did not run: {}\n", outcome(d));
        return Ok((f64::NAN, f64::NAN));
    };
    let s = d.scene();
    let depth = s.column.height_m;
    let win = if plan.hydro_end > 5.0 { 1.0 } else { 0.2 };
    let settle = plan.hydro_settle;
    let w = still_water(d, settle, win).expect("a run implies measures");
    let StillWater {
        p_ref,
        sqrt_gh,
        end,
        max_err,
        early,
        late,
        drift,
        trend,
        noise,
        worst_window,
        vmax,
        vmax_settled,
        vrms,
        vrms_settled,
        bounded,
        ..
    } = w;
    let (err, windows, worst, first, last) = (w.err, w.windows, w.worst, w.first, w.last);
    let st = &d.stats;
    let pe = d.series("potential_energy_j_per_m");
    let ke = d.series("kinetic_energy_j_per_m");
    let pe0 = pe.first().map_or(f64::NAN, |p| p.1);
    let pe_drift = pe.last().map_or(f64::NAN, |p| (p.1 - pe0) / pe0 * 100.0);
    let ke_max = ke.iter().map(|p| p.1).fold(0.0, f64::max);
    let level = d.series("gauge_x0.100_height_m");
    let level_drift = mean_in(&level, end - win, end) - mean_in(&level, settle, settle + win);
    let _ = writeln!(
        md,
        "`hydrostatic_tank.toml` (water {depth} m deep in a {} x {} m closed tank, \
         `tank.outflow = \"error\"`) at dr = {HYDRO_DR} m ({} fluid particles) for {} s of \
         physical time ({} steps, {} s wall). Bottom pressure: the `bottom_centre` sensor \
         (Shepard average at the bottom face, x = 0.1 m) against rho0 g H = {} Pa. \
         Spurious velocity and particle disorder from snapshots every {} s; disorder is the \
         distance from each fluid particle to its nearest fluid neighbour over dr.\n",
        s.tank.length_m,
        s.tank.height_m,
        o.summary.particles.fluid,
        f(end, 2),
        o.summary.steps,
        f(d.wall_s, 0),
        f(p_ref, 1),
        plan.hydro_snap,
    );
    let _ = writeln!(md, "| measure | value |\n|---|---|");
    let rows: Vec<(&str, String, &str, f64)> = vec![
        ("outcome", outcome(d), "", f64::NAN),
        (
            "bottom pressure error, mean over the first settled window",
            format!("{} % (t = {settle} .. {} s)", f(early, 2), settle + win),
            "hydro_err_early_pct",
            early,
        ),
        (
            "bottom pressure error, mean over the last window",
            format!(
                "{} % (t = {} .. {} s)",
                f(late, 2),
                f(end - win, 1),
                f(end, 1)
            ),
            "hydro_err_late_pct",
            late,
        ),
        (
            "**drift** of the bottom pressure error (last - first window)",
            format!("**{} percentage points** of rho0 g H", f(drift, 2)),
            "hydro_drift_pct",
            drift,
        ),
        (
            "trend (least-squares slope after settling)",
            format!("{} %/s", f(trend, 3)),
            "hydro_trend_pct_per_s",
            trend,
        ),
        (
            "largest |window mean of the error| after settling",
            format!(
                "{} % over {} windows of {win} s (bound: {HYDRO_ERR_TOL_PCT} %)",
                f(worst_window, 2),
                windows.len()
            ),
            "hydro_worst_window_err_pct",
            worst_window,
        ),
        (
            "largest |error| of a single sample after settling",
            format!("{} % (isolated pressure spikes)", f(max_err, 2)),
            "hydro_max_err_pct",
            max_err,
        ),
        (
            "std of the error after settling (pressure noise)",
            format!("{} %", f(noise, 3)),
            "hydro_err_std_pct",
            noise,
        ),
        (
            "largest spurious speed (whole run / after settling)",
            format!(
                "{} / {} m/s = {} sqrt(gH) after settling; \
                 fastest at t = {} s at ({}, {}) m",
                e3(vmax),
                e3(vmax_settled),
                e3(vmax_settled / sqrt_gh),
                f(worst.t_s, 2),
                f(worst.fastest_at.0, 4),
                f(worst.fastest_at.1, 4),
            ),
            "hydro_vmax_settled_m_s",
            vmax_settled,
        ),
        (
            "largest RMS spurious speed (whole run / after settling)",
            format!(
                "{} / {} m/s = {} sqrt(gH) after settling (bound: {HYDRO_SPEED_TOL})",
                e3(vrms),
                e3(vrms_settled),
                e3(vrms_settled / sqrt_gh)
            ),
            "hydro_vrms_settled_m_s",
            vrms_settled,
        ),
        (
            "largest kinetic energy",
            format!("{} J/m ({} of the potential)", e3(ke_max), e3(ke_max / pe0)),
            "hydro_ke_max_j_per_m",
            ke_max,
        ),
        (
            "nearest-neighbour distance / dr, start -> end (mean)",
            format!("{} -> {}", f(first.nn_mean, 3), f(last.nn_mean, 3)),
            "hydro_nn_mean_end",
            last.nn_mean,
        ),
        (
            "nearest-neighbour spread (std / dr), start -> end",
            format!(
                "{} -> {} (bound: {HYDRO_NN_STD_TOL})",
                f(first.nn_std, 3),
                f(last.nn_std, 3)
            ),
            "hydro_nn_std_end",
            last.nn_std,
        ),
        (
            "closest pair / dr at the end",
            f(last.nn_min, 3),
            "hydro_nn_min_end",
            last.nn_min,
        ),
        (
            "potential energy drift over the run",
            format!("{} % (settling of the lattice)", f(pe_drift, 3)),
            "hydro_pe_drift_pct",
            pe_drift,
        ),
        (
            "water level at x = 0.1 m, drift (last - first window)",
            format!(
                "{} m = {} dr",
                e3(level_drift),
                f(level_drift / HYDRO_DR, 2)
            ),
            "hydro_level_drift_m",
            level_drift,
        ),
        (
            "wall reflections / deepest penetration",
            format!(
                "{} / {} m",
                o.summary.wall_reflections,
                e3(o.summary.max_wall_penetration_m)
            ),
            "hydro_wall_reflections",
            o.summary.wall_reflections as f64,
        ),
        (
            "PPE steps unconverged",
            format!("{} of {}", o.summary.ppe_unconverged_steps, o.summary.steps),
            "hydro_ppe_unconverged",
            o.summary.ppe_unconverged_steps as f64,
        ),
        (
            "**bounded** (all bounds above met, no fault)",
            yes(bounded).into(),
            "hydro_bounded",
            f64::from(bounded as u8),
        ),
    ];
    for (name, text, key, v) in rows {
        let _ = writeln!(md, "| {name} | {text} |");
        if !key.is_empty() {
            csv.put("still_water", "hydrostatic_tank", key, v);
        }
    }
    let _ = writeln!(
        md,
        "\nThe error at the start is the SPH pressure of a column whose top particles are \
         free-surface particles (p = 0) half a spacing below the nominal surface, plus the \
         Shepard average at the bottom face; the drift, not the offset, is the stability measure.\n"
    );
    let p1 = Panel {
        title: "bottom pressure error".into(),
        x_desc: "t (s)".into(),
        y_desc: "(p - rho0 g H) / rho0 g H (%)".into(),
        lines: vec![Line::new("bottom_centre", err.clone(), 0)],
        ..Panel::fitted()
    };
    let p2 = Panel {
        title: "spurious velocity".into(),
        x_desc: "t (s)".into(),
        y_desc: "speed (m/s)".into(),
        lines: vec![
            Line::new(
                "max |u|",
                st.iter().map(|s| (s.t_s, s.max_speed)).collect(),
                1,
            ),
            Line::new(
                "RMS |u|",
                st.iter().map(|s| (s.t_s, s.rms_speed)).collect(),
                2,
            ),
        ],
        ..Panel::fitted()
    };
    let p3 = Panel {
        title: "particle disorder".into(),
        x_desc: "t (s)".into(),
        y_desc: "nearest neighbour / dr".into(),
        lines: vec![
            Line::new("mean", st.iter().map(|s| (s.t_s, s.nn_mean)).collect(), 0),
            Line::new("std", st.iter().map(|s| (s.t_s, s.nn_std)).collect(), 3),
            Line::new("min", st.iter().map(|s| (s.t_s, s.nn_min)).collect(), 4),
        ],
        y_range: Some((0.0, 1.3)),
        ..Panel::fitted()
    };
    line_panels(&figs.join("still_water.png"), &[p1, p2, p3], (520, 380))?;
    let _ = writeln!(md, "![still water](figures/still_water.png)\n");
    Ok((drift, max_err))
}

struct CflRow {
    cfl: f64,
    ok: bool,
    finite: bool,
    escape_ok: bool,
    energy_ok: bool,
    front_ok: bool,
    ppe_ok: bool,
    growth: f64,
    front_dev: f64,
    left: usize,
}

fn section_cfl(
    md: &mut String,
    csv: &mut Csv,
    runs: &[&Done],
    figs: &Path,
) -> Result<(Option<f64>, Option<f64>), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 2. Time-step (CFL) sweep\n");
    if runs.is_empty() {
        return Ok((None, None));
    }
    // Criteria that need no reference: finished cleanly, energy, PPE.
    let own = |d: &Done| -> (bool, bool, bool, f64) {
        let (finite, steps, unconv) = match d.ok() {
            Some(o) => (
                o.fault.is_none() && all_finite(o),
                o.summary.steps,
                o.summary.ppe_unconverged_steps,
            ),
            None => (false, 0, 0),
        };
        let growth = max_growth(&energy(d));
        let ppe_ok = steps > 0 && (unconv as f64) <= (1.0 - PPE_CONVERGED_MIN) * steps as f64;
        (finite, growth <= ENERGY_TOL, ppe_ok, growth)
    };
    // The reference: the smallest CFL that passes those on its own.
    let reference = runs
        .iter()
        .find(|d| {
            let (a, b, c, _) = own(d);
            a && b && c
        })
        .copied()
        .unwrap_or(runs[0]);
    let ref_cfl = reference.job.param.as_ref().map_or(f64::NAN, |p| p.1);
    let dr = reference.dr();
    let end = reference.job.settings.end_time_s.unwrap_or(1.0);
    let ref_front = reference.series("front_x_m");
    let ref_left = reference.ok().map_or(0, |o| o.summary.particles_left_tank);
    let length = reference
        .job
        .scene
        .as_ref()
        .map(|s| s.tank.length_m)
        .unwrap_or(0.584);
    let _ = writeln!(
        md,
        "Experiment 1 (`koshizuka_oka_1996.toml`) at dr = {dr} m to t = {end} s, with \
         `numerics.dt_max_s = 0.01` so that the CFL bound dt = CFL h / |u|max is the one that \
         binds once the surge moves (the force bound 0.25 sqrt(h/g) = {} ms binds at the start), \
         and `numerics.dt_min_s = {CFL_DT_FLOOR}` so that a runaway ends as a time-step-collapse \
         fault. CFL numbers swept: {}.\n\n\
         **Stable** means all of:\n\
         1. the run reaches the end time with no fault (no NaN/Inf, no particle through a wall, \
            no time-step collapse) and every probe value finite;\n\
         2. energy bounded: total mechanical energy (kinetic + potential + that of the removed water) \
            never above (1 + {ENERGY_TOL}) times its initial value;\n\
         3. the PPE met its tolerance on at least {} % of the steps;\n\
         4. no escape beyond what is counted: water removed over the 0.3 m walls (counted, \
            `tank.outflow = \"remove\"`) within {} % of the fluid particles of the reference run's count;\n\
         5. front within a band: |front - reference front| <= {FRONT_BAND_DR} dr = {} m at every \
            sample before the reference front reaches the right wall.\n\n\
         The **reference** (the converged result of 4-5) is the smallest CFL of the sweep that meets \
         1-3 on its own: here **CFL {ref_cfl}**{}.\n",
        f(0.25 * (1.2 * dr / 9.81f64).sqrt() * 1e3, 1),
        runs.iter()
            .map(|d| d.job.param.as_ref().map_or("?".into(), |p| p.1.to_string()))
            .collect::<Vec<_>>()
            .join(", "),
        PPE_CONVERGED_MIN * 100.0,
        ESCAPE_TOL * 100.0,
        f(FRONT_BAND_DR * dr, 3),
        if Some(reference.job.label.as_str()) == runs.first().map(|d| d.job.label.as_str()) {
            " (the smallest one)"
        } else {
            "; every smaller CFL fails 1-3 itself (see the table)"
        },
    );
    let _ = writeln!(
        md,
        "| CFL | outcome | steps | mean dt (ms) | wall (s) | removed particles | max energy growth (%) | max front deviation (dr) | PPE unconverged | finite | escape | energy | front | PPE | **stable** |\n\
         |---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut rows = Vec::new();
    for d in runs {
        let cfl = d.job.param.as_ref().map_or(f64::NAN, |p| p.1);
        let fluid = d.ok().map_or(1, |o| o.summary.particles.fluid) as f64;
        let (left, steps, mean_dt, unconv) = match d.ok() {
            Some(o) => (
                o.summary.particles_left_tank,
                o.summary.steps,
                o.summary.dt_s.mean,
                o.summary.ppe_unconverged_steps,
            ),
            None => (0, 0, f64::NAN, 0),
        };
        let (finite, energy_ok, ppe_ok, growth) = own(d);
        let front_dev = front_deviation(&d.series("front_x_m"), &ref_front, length, dr);
        let escape_ok = (left as f64 - ref_left as f64).abs() <= ESCAPE_TOL * fluid;
        let front_ok = front_dev <= FRONT_BAND_DR * dr;
        let ok = finite && escape_ok && energy_ok && front_ok && ppe_ok;
        let _ = writeln!(
            md,
            "| {cfl} | {} | {steps} | {} | {} | {left} | {} | {} | {unconv} | {} | {} | {} | {} | {} | {} |",
            outcome(d).replace('|', "/"),
            f(mean_dt * 1e3, 3),
            f(d.wall_s, 0),
            f(growth * 100.0, 2),
            f(front_dev / dr, 2),
            yes(finite),
            yes(escape_ok),
            yes(energy_ok),
            yes(front_ok),
            yes(ppe_ok),
            if ok { "**yes**" } else { "**no**" },
        );
        let case = format!("cfl_{cfl}");
        csv.put("cfl", &case, "stable", f64::from(ok as u8));
        csv.put("cfl", &case, "steps", steps as f64);
        csv.put("cfl", &case, "mean_dt_s", mean_dt);
        csv.put("cfl", &case, "max_energy_growth_pct", growth * 100.0);
        csv.put("cfl", &case, "max_front_deviation_m", front_dev);
        csv.put("cfl", &case, "particles_left_tank", left as f64);
        csv.put("cfl", &case, "ppe_unconverged_steps", unconv as f64);
        rows.push(CflRow {
            cfl,
            ok,
            finite,
            escape_ok,
            energy_ok,
            front_ok,
            ppe_ok,
            growth,
            front_dev,
            left,
        });
    }
    let mut largest = None;
    for r in rows.iter().filter(|r| r.cfl >= ref_cfl) {
        if r.ok {
            largest = Some(r.cfl);
        } else {
            break;
        }
    }
    let below: Vec<String> = rows
        .iter()
        .filter(|r| r.cfl < ref_cfl)
        .map(|r| r.cfl.to_string())
        .collect();
    let isolated: Vec<String> = rows
        .iter()
        .filter(|r| r.cfl >= ref_cfl)
        .skip_while(|r| r.ok)
        .filter(|r| r.ok)
        .map(|r| r.cfl.to_string())
        .collect();
    let first_bad = rows.iter().filter(|r| r.cfl >= ref_cfl).find(|r| !r.ok);
    let why = first_bad.map(|r| {
        let mut w = Vec::new();
        if !r.finite {
            w.push("it did not finish cleanly".to_string());
        }
        if !r.escape_ok {
            w.push(format!("{} particles removed", r.left));
        }
        if !r.energy_ok {
            w.push(format!("energy grew {} %", f(r.growth * 100.0, 2)));
        }
        if !r.front_ok {
            w.push(format!("front off by {} dr", f(r.front_dev / dr, 2)));
        }
        if !r.ppe_ok {
            w.push("PPE unconverged on more than 1 % of steps".into());
        }
        format!("CFL {} fails: {}", r.cfl, w.join(", "))
    });
    let _ = writeln!(
        md,
        "\n**Largest stable CFL: {}** (it and every CFL of the sweep from the reference {ref_cfl} up to it stable). {}{}{}\n",
        largest.map_or("none".into(), |c| c.to_string()),
        if below.is_empty() {
            String::new()
        } else {
            format!(
                "**Too small a time step is unstable too**: CFL {} fail(s) on their own (the PPE source (rho0 - rho*)/(rho0 dt^2) \
                 grows as dt shrinks, amplifying density errors). ",
                below.join(", ")
            )
        },
        why.map(|w| format!("{w}. ")).unwrap_or_else(|| "Every CFL of the sweep is stable. ".into()),
        if isolated.is_empty() {
            String::new()
        } else {
            format!(
                "Stable again above that: {} (not counted, the stable range must be contiguous).",
                isolated.join(", ")
            )
        }
    );
    csv.put(
        "cfl",
        "sweep",
        "largest_stable_cfl",
        largest.unwrap_or(f64::NAN),
    );
    let mut front_lines = Vec::new();
    let mut energy_lines = Vec::new();
    for (k, d) in runs.iter().enumerate() {
        let cfl = d.job.param.as_ref().map_or(f64::NAN, |p| p.1);
        front_lines.push(Line::new(format!("CFL {cfl}"), d.series("front_x_m"), k));
        let e = energy(d);
        if let Some(first) = e.first() {
            let e0 = first.1 + first.2 + first.3;
            energy_lines.push(Line::new(
                format!("CFL {cfl}"),
                e.iter()
                    .map(|(t, a, b, c)| (*t, (a + b + c) / e0))
                    .collect(),
                k,
            ));
        }
    }
    line_panels(
        &figs.join("cfl_sweep.png"),
        &[
            Panel {
                title: "surge front".into(),
                x_desc: "t (s)".into(),
                y_desc: "front x (m)".into(),
                lines: front_lines,
                ..Panel::fitted()
            },
            Panel {
                title: "total mechanical energy / initial (runaways off the top)".into(),
                x_desc: "t (s)".into(),
                y_desc: "E / E0".into(),
                lines: energy_lines,
                y_range: Some((0.5, 1.1)),
                ..Panel::fitted()
            },
        ],
        (620, 420),
    )?;
    let _ = writeln!(md, "![CFL sweep](figures/cfl_sweep.png)\n");
    let smallest = rows.iter().find(|r| r.ok).map(|r| r.cfl);
    Ok((largest, smallest))
}

fn energy_table(md: &mut String, csv: &mut Csv, case: &str, d: &Done) -> f64 {
    let e = energy(d);
    let growth = max_growth(&e);
    let Some(first) = e.first() else {
        let _ = writeln!(md, "| {case} | {} | | | | | |", outcome(d));
        return f64::NAN;
    };
    let e0 = first.1 + first.2 + first.3;
    let last = e.last().copied().unwrap_or(*first);
    let removed = last.3;
    let final_total = last.1 + last.2 + last.3;
    let o = d.ok().expect("energy implies a run");
    let _ = writeln!(
        md,
        "| {case} | {} | {} | **{}** | {} | {} | {} ({} particles, {} kg/m) |",
        outcome(d),
        f(e0, 2),
        e3(growth * 100.0),
        f(max_rise(&e) * 100.0, 2),
        f((1.0 - final_total / e0) * 100.0, 1),
        f(removed, 3),
        o.summary.particles_left_tank,
        f(o.summary.mass_left_tank_kg_per_m, 3),
    );
    csv.put("energy", case, "initial_energy_j_per_m", e0);
    csv.put("energy", case, "max_growth_pct", growth * 100.0);
    csv.put(
        "energy",
        case,
        "dissipated_at_end_pct",
        (1.0 - final_total / e0) * 100.0,
    );
    csv.put("energy", case, "removed_energy_j_per_m", removed);
    csv.put("energy", case, "max_local_rise_pct", max_rise(&e) * 100.0);
    growth * 100.0
}

fn section_energy(
    md: &mut String,
    csv: &mut Csv,
    closed: &Done,
    open: &Done,
    figs: &Path,
) -> Result<(f64, f64), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 3. Energy budget of the dam break\n");
    let _ = writeln!(
        md,
        "Experiment 1 at dr = {EXP1_DR} m, default numerics (CFL 0.2), with the `energy = true` \
         probes: kinetic energy 1/2 m |u|^2 and potential energy m g y (above the bottom face) of \
         the fluid, per metre of span, every 5 ms. Water that overtops the 0.3 m walls is removed \
         by the solver; its energy is counted from snapshots every 5 ms (each removed particle \
         with its kinetic + potential energy at the last snapshot it was seen in, at most 5 ms \
         before its removal). The closed tank (walls raised to 0.6 m, nothing leaves) needs no \
         such estimate. Physically the total can only fall (viscosity, impacts); **tolerance: \
         the total must never exceed the initial by more than {} %**.\n",
        ENERGY_TOL * 100.0
    );
    let _ = writeln!(
        md,
        "| case | outcome | initial E0 (J/m) | **max growth of E over E0 (%)** | largest local rise of E (% of E0) | dissipated at the end (%) | energy of removed water (J/m) |\n|---|---|---|---|---|---|---|"
    );
    let g_closed = energy_table(md, csv, "closed tank (walls 0.6 m)", closed);
    let g_open = energy_table(md, csv, "paper tank (walls 0.3 m), long run", open);
    let _ = writeln!(
        md,
        "\n**Energy budget: the total mechanical energy grows at most {} % above its initial \
         value in the closed tank ({} % in the paper's tank with removed water counted); \
         tolerance {} %: {}.** A negative number means it never rose above E0 after the start.\n",
        e3(g_closed),
        e3(g_open),
        ENERGY_TOL * 100.0,
        if g_closed <= ENERGY_TOL * 100.0 && g_open <= ENERGY_TOL * 100.0 {
            "met"
        } else {
            "**exceeded**"
        }
    );
    let panel = |d: &Done, title: &str| {
        let e = energy(d);
        let e0 = e.first().map_or(1.0, |p| p.1 + p.2 + p.3);
        Panel {
            title: title.into(),
            x_desc: "t (s)".into(),
            y_desc: "energy / E0".into(),
            lines: vec![
                Line::new("kinetic", e.iter().map(|p| (p.0, p.1 / e0)).collect(), 0),
                Line::new("potential", e.iter().map(|p| (p.0, p.2 / e0)).collect(), 1),
                Line::new(
                    "removed water",
                    e.iter().map(|p| (p.0, p.3 / e0)).collect(),
                    3,
                ),
                Line::new(
                    "total",
                    e.iter().map(|p| (p.0, (p.1 + p.2 + p.3) / e0)).collect(),
                    2,
                ),
            ],
            y_range: Some((0.0, 1.1)),
            ..Panel::fitted()
        }
    };
    line_panels(
        &figs.join("energy_budget.png"),
        &[
            panel(closed, "closed tank (walls 0.6 m)"),
            panel(open, "paper tank (walls 0.3 m)"),
        ],
        (620, 420),
    )?;
    let _ = writeln!(md, "![energy budget](figures/energy_budget.png)\n");
    Ok((g_closed, g_open))
}

fn section_long(
    md: &mut String,
    csv: &mut Csv,
    d: &Done,
    figs: &Path,
) -> Result<Option<bool>, Box<dyn std::error::Error>> {
    let _ = writeln!(
        md,
        "## 4. Long run: experiment 1 until the sloshing settles\n"
    );
    let Some(o) = d.ok() else {
        let _ = writeln!(md, "Did not run: {}\n", outcome(d));
        return Ok(None);
    };
    let s = d.scene();
    let dr = d.dr();
    let end = o.summary.t_reached_s;
    let e = energy(d);
    let e0 = e.first().map_or(f64::NAN, |p| p.1 + p.2 + p.3);
    let ke_end = e.last().map_or(f64::NAN, |p| p.1);
    let ke_late_max = e
        .iter()
        .filter(|p| p.0 >= end - 0.5)
        .map(|p| p.1)
        .fold(0.0, f64::max);
    let tops = d
        .last
        .as_ref()
        .map(|sn| surface_tops(sn, s.tank.length_m, dr))
        .unwrap_or_default();
    let ys: Vec<f64> = tops.iter().map(|p| p.1).collect();
    let top_range = ys.iter().copied().fold(f64::NEG_INFINITY, f64::max)
        - ys.iter().copied().fold(f64::INFINITY, f64::min);
    let top_std = std_of(&ys);
    let top_mean = ys.iter().sum::<f64>() / ys.len().max(1) as f64;
    // Water left in the tank, spread flat: its depth.
    let fluid_left = d.stats.last().map_or(0, |st| st.fluid);
    let depth = fluid_left as f64 * dr * dr / s.tank.length_m;
    let p_bottom = mean_in(&d.series("pressure_bottom_mid_pa"), end - 0.5, end);
    let p_ref = s.fluid.density_kg_m3 * s.fluid.gravity_m_s2 * depth;
    let settled =
        o.fault.is_none() && ke_end / e0 <= SETTLED_KE_TOL && top_range <= SETTLED_FLAT_DR * dr;
    let _ = writeln!(
        md,
        "`koshizuka_oka_1996.toml` at dr = {dr} m to t = {} s ({} steps, {} s wall), a bottom \
         pressure sensor added at mid-tank. **Close to hydrostatic** means: kinetic energy at \
         the end below {} % of the initial energy E0, and the free surface flat to within \
         {SETTLED_FLAT_DR} dr (max - min of the highest fluid particle in 2 dr wide columns, \
         4 dr away from the walls).\n",
        f(end, 2),
        o.summary.steps,
        f(d.wall_s, 0),
        SETTLED_KE_TOL * 100.0
    );
    let _ = writeln!(md, "| measure | value |\n|---|---|");
    let rows: Vec<(&str, String, &str, f64)> = vec![
        ("outcome", outcome(d), "", f64::NAN),
        (
            "kinetic energy at the end / E0",
            format!(
                "{} (largest over the last 0.5 s: {})",
                e3(ke_end / e0),
                e3(ke_late_max / e0)
            ),
            "long_ke_fraction_end",
            ke_end / e0,
        ),
        (
            "free surface: range (max - min) of the top heights",
            format!("{} m = {} dr", e3(top_range), f(top_range / dr, 2)),
            "long_surface_range_m",
            top_range,
        ),
        (
            "free surface: std of the top heights",
            format!("{} m = {} dr", e3(top_std), f(top_std / dr, 2)),
            "long_surface_std_m",
            top_std,
        ),
        (
            "mean top height vs the depth of the water left, spread flat",
            format!("{} m vs {} m", f(top_mean, 4), f(depth, 4)),
            "long_depth_m",
            depth,
        ),
        (
            "bottom pressure at mid-tank (mean over the last 0.5 s) vs rho0 g depth",
            format!(
                "{} Pa vs {} Pa ({} %)",
                f(p_bottom, 1),
                f(p_ref, 1),
                f((p_bottom - p_ref) / p_ref * 100.0, 1)
            ),
            "long_bottom_pressure_error_pct",
            (p_bottom - p_ref) / p_ref * 100.0,
        ),
        (
            "water removed over the walls",
            format!(
                "{} particles ({} kg/m)",
                o.summary.particles_left_tank,
                f(o.summary.mass_left_tank_kg_per_m, 3)
            ),
            "long_particles_left",
            o.summary.particles_left_tank as f64,
        ),
        (
            "wall reflections / deepest penetration",
            format!(
                "{} / {} m",
                o.summary.wall_reflections,
                e3(o.summary.max_wall_penetration_m)
            ),
            "long_wall_reflections",
            o.summary.wall_reflections as f64,
        ),
        (
            "PPE unconverged steps",
            format!("{} of {}", o.summary.ppe_unconverged_steps, o.summary.steps),
            "long_ppe_unconverged",
            o.summary.ppe_unconverged_steps as f64,
        ),
        (
            "**close to hydrostatic**",
            yes(settled).into(),
            "long_settled",
            f64::from(settled as u8),
        ),
    ];
    for (name, text, key, v) in rows {
        let _ = writeln!(md, "| {name} | {text} |");
        if !key.is_empty() {
            csv.put("long_run", "koshizuka_oka_1996", key, v);
        }
    }
    let ke_line = Line::new(
        "kinetic / E0",
        e.iter()
            .map(|p| (p.0, (p.1 / e0).max(1e-6).log10()))
            .collect(),
        0,
    );
    line_panels(
        &figs.join("long_run.png"),
        &[
            Panel {
                title: "kinetic energy (log10 of KE / E0)".into(),
                x_desc: "t (s)".into(),
                y_desc: "log10(KE / E0)".into(),
                lines: vec![ke_line],
                ..Panel::fitted()
            },
            Panel {
                title: format!("free surface at t = {} s", f(end, 2)),
                x_desc: "x (m)".into(),
                y_desc: "top of the water (m)".into(),
                lines: vec![
                    Line::new("highest fluid particle", tops.clone(), 0).dots(),
                    Line::new(
                        "flat level of the water left",
                        vec![(0.0, depth), (s.tank.length_m, depth)],
                        1,
                    ),
                ],
                y_range: Some((0.0, (2.0 * depth).max(0.01))),
                ..Panel::fitted()
            },
        ],
        (620, 420),
    )?;
    let _ = writeln!(md, "\n![long run](figures/long_run.png)\n");
    Ok(Some(settled))
}

fn section_harder(
    md: &mut String,
    csv: &mut Csv,
    runs: &[&Done],
    plan: &Plan,
    figs: &Path,
) -> Result<Vec<(String, String)>, Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 5. Harder scenes\n");
    let _ = writeln!(
        md,
        "Scene files in `studies/scenes/stress/`; each runs with the cubic kernel at the stated \
         spacing. The fine column (dr = {FINE_DR} m, 4x finer than the paper's finest 0.003 m) \
         runs to t = {} s (its scene's end time replaced: issue 10's target is 0.1 s), the other \
         scenes to their scene's end time{}. The fine column runs alone, after the other cases, so that the memory it adds to \
         the process (peak resident set, sampled every step, minus the resident set before \
         it) is its own.\n",
        f(plan.fine_end, 3),
        plan.harder_cap
            .map_or(String::new(), |c| format!(" capped at {c} s (quick mode)")),
    );
    let _ = writeln!(
        md,
        "| scene file | dr (m) | particles (fluid / total) | end time (s) | outcome | steps | wall (s) | ms per step | memory added (MB) | removed | wall reflections | PPE unconverged | max energy growth (%) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|"
    );
    let mut out = Vec::new();
    let mut lines = Vec::new();
    for (k, d) in runs.iter().enumerate() {
        let file = d
            .job
            .file
            .as_ref()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().to_string())
            .unwrap_or_default();
        let end = d.job.settings.end_time_s.unwrap_or(f64::NAN);
        let oc = outcome(d);
        match d.ok() {
            Some(o) => {
                let growth = max_growth(&energy(d));
                let _ = writeln!(
                    md,
                    "| `{file}` | {} | {} / {} | {end} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                    d.dr(),
                    o.summary.particles.fluid,
                    o.summary.particles.total,
                    oc.replace('|', "/"),
                    o.summary.steps,
                    f(d.wall_s, 1),
                    f(d.wall_s / o.summary.steps.max(1) as f64 * 1e3, 1),
                    d.rss_added_mb.map_or("n/a".into(), |m| f(m, 0)),
                    o.summary.particles_left_tank,
                    o.summary.wall_reflections,
                    o.summary.ppe_unconverged_steps,
                    f(growth * 100.0, 2),
                );
                csv.put(
                    "harder",
                    &d.job.label,
                    "fluid_particles",
                    o.summary.particles.fluid as f64,
                );
                csv.put("harder", &d.job.label, "t_reached_s", o.summary.t_reached_s);
                csv.put("harder", &d.job.label, "wall_s", d.wall_s);
                csv.put(
                    "harder",
                    &d.job.label,
                    "memory_added_mb",
                    d.rss_added_mb.unwrap_or(f64::NAN),
                );
                csv.put(
                    "harder",
                    &d.job.label,
                    "fault",
                    f64::from(o.fault.is_some() as u8),
                );
                csv.put(
                    "harder",
                    &d.job.label,
                    "max_energy_growth_pct",
                    growth * 100.0,
                );
                lines.push(Line::new(d.job.label.clone(), d.series("front_x_m"), k));
            }
            None => {
                let _ = writeln!(
                    md,
                    "| `{file}` | {} | | {end} | {} | | | | | | | | |",
                    d.dr(),
                    oc.replace('|', "/")
                );
            }
        }
        out.push((d.job.label.clone(), oc));
    }
    let _ = writeln!(md);
    for (name, oc) in &out {
        let _ = writeln!(md, "- `{name}`: {oc}.");
    }
    line_panels(
        &figs.join("harder_fronts.png"),
        &[Panel {
            title: "surge front, harder scenes".into(),
            x_desc: "t (s)".into(),
            y_desc: "front x (m)".into(),
            lines,
            ..Panel::fitted()
        }],
        (700, 420),
    )?;
    let _ = writeln!(md, "\n![harder scenes](figures/harder_fronts.png)\n");
    Ok(out)
}

fn section_sweeps(
    md: &mut String,
    csv: &mut Csv,
    dam: &[&Done],
    still: &[&Done],
    plan: &Plan,
    figs: &Path,
) -> Result<(), Box<dyn std::error::Error>> {
    let _ = writeln!(md, "## 6. PPE tolerance and free-surface beta\n");
    let is_default = |d: &Done| match &d.job.param {
        Some((k, v)) => k == "numerics.ppe_tolerance" && (*v - 1e-6).abs() < 1e-18,
        None => false,
    };
    let dam_ref = dam.iter().find(|d| is_default(d));
    let still_ref = still.iter().find(|d| is_default(d));
    let _ = writeln!(
        md,
        "One parameter at a time from the defaults (PPE tolerance 1e-6, beta = 0.98; the \
         default run appears in both tables). Dam break: experiment 1 at dr = {EXP1_DR} m to \
         t = {} s; **pressure noise** = RMS of the right-wall sensor (y = 0.01 m) about its \
         centred 45 ms moving average, after the impact (t >= 0.35 s), and the front's largest \
         deviation from the default run before the wall. Still water: the hydrostatic tank at \
         dr = {HYDRO_DR} m to t = {} s; noise = std of the bottom pressure after t = {} s, in % \
         of rho0 g H, and its mean error.\n",
        plan.sweep_end, plan.hydro_sweep_end, plan.hydro_settle
    );
    for (key, title) in [
        ("numerics.ppe_tolerance", "PPE tolerance"),
        ("numerics.free_surface_beta", "free-surface beta"),
    ] {
        let pick = |list: &[&Done]| -> Vec<(f64, usize)> {
            let mut v: Vec<(f64, usize)> = list
                .iter()
                .enumerate()
                .filter_map(|(i, d)| match &d.job.param {
                    Some((k, val)) if k == key => Some((*val, i)),
                    _ if key == "numerics.free_surface_beta" && is_default(d) => Some((0.98, i)),
                    _ => None,
                })
                .collect();
            v.sort_by(|a, b| a.0.total_cmp(&b.0));
            v
        };
        let _ = writeln!(
            md,
            "### {title}\n\n| {title} | dam break: outcome | mean PPE iterations | wall (s) | right-wall pressure noise (Pa) | mean right-wall p after impact (Pa) | max front deviation (dr) | still water: bottom p noise (% of rho0 g H) | mean bottom p error (%) | PPE iterations |\n|---|---|---|---|---|---|---|---|---|---|"
        );
        let mut traces = Vec::new();
        for (n, (val, i)) in pick(dam).into_iter().enumerate() {
            let d = dam[i];
            let p: Vec<(f64, f64)> = d.series("pressure_right_wall_y0.010_pa");
            let after: Vec<f64> = p.iter().filter(|q| q.0 >= 0.35).map(|q| q.1).collect();
            let noise = noise_rms(&after, 4);
            let mean_p = if after.is_empty() {
                f64::NAN
            } else {
                after.iter().sum::<f64>() / after.len() as f64
            };
            let dev = dam_ref.map_or(f64::NAN, |r| {
                front_deviation(
                    &d.series("front_x_m"),
                    &r.series("front_x_m"),
                    0.584,
                    EXP1_DR,
                )
            });
            let (sn, se, sit) = still
                .iter()
                .find(|s| match &s.job.param {
                    Some((k, v)) if k == key => (*v - val).abs() < 1e-15,
                    _ => {
                        key == "numerics.free_surface_beta"
                            && (val - 0.98).abs() < 1e-12
                            && is_default(s)
                    }
                })
                .and_then(|s| {
                    let o = s.ok()?;
                    let sc = s.scene();
                    let pr = sc.fluid.density_kg_m3 * sc.fluid.gravity_m_s2 * sc.column.height_m;
                    let v: Vec<f64> = s
                        .series("pressure_bottom_centre_pa")
                        .iter()
                        .filter(|q| q.0 >= plan.hydro_settle)
                        .map(|q| (q.1 - pr) / pr * 100.0)
                        .collect();
                    let m = if v.is_empty() {
                        f64::NAN
                    } else {
                        v.iter().sum::<f64>() / v.len() as f64
                    };
                    Some((std_of(&v), m, o.summary.ppe_iterations.mean))
                })
                .unwrap_or((f64::NAN, f64::NAN, f64::NAN));
            let it = d.ok().map_or(f64::NAN, |o| o.summary.ppe_iterations.mean);
            let _ = writeln!(
                md,
                "| {val} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
                outcome(d).replace('|', "/"),
                f(it, 1),
                f(d.wall_s, 0),
                f(noise, 1),
                f(mean_p, 1),
                f(dev / EXP1_DR, 2),
                f(sn, 3),
                f(se, 2),
                f(sit, 1),
            );
            let case = format!("{key}={val}");
            csv.put("sweep", &case, "dam_pressure_noise_pa", noise);
            csv.put("sweep", &case, "dam_front_deviation_m", dev);
            csv.put("sweep", &case, "dam_ppe_iterations_mean", it);
            csv.put("sweep", &case, "still_pressure_noise_pct", sn);
            csv.put("sweep", &case, "still_pressure_error_pct", se);
            traces.push(Line::new(format!("{val}"), p, n));
        }
        let _ = writeln!(md);
        let file = format!(
            "sweep_{}.png",
            key.trim_start_matches("numerics.").replace('.', "_")
        );
        line_panels(
            &figs.join(&file),
            &[Panel {
                title: format!("right-wall pressure (y = 0.01 m), {title}"),
                x_desc: "t (s)".into(),
                y_desc: "p (Pa)".into(),
                lines: traces,
                ..Panel::fitted()
            }],
            (900, 420),
        )?;
        let _ = writeln!(md, "![{title}](figures/{file})\n");
    }
    let _ = still_ref;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn noise_of_a_smooth_ramp_is_zero_and_of_alternation_is_its_amplitude() {
        let ramp: Vec<f64> = (0..50).map(|k| 3.0 * k as f64).collect();
        assert!(noise_rms(&ramp, 4) < 1e-9);
        let alt: Vec<f64> = (0..50)
            .map(|k| 100.0 + if k % 2 == 0 { 1.0 } else { -1.0 })
            .collect();
        // About the 9-point average (which is +-1/9), the residual is 8/9.
        let n = noise_rms(&alt, 4);
        assert!((n - 8.0 / 9.0).abs() < 1e-9, "{n}");
    }

    #[test]
    fn local_rise_is_seen_below_the_initial_energy() {
        // Falls from 10 to 8, rises to 9: growth over E0 is -10 %, the rise 10 %.
        let e = vec![
            (0.0, 0.0, 10.0, 0.0),
            (1.0, 0.0, 8.0, 0.0),
            (2.0, 1.0, 8.0, 0.0),
        ];
        assert!((max_growth(&e) + 0.1).abs() < 1e-12);
        assert!((max_rise(&e) - 0.1).abs() < 1e-12);
    }

    #[test]
    fn energy_growth_counts_removed_water() {
        // KE + PE falls by 2, the removed water carries 2: no loss, no growth.
        let e = vec![
            (0.0, 0.0, 10.0, 0.0),
            (1.0, 1.0, 7.0, 2.0),
            (2.0, 0.5, 7.6, 2.0),
        ];
        let g = max_growth(&e);
        assert!((g - 0.01).abs() < 1e-12, "{g}");
    }

    #[test]
    fn front_deviation_ignores_the_wall_and_penalises_early_stops() {
        let r: Vec<(f64, f64)> = (0..10).map(|k| (k as f64, 0.1 * k as f64)).collect();
        let mut a = r.clone();
        a[3].1 += 0.05;
        a[9].1 += 1.0; // the reference is at the wall there: ignored
        assert!((front_deviation(&a, &r, 0.9, 0.01) - 0.05).abs() < 1e-12);
        assert!(front_deviation(&a[..5], &r, 0.9, 0.01).is_infinite());
    }

    #[test]
    fn utc_date_is_formatted() {
        let s = utc_now();
        assert_eq!(s.len(), "2026-01-01 00:00 UTC".len(), "{s}");
        assert!(s.starts_with("20"), "{s}");
    }
}
