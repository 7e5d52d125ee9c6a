//! The stress cases: which scenes, spacings, ends and settings each
//! section runs, for one scheme preset, as `studies/stress.toml` declares
//! them (read with `isph_harness::case_file`, like the bench and study
//! files).

use super::*;
use isph_harness::case_file::{CaseFile, PerPlan};
use isph_harness::error::InputError;
use serde::Deserialize;

/// The stress task's case file, relative to the repository.
pub(crate) const STRESS_FILE: &str = "studies/stress.toml";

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

pub(super) fn case_hash(j: &Job) -> u64 {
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

// ---------------------------------------------------------------------------
// The file as written.

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawPlan {
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    still_water: RawCase,
    long_run: RawCase,
    energy: RawCase,
    cfl: RawCfl,
    sweep: RawSweep,
    harder: RawHarder,
}

/// One section's case: `[still_water]`, `[long_run]`, `[energy]`,
/// `[sweep.dam_break]`, `[sweep.still_water]`.
#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCase {
    label: Option<String>,
    scene: String,
    spacing_m: f64,
    end_time_s: PerPlan<f64>,
    snapshot_interval_s: Option<PerPlan<f64>>,
    /// Still water only: when the settled measures start.
    settle_s: Option<PerPlan<f64>>,
    #[serde(default)]
    overrides: Vec<String>,
    /// Pressure sensors added to the scene's.
    #[serde(default)]
    sensor: Vec<RawSensor>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSensor {
    name: String,
    x_m: f64,
    y_m: f64,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCfl {
    scene: String,
    spacing_m: f64,
    end_time_s: PerPlan<f64>,
    snapshot_interval_s: Option<PerPlan<f64>>,
    #[serde(default)]
    overrides: Vec<String>,
    dt_floor_s: f64,
    values: PerPlan<Vec<f64>>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSweep {
    ppe_tolerances: PerPlan<Vec<f64>>,
    free_surface_betas: PerPlan<Vec<f64>>,
    default_beta: f64,
    dam_break: RawCase,
    still_water: RawCase,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHarder {
    snapshot_interval_s: f64,
    quick_end_cap_s: Option<f64>,
    scene: Vec<RawHarderScene>,
}

#[derive(Deserialize)]
#[serde(deny_unknown_fields)]
struct RawHarderScene {
    file: String,
    spacing_m: f64,
    /// Replaces the scene's end time (never capped).
    end_time_s: Option<PerPlan<f64>>,
}

// ---------------------------------------------------------------------------
// The plan.

/// One checked case of a section: scene (relative to the repository),
/// spacing, end time, snapshot interval, overrides, extra sensors.
#[derive(Clone, Debug, PartialEq)]
pub(super) struct CaseSpec {
    pub(super) label: String,
    pub(super) scene: String,
    pub(super) spacing_m: f64,
    /// None: the scene's end time (a harder scene without its own).
    pub(super) end_s: Option<f64>,
    pub(super) snapshot_interval_s: Option<f64>,
    pub(super) overrides: Vec<String>,
    pub(super) sensors: Vec<PressureSensor>,
}

impl CaseSpec {
    fn end(&self) -> f64 {
        self.end_s.unwrap_or(f64::NAN)
    }
}

/// The stress plan (full or quick) of `studies/stress.toml`.
pub(super) struct Plan {
    pub(super) still: CaseSpec,
    pub(super) hydro_settle: f64,
    pub(super) long: CaseSpec,
    pub(super) energy: CaseSpec,
    pub(super) cfl: CaseSpec,
    pub(super) cfls: Vec<f64>,
    /// `numerics.dt_min_s` of the CFL sweep.
    pub(super) cfl_dt_floor: f64,
    pub(super) sweep_dam: CaseSpec,
    pub(super) sweep_still: CaseSpec,
    pub(super) tols: Vec<f64>,
    pub(super) betas: Vec<f64>,
    /// The default beta: run by the tolerance sweep, skipped by the beta sweep.
    pub(super) default_beta: f64,
    pub(super) harder: Vec<CaseSpec>,
    /// Quick mode: the harder scenes' end time capped here.
    pub(super) harder_cap: Option<f64>,
}

impl Plan {
    /// `studies/stress.toml` of the repository `root`, the quick plan or the full one.
    pub(super) fn load(root: &Path, quick: bool) -> Result<Plan, InputError> {
        let file = CaseFile::new(root, STRESS_FILE);
        let raw: RawPlan = file.read()?;
        Plan::from_raw(&file, &raw, quick)
    }

    #[cfg(test)]
    pub(super) fn parse(root: &Path, text: &str, quick: bool) -> Result<Plan, InputError> {
        let file = CaseFile::new(root, STRESS_FILE);
        let raw: RawPlan = file.parse(text)?;
        Plan::from_raw(&file, &raw, quick)
    }

    fn from_raw(file: &CaseFile, raw: &RawPlan, quick: bool) -> Result<Plan, InputError> {
        let still = case(file, "still_water", &raw.still_water, quick, true)?;
        let hydro_settle = match &raw.still_water.settle_s {
            Some(s) => positive(file, "still_water.settle_s", s, quick)?,
            None => {
                return Err(file.err(
                    "still_water.settle_s",
                    "is missing; allowed: a time in s after which the water counts as settled",
                ))
            }
        };
        let long = case(file, "long_run", &raw.long_run, quick, true)?;
        let energy = case(file, "energy", &raw.energy, quick, true)?;
        let c = &raw.cfl;
        let cfl_raw = RawCase {
            label: None,
            scene: c.scene.clone(),
            spacing_m: c.spacing_m,
            end_time_s: c.end_time_s.clone(),
            snapshot_interval_s: c.snapshot_interval_s.clone(),
            settle_s: None,
            overrides: c.overrides.clone(),
            sensor: Vec::new(),
        };
        let cfl = case(file, "cfl", &cfl_raw, quick, false)?;
        let cfls = fractions(file, "cfl.values", &c.values, quick)?;
        let cfl_dt_floor = file.positive("cfl.dt_floor_s", c.dt_floor_s)?;
        let s = &raw.sweep;
        let sweep_dam = case(file, "sweep.dam_break", &s.dam_break, quick, false)?;
        let sweep_still = case(file, "sweep.still_water", &s.still_water, quick, false)?;
        let tols = fractions(file, "sweep.ppe_tolerances", &s.ppe_tolerances, quick)?;
        let betas = fractions(
            file,
            "sweep.free_surface_betas",
            &s.free_surface_betas,
            quick,
        )?;
        let default_beta = file.in_range("sweep.default_beta", s.default_beta, 0.0, 1.0, false)?;
        let h = &raw.harder;
        let snap = file.positive("harder.snapshot_interval_s", h.snapshot_interval_s)?;
        let harder_cap = match (quick, h.quick_end_cap_s) {
            (true, Some(c)) => Some(file.positive("harder.quick_end_cap_s", c)?),
            _ => None,
        };
        if h.scene.is_empty() {
            return Err(file.err(
                "harder.scene",
                "is empty; allowed: one or more [[harder.scene]]",
            ));
        }
        let mut harder = Vec::new();
        for (k, hs) in h.scene.iter().enumerate() {
            let hf = |x: &str| format!("harder.scene[{k}].{x}");
            let scene = file.scene(&hf("file"), &hs.file)?;
            let label = Path::new(&scene)
                .file_stem()
                .map(|s| s.to_string_lossy().to_string())
                .unwrap_or_default();
            let end_s = match &hs.end_time_s {
                Some(e) => Some(positive(file, &hf("end_time_s"), e, quick)?),
                None => None,
            };
            harder.push(CaseSpec {
                label,
                scene,
                spacing_m: file.spacing(&hf("spacing_m"), hs.spacing_m)?,
                end_s,
                snapshot_interval_s: Some(snap),
                overrides: Vec::new(),
                sensors: Vec::new(),
            });
        }
        Ok(Plan {
            still,
            hydro_settle,
            long,
            energy,
            cfl,
            cfls,
            cfl_dt_floor,
            sweep_dam,
            sweep_still,
            tols,
            betas,
            default_beta,
            harder,
            harder_cap,
        })
    }

    /// The still-water windows (s): 1 s for a run longer than 5 s, else 0.2 s.
    pub(super) fn still_window(&self) -> f64 {
        if self.still.end_s.unwrap_or(0.0) > 5.0 {
            1.0
        } else {
            0.2
        }
    }

    /// The fine column (the harder scene run alone), if the file has it.
    pub(super) fn fine(&self) -> Option<&CaseSpec> {
        self.harder.iter().find(|c| c.label == "fine_column")
    }
}

/// The value of a time of the plan, checked > 0 (`field` with the plan's
/// suffix where the file gives each plan its own).
fn positive(
    file: &CaseFile,
    field: &str,
    v: &PerPlan<f64>,
    quick: bool,
) -> Result<f64, InputError> {
    file.positive(&format!("{field}{}", v.suffix(quick)), *v.get(quick))
}

/// The plan's list of values in (0, 1], each checked.
fn fractions(
    file: &CaseFile,
    field: &str,
    v: &PerPlan<Vec<f64>>,
    quick: bool,
) -> Result<Vec<f64>, InputError> {
    let field = format!("{field}{}", v.suffix(quick));
    file.list(&field, v.get(quick), |k, x| {
        file.in_range(k, x, 0.0, 1.0, false)
    })
}

/// One section's case, checked (field paths start with `section`).
fn case(
    file: &CaseFile,
    section: &str,
    r: &RawCase,
    quick: bool,
    labelled: bool,
) -> Result<CaseSpec, InputError> {
    let f = |x: &str| format!("{section}.{x}");
    let label = match (&r.label, labelled) {
        (Some(l), true) => l.clone(),
        (None, true) => {
            return Err(file.err(
                &f("label"),
                "is missing; allowed: the case's name in the report",
            ))
        }
        (Some(_), false) => {
            return Err(file.err(
                &f("label"),
                "is not allowed here: the label is the swept value",
            ))
        }
        (None, false) => String::new(),
    };
    if r.settle_s.is_some() && section != "still_water" {
        return Err(file.err(&f("settle_s"), "is allowed in [still_water] only"));
    }
    let scene = file.scene(&f("scene"), &r.scene)?;
    let spacing_m = file.spacing(&f("spacing_m"), r.spacing_m)?;
    let end = positive(file, &f("end_time_s"), &r.end_time_s, quick)?;
    let snapshot_interval_s = match &r.snapshot_interval_s {
        Some(s) => Some(positive(file, &f("snapshot_interval_s"), s, quick)?),
        None => None,
    };
    let overrides = file.overrides(&f("overrides"), &r.overrides)?;
    for (k, o) in overrides.iter().enumerate() {
        isph_io::parse_override(o).map_err(|m| file.err(&f(&format!("overrides[{k}]")), m))?;
    }
    let mut sensors = Vec::new();
    for (k, s) in r.sensor.iter().enumerate() {
        let sf = |x: &str| f(&format!("sensor[{k}].{x}"));
        if s.name.trim().is_empty() {
            return Err(file.err(&sf("name"), "is empty; allowed: the probe's name"));
        }
        for (x, v) in [("x_m", s.x_m), ("y_m", s.y_m)] {
            if !v.is_finite() {
                return Err(file.err(&sf(x), format!("must be finite, got {v}")));
            }
        }
        sensors.push(PressureSensor {
            name: s.name.clone(),
            x_m: s.x_m,
            y_m: s.y_m,
        });
    }
    Ok(CaseSpec {
        label,
        scene,
        spacing_m,
        end_s: Some(end),
        snapshot_interval_s,
        overrides,
        sensors,
    })
}

/// Every job of the plan for one scheme preset.
pub(super) fn jobs(root: &Path, p: &Plan, preset: &'static str) -> Vec<Job> {
    // Every scene of this preset's jobs gets `numerics.scheme = preset`,
    // after the case's overrides and `extra`; then the case's extra sensors.
    let load = |c: &CaseSpec, extra: &[String]| {
        let mut sets = c.overrides.clone();
        sets.extend_from_slice(extra);
        sets.push(format!("numerics.scheme=\"{preset}\""));
        load(root, &c.scene, &sets).map(|mut s| {
            s.probes.pressure.extend(c.sensors.iter().cloned());
            s
        })
    };
    let job = |section, c: &CaseSpec, scene, end| Job {
        section,
        label: c.label.clone(),
        param: None,
        scene,
        settings: settings(c.spacing_m, end),
        snapshot_interval: c.snapshot_interval_s,
        disorder: false,
        file: None,
        keep_snapshots: false,
        preset: Some(preset),
    };
    let mut v = Vec::new();
    // Still water, with the particle disorder measured.
    let mut h = job(Section::Hydro, &p.still, load(&p.still, &[]), p.still.end());
    h.disorder = true;
    v.push(h);
    for (sec, c) in [(Section::Long, &p.long), (Section::Energy, &p.energy)] {
        v.push(job(sec, c, load(c, &[]), c.end()));
    }
    for &c in &p.cfls {
        let extra = [
            format!("numerics.cfl={c}"),
            format!("numerics.dt_min_s={}", p.cfl_dt_floor),
        ];
        let mut j = job(Section::Cfl, &p.cfl, load(&p.cfl, &extra), p.cfl.end());
        j.label = format!("cfl {c}");
        j.param = Some(("cfl".into(), c));
        v.push(j);
    }
    for (sec, c) in [
        (Section::Sweep, &p.sweep_dam),
        (Section::HydroSweep, &p.sweep_still),
    ] {
        let mut points: Vec<(String, f64)> = p
            .tols
            .iter()
            .map(|t| ("numerics.ppe_tolerance".to_string(), *t))
            .collect();
        points.extend(
            p.betas
                .iter()
                .filter(|b| (**b - p.default_beta).abs() > 1e-12)
                .map(|b| ("numerics.free_surface_beta".to_string(), *b)),
        );
        for (key, val) in points {
            let mut j = job(sec, c, load(c, &[format!("{key}={val}")]), c.end());
            j.label = format!("{key} = {val}");
            j.param = Some((key, val));
            v.push(j);
        }
    }
    for c in &p.harder {
        let scene = load(c, &[]);
        let end = match c.end_s {
            Some(e) => e,
            None => {
                let end = scene.as_ref().map(|s| s.end_time_s).unwrap_or(1.0);
                p.harder_cap.map_or(end, |cap| cap.min(end))
            }
        };
        let mut j = job(Section::Harder, c, scene, end);
        j.file = Some(root.join(&c.scene));
        v.push(j);
    }
    v
}
