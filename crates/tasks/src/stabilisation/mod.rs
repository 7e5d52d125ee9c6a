//! `cargo xtask stabilisation`: the paper scheme, the paper preset with one
//! stabilising option at a time, and the stabilised preset, run side by side
//! on the cases of `studies/stabilisation.toml` (still water, experiment 1),
//! measured, compared with the paper row and with the targets of issue 10.
//! Writes `reports/stabilisation/` (`README.md`, `stabilisation.csv`,
//! `figures/`) as one folder that appears complete or not at all.
//!
//! The cases run through the study pipeline (the stress task's
//! `run_cached`: case folders in the shared `reports/cases/`, cached and
//! claimed, one thread each); the still-water measures are the stress
//! report's.

mod measures;
mod report;
mod spec;
mod tables;

pub use measures::*;
use report::*;
pub use spec::*;
use tables::*;

use crate::stress::{self, load, settings, Done, Job, Section};
use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// The task's study file, relative to the repository.
pub const STUDY_FILE: &str = "studies/stabilisation.toml";

/// What `cargo xtask stabilisation` was asked.
#[derive(Clone, Debug, Default)]
pub struct StabilisationOptions {
    /// The quick spacings and end times, into `reports/stabilisation-quick/`.
    pub quick: bool,
    /// `--force`, `--shard K/N` (a shard writes no report).
    pub run: stress::CaseRun,
}

/// What the task wrote.
#[derive(Clone, Debug)]
pub struct StabilisationReport {
    /// None: a shard's run, which writes no report.
    pub readme: Option<PathBuf>,
    /// One line per target of issue 10 measured here.
    pub targets: Vec<String>,
    pub wall_s: f64,
}

impl StabilisationReport {
    /// The closing lines the task prints.
    pub fn headline(&self) -> String {
        let mut s = match &self.readme {
            Some(r) => format!("report: {}\n", r.display()),
            None => "no report (a shard's run)\n".to_string(),
        };
        for t in &self.targets {
            let _ = writeln!(s, "  {t}");
        }
        let _ = write!(s, "{:.0} s", self.wall_s);
        s
    }
}

// ---------------------------------------------------------------------------
// Targets of issue 10 measured here.

#[derive(Clone, Copy)]
enum Bound {
    AtMost(f64),
    AtLeast(f64),
}

pub use isph_harness::format::sig3 as g3;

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

/// The study file's cases, planned: every case x spacing x variant as a
/// job, with its (case, spacing, variant) key.
struct Planned {
    spec: StudySpec,
    here: std::path::PathBuf,
    jobs: Vec<Job>,
    keys: Vec<(usize, f64, usize)>,
}

/// Every scene with every variant's overrides, checked before any run.
fn plan_jobs(root: &Path, quick: bool) -> Result<Planned, String> {
    let file = root.join(STUDY_FILE);
    let spec = load_spec(root, STUDY_FILE)?;
    let here = file.parent().unwrap_or(root).to_path_buf();
    let mut jobs = Vec::new();
    let mut keys = Vec::new();
    let mut errs = Vec::new();
    for (ci, c) in spec.cases.iter().enumerate() {
        let end = c.end(quick);
        for dr in c.spacings(quick) {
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
    Ok(Planned {
        spec,
        here,
        jobs,
        keys,
    })
}

/// The cases the task's shards split, for `cargo xtask stabilisation --slurm`.
pub fn planned_cases(root: &Path, quick: bool) -> Result<Vec<isph_study::case::Case>, String> {
    Ok(stress::cases_of(&plan_jobs(root, quick)?.jobs))
}

/// Run every case of `studies/stabilisation.toml` and write the report.
pub fn run_stabilisation(
    root: &Path,
    opts: &StabilisationOptions,
) -> Result<StabilisationReport, String> {
    let start = Instant::now();
    let Planned {
        spec,
        here,
        jobs,
        keys,
    } = plan_jobs(root, opts.quick)?;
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
    let cpus = stress::cpus();
    eprintln!(
        "stabilisation: {} runs ({} variants) on {cpus} threads, one thread each",
        jobs.len(),
        spec.variants.len()
    );
    // Through the case cache, one thread each.
    let done = stress::run_cached(root, jobs, (cpus, 1), opts.run);
    if let Some((k, n)) = opts.run.shard {
        let ran = done.iter().filter(|d| d.ok().is_some()).count();
        return Ok(StabilisationReport {
            readme: None,
            targets: vec![format!(
                "shard {k}/{n}: {ran} cases in reports/cases/; without --shard the task reads \
                 every case and writes the report"
            )],
            wall_s: start.elapsed().as_secs_f64(),
        });
    }
    let ran: Vec<Ran> = done
        .into_iter()
        .zip(&keys)
        .map(|(d, k)| Ran {
            case: k.0,
            dr: k.1,
            variant: k.2,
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
        readme: Some(out_dir.join("README.md")),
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

#[cfg(test)]
mod tests {
    use super::*;
    use isph_solver::{ParticleKind, Snapshot};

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
        assert_eq!(g3(f64::NAN), "–");
    }

    #[test]
    fn the_shipped_study_file_is_valid() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let spec = load_spec(&root, STUDY_FILE).unwrap();
        assert_eq!(spec.variants[0].name, "paper");
        assert!(spec.variants[0].overrides.is_empty());
        assert_eq!(spec.variants.last().unwrap().name, "stabilised");
        assert_eq!(spec.variants.len(), 18);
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
        std::fs::write(
            dir.join("s.toml"),
            "name = \"s\"\ndescription = \"d\"\n\
             [[variant]]\nname = \"a\"\noverrides = [\"nokey\"]\n\
             [[variant]]\nname = \"a\"\n\
             [[case]]\nkey = \"w\"\nkind = \"still_water\"\ntitle = \"t\"\nscene = \"x.toml\"\n\
             spacings_m = { full = [0.004], quick = [0.0] }\nend_time_s = -1.0\n",
        )
        .unwrap();
        let e = load_spec(&dir, "s.toml").unwrap_err();
        let lines: Vec<&str> = e.lines().collect();
        // end_time_s, a value of both plans, is named once.
        assert_eq!(lines.len(), 6, "{e}");
        assert!(
            lines.iter().all(|l| l.starts_with("s.toml: field `")),
            "{e}"
        );
        for part in [
            "field `variant[0].overrides[0]`: is \"nokey\"; allowed: a dotted key=value",
            "field `variant[1].name`: `a` is listed twice",
            "field `case[0].scene`: no scene file 'x.toml'",
            "field `case[0].spacings_m.quick[0]`: is 0; allowed: a spacing in m",
            "field `case[0].snapshot_interval_s`: is missing",
            "field `case[0].end_time_s`: must be > 0, got -1",
        ] {
            assert!(e.contains(part), "{part} not in:\n{e}");
        }
        // A TOML or type error names its line and key.
        std::fs::write(dir.join("t.toml"), "name = \"s\"\ndescription = 3\n").unwrap();
        let e = load_spec(&dir, "t.toml").unwrap_err();
        assert!(e.starts_with("t.toml:2: field `description`"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
