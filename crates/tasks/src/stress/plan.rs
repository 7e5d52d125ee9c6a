//! The stress cases: which scenes, spacings, ends and settings each
//! section runs, for one scheme preset.

use super::*;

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
// The plan.

pub(super) struct Plan {
    pub(super) hydro_end: f64,
    pub(super) hydro_snap: f64,
    pub(super) hydro_settle: f64,
    pub(super) hydro_sweep_end: f64,
    pub(super) cfls: Vec<f64>,
    pub(super) cfl_end: f64,
    pub(super) energy_end: f64,
    pub(super) long_end: f64,
    pub(super) harder_cap: Option<f64>,
    /// End time of the fine column (replaces its scene's).
    pub(super) fine_end: f64,
    pub(super) sweep_end: f64,
    pub(super) tols: Vec<f64>,
    pub(super) betas: Vec<f64>,
}

impl Plan {
    pub(super) fn new(quick: bool) -> Plan {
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

pub(super) const HYDRO: &str = "studies/scenes/hydrostatic_tank.toml";
pub(super) const EXP1: &str = "studies/scenes/koshizuka_oka_1996.toml";

pub(super) fn jobs(root: &Path, p: &Plan, preset: &'static str) -> Vec<Job> {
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
