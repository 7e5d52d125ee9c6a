//! Running the stress cases: each job a case of the study pipeline (its
//! case folder in the shared `reports/cases/`, claimed, cached, fanned out
//! by `isph_study::runner`), read back with the snapshot statistics
//! replayed; and the whole task: plan, run, report, publish.

use super::*;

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
    /// The end of a job's log line: why it was refused or how it faulted
    /// (nothing for a clean run).
    pub(crate) fn log_note(&self) -> String {
        match &self.out {
            Err(e) => format!("  refused: {}", e.chars().take(300).collect::<String>()),
            Ok(o) => o
                .fault
                .as_ref()
                .map(|f| format!("  fault: {f}"))
                .unwrap_or_default(),
        }
    }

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

/// The scene a job runs: its end time the scene's (so that snapshot times
/// validate) and its snapshot times every `snapshot_interval`.
pub(super) fn scene_of(job: &Job) -> Result<Scene, String> {
    let mut scene = job.scene.clone()?;
    let end = job.settings.end_time_s.unwrap_or(scene.end_time_s);
    scene.end_time_s = end;
    if let Some(every) = job.snapshot_interval {
        let n = (end / every + 1e-9).floor() as usize;
        // k * every may round a hair past the end time: clamp it there.
        scene.snapshots.times_s = (0..=n).map(|k| (k as f64 * every).min(end)).collect();
    }
    Ok(scene)
}

/// The observer of a job: per-snapshot statistics, specific energies (mass
/// 1, scaled by the particle mass in `finish`).
fn watcher(job: &Job, scene: &Scene) -> Watcher {
    let mut w = Watcher::new(
        job.settings.spacing_m,
        scene.fluid.gravity_m_s2,
        1.0,
        job.disorder,
    );
    w.keep = job.keep_snapshots;
    w
}

/// What the watcher kept, into `done`.
fn finish(done: &mut Done, mut w: Watcher, scene: &Scene) {
    let dr = done.job.settings.spacing_m;
    let h = scene.numerics.h_over_dr * dr;
    let mass = isph_solver::geometry::lattice_mass::<CubicSpline>(scene.fluid.density_kg_m3, dr, h);
    done.stats = std::mem::take(&mut w.stats);
    for s in &mut done.stats {
        s.removed_energy *= mass;
    }
    done.rss_added_mb = w.rss_added_mb();
    done.last = w.last.take();
    done.snapshots = std::mem::take(&mut w.snapshots);
}

fn refused(job: Job, why: String) -> Done {
    Done {
        job,
        out: Err(why),
        stats: Vec::new(),
        last: None,
        snapshots: Vec::new(),
        wall_s: 0.0,
        rss_added_mb: None,
    }
}

/// Run one job here and now, watched live (the resident memory it adds is
/// measured only so; nothing is cached).
pub(crate) fn run_job(job: Job) -> Done {
    let start = Instant::now();
    let scene = match scene_of(&job) {
        Ok(s) => s,
        Err(e) => return refused(job, e),
    };
    let mut w = watcher(&job, &scene);
    let out = isph_solver::run(&scene, &job.settings, &mut w).map_err(|errs| {
        errs.iter()
            .map(|e| e.to_string())
            .collect::<Vec<_>>()
            .join("; ")
    });
    let mut done = refused(job, String::new());
    finish(&mut done, w, &scene);
    done.out = out;
    done.wall_s = start.elapsed().as_secs_f64();
    done
}

/// The study pipeline's case of a job (the same id for the same scene,
/// spacing, kernel, end time and solver source, whichever task plans it).
pub(super) fn case_of(job: &Job, scene: Scene) -> Case {
    let key = match job.preset {
        Some(p) => format!("{p} {}", job.label),
        None => job.label.clone(),
    };
    let end = scene.end_time_s;
    Case::new(
        0,
        &key,
        Vec::new(),
        scene,
        job.settings.spacing_m,
        job.settings.kernel,
        end,
    )
}

/// A finished case folder read back as the job's result: the run output
/// and the snapshots from the folder (bit for bit), the snapshot
/// statistics replayed through the job's watcher.
fn read_done(job: Job, scene: &Scene, dir: &Path) -> Done {
    let read = || -> Result<(RunOutput, Vec<Snapshot>, f64), String> {
        let out = isph_io::read_run_output(dir).map_err(|e| e.to_string())?;
        let snaps = isph_io::read_snapshots(&dir.join("snapshots")).map_err(|e| e.to_string())?;
        let record = isph_study::store::read_record(dir).map_err(|e| e.to_string())?;
        Ok((out, snaps, record.wall_s))
    };
    match read() {
        Err(e) => refused(
            job,
            format!("cannot read the case folder {}: {e}", dir.display()),
        ),
        Ok((out, snaps, wall_s)) => {
            let mut w = watcher(&job, scene);
            for s in &snaps {
                w.on_snapshot(s);
            }
            let mut done = refused(job, String::new());
            finish(&mut done, w, scene);
            // Measured only while a run is watched live (`run_job`).
            done.rss_added_mb = None;
            done.out = Ok(out);
            done.wall_s = wall_s;
            done
        }
    }
}

/// How a task runs its cases: `force` computes them again, `shard` (K, N)
/// only every N-th from the K-th (as `cargo xtask study --shard`).
#[derive(Clone, Copy, Debug, Default)]
pub struct CaseRun {
    pub force: bool,
    pub shard: Option<(usize, usize)>,
}

/// Each job's scene and case, or why its scene was refused.
fn plan_cases(jobs: &[Job]) -> Vec<Result<(Scene, Case), String>> {
    jobs.iter()
        .map(|j| scene_of(j).map(|s| (s.clone(), case_of(j, s))))
        .collect()
}

/// The cases `run_cached` would run for `jobs`, in its order (the order
/// its shards split); the jobs whose scene is refused have none.
pub(crate) fn cases_of(jobs: &[Job]) -> Vec<Case> {
    plan_cases(jobs)
        .into_iter()
        .flatten()
        .map(|(_, c)| c)
        .collect()
}

/// Run `jobs` through the study pipeline: each a case folder of the shared
/// `reports/cases/` (computed once, claimed while it runs, reused by the
/// next run at the same solver source), `workers` cases at a time with
/// `threads_each` solver threads. The results in the jobs' order; a job of
/// another shard is not run (`Done::out` says so).
pub(crate) fn run_cached(
    root: &Path,
    jobs: Vec<Job>,
    (workers, threads_each): (usize, usize),
    how: CaseRun,
) -> Vec<Done> {
    let planned = plan_cases(&jobs);
    let mut todo: Vec<Case> = planned.iter().flatten().map(|(_, c)| c.clone()).collect();
    if let Some((k, n)) = how.shard {
        todo = isph_study::case::shard(&todo, k, n);
    }
    let cases_root = isph_study::cases_root(root);
    let run = |cases: &[Case], force: bool| {
        isph_study::runner::run_cases(
            cases,
            &cases_root,
            force,
            workers,
            Some(threads_each),
            &isph_solver::run,
            true,
        )
    };
    let mut results = run(&todo, how.force);
    // A case another live run has claimed (the other task, a study) is
    // waited for: read once that run has written it, or computed here once
    // its claim is stale (that run ended without it).
    loop {
        let busy: Vec<Case> = todo
            .iter()
            .filter(|c| {
                results
                    .iter()
                    .any(|r| r.id == c.id && matches!(r.outcome, Outcome::Busy(_)))
            })
            .cloned()
            .collect();
        if busy.is_empty() {
            break;
        }
        eprintln!(
            "{} case(s) claimed by another run: waiting for them",
            busy.len()
        );
        std::thread::sleep(std::time::Duration::from_secs(2));
        let again = run(&busy, false);
        results.retain(|r| !busy.iter().any(|c| c.id == r.id));
        results.extend(again);
    }
    jobs.into_iter()
        .zip(planned)
        .map(|(job, planned)| {
            let (scene, case) = match planned {
                Ok(p) => p,
                Err(why) => return refused(job, why),
            };
            match results.iter().find(|r| r.id == case.id).map(|r| &r.outcome) {
                Some(Outcome::Failed(m) | Outcome::Environment(m) | Outcome::Busy(m)) => {
                    refused(job, m.clone())
                }
                Some(Outcome::NotStarted) => refused(job, "not started".into()),
                None => refused(job, "in another shard".into()),
                Some(Outcome::Cached | Outcome::Ran { .. }) => read_done(
                    job,
                    &scene,
                    &isph_study::store::case_dir(&cases_root, &case.id),
                ),
            }
        })
        .collect()
}

/// The CPUs a task's cases share: a Slurm job's allocation
/// (`SLURM_CPUS_PER_TASK`, which a cluster without CPU binding does not
/// enforce), else the machine's.
pub(crate) fn cpus() -> usize {
    std::env::var("SLURM_CPUS_PER_TASK")
        .ok()
        .filter(|_| std::env::var_os("SLURM_JOB_ID").is_some())
        .and_then(|v| v.trim().parse::<usize>().ok())
        .filter(|&n| n > 0)
        .unwrap_or_else(isph_harness::machine::logical_cpus)
}

/// A stress job's log line.
fn log_line(d: &Done) {
    eprintln!(
        "  {:<11} {:<40} {:>7.1} s{}",
        d.job.preset.unwrap_or(""),
        d.job.label,
        d.wall_s,
        d.log_note()
    );
}

/// The study, the cached jobs (longest first: their order in the report
/// and the order shards split) and the fine column (run live, alone).
fn plan_jobs(root: &Path, opts: &StressOptions) -> Result<(Plan, Vec<Job>, Vec<Job>), String> {
    let plan = Plan::load(root, opts.quick).map_err(|e| e.to_string())?;
    let all: Vec<Job> = opts
        .scheme
        .presets()
        .iter()
        .flat_map(|p| jobs(root, &plan, p))
        .collect();
    let (fine, mut rest): (Vec<Job>, Vec<Job>) = all
        .into_iter()
        .partition(|j| j.section == Section::Harder && j.label == "fine_column");
    let cost = |j: &Job| {
        let end = j.settings.end_time_s.unwrap_or(1.0);
        let cfl = match &j.param {
            Some((k, v)) if k == "cfl" => 0.2 / v,
            _ => 1.0,
        };
        end * cfl / j.settings.spacing_m.powi(2)
    };
    rest.sort_by(|a, b| cost(b).total_cmp(&cost(a)));
    Ok((plan, rest, fine))
}

/// The cases a `--shard` run of the task splits (every cached job's: the
/// fine column runs live in the run that writes the report), for
/// `cargo xtask stress --slurm`.
pub fn planned_cases(root: &Path, opts: &StressOptions) -> Result<Vec<Case>, String> {
    Ok(cases_of(&plan_jobs(root, opts)?.1))
}

/// Run every stress case, for each preset asked, and write the reports:
/// the paper preset's in `reports/stress/` (with the "Both presets" table
/// at its top when both ran), the stabilised one's in its `stabilised/`.
pub fn run_stress(root: &Path, opts: &StressOptions) -> Result<Vec<StressReport>, String> {
    let start = Instant::now();
    let (plan, rest, fine) = plan_jobs(root, opts)?;
    let cpus = cpus();
    eprintln!(
        "stress: {} cases ({}) on {cpus} threads, then the fine column alone",
        rest.len(),
        opts.scheme.presets().join(" and ")
    );
    // One case per CPU, each on one thread (see `fan_out`), through the
    // case cache; longest first (their order in the report too). Then the
    // fine column alone, with every CPU, watched live for the memory it adds.
    let fine: Vec<&Job> = fine.iter().collect();
    let live = |j: &&Job| {
        let d = run_job((*j).clone());
        log_line(&d);
        d
    };
    if let Some((k, n)) = opts.run.shard {
        let done = run_cached(root, rest, (cpus, 1), opts.run);
        let ran = done.iter().filter(|d| d.ok().is_some()).count();
        eprintln!(
            "stress: shard {k}/{n}: {ran} cases in reports/cases/; no report written (without \
             --shard, `cargo xtask stress` reads every case and writes it, with the fine column)"
        );
        return Ok(Vec::new());
    }
    let done: Vec<Done> = run_cached(root, rest, (cpus, 1), opts.run)
        .into_iter()
        .chain(isph_solver::team::fan_out(&fine, 1, cpus, live))
        .collect();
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
    // The stabilised preset's report, README and all, into `dir`.
    let write_stab = |dir: &Path| -> Result<StressReport, Box<dyn std::error::Error>> {
        let (r, md) = write_report(dir, &stab_dir, &stab, &plan, opts, "stabilised", total)?;
        let md = md.replacen(BOTH_MARK, STAB_NOTE, 1);
        isph_io::write_atomic(&dir.join("README.md"), md.as_bytes())?;
        Ok(r)
    };
    let mut reports = Vec::new();
    match opts.scheme {
        SchemeChoice::Stabilised => {
            // Only the subfolder is replaced; the paper's report stays.
            std::fs::create_dir_all(&out_dir).map_err(|e| err(&out_dir, &e))?;
            isph_io::publish_dir(&stab_dir, |tmp| -> Result<(), Box<dyn std::error::Error>> {
                reports.push(write_stab(tmp)?);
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
                    let s = write_stab(&sub)?;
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
