//! Running the stress cases: one solver run per job (fanned out over the
//! cores with `team::fan_out`), and the whole task: plan, run, report, publish.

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

pub(crate) fn run_job(job: Job) -> Done {
    let start = Instant::now();
    let mut done = Done {
        out: Err(String::new()),
        stats: Vec::new(),
        last: None,
        snapshots: Vec::new(),
        wall_s: 0.0,
        rss_added_mb: None,
        job,
    };
    let mut scene = match &done.job.scene {
        Ok(s) => s.clone(),
        Err(e) => {
            done.out = Err(e.clone());
            return done;
        }
    };
    let job = &done.job;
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
    done.stats = std::mem::take(&mut w.stats);
    for s in &mut done.stats {
        s.removed_energy *= mass;
    }
    done.rss_added_mb = w.rss_added_mb();
    done.last = w.last.take();
    done.snapshots = std::mem::take(&mut w.snapshots);
    done.out = out;
    done.wall_s = start.elapsed().as_secs_f64();
    done
}

pub(crate) use isph_harness::machine::logical_cpus as cpus;

/// Run `jobs` over `workers` threads of `threads_each` rayon threads, the
/// costliest first (by `cost`; ties in the jobs' order), each logged by
/// `log` as it ends: (index in `jobs`, result) in the order they were run.
pub(crate) fn fan_out_jobs(
    jobs: &[Job],
    (workers, threads_each): (usize, usize),
    cost: impl Fn(&Job) -> f64,
    log: impl Fn(&Done) + Sync,
) -> Vec<(usize, Done)> {
    let mut order: Vec<usize> = (0..jobs.len()).collect();
    order.sort_by(|a, b| cost(&jobs[*b]).total_cmp(&cost(&jobs[*a])));
    let ordered: Vec<&Job> = order.iter().map(|&i| &jobs[i]).collect();
    let done = isph_solver::team::fan_out(&ordered, workers, threads_each, |j| {
        let d = run_job((*j).clone());
        log(&d);
        d
    });
    order.into_iter().zip(done).collect()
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

/// Run every stress case, for each preset asked, and write the reports:
/// the paper preset's in `reports/stress/` (with the "Both presets" table
/// at its top when both ran), the stabilised one's in its `stabilised/`.
pub fn run_stress(root: &Path, opts: &StressOptions) -> Result<Vec<StressReport>, String> {
    let start = Instant::now();
    let plan = Plan::load(root, opts.quick).map_err(|e| e.to_string())?;
    let presets = opts.scheme.presets();
    let all: Vec<Job> = presets.iter().flat_map(|p| jobs(root, &plan, p)).collect();
    let (fine, rest): (Vec<Job>, Vec<Job>) = all
        .into_iter()
        .partition(|j| j.section == Section::Harder && j.label == "fine_column");
    let cpus = cpus();
    // Longest first, for a better balance.
    let cost = |j: &Job| {
        let end = j.settings.end_time_s.unwrap_or(1.0);
        let cfl = match &j.param {
            Some((k, v)) if k == "cfl" => 0.2 / v,
            _ => 1.0,
        };
        end * cfl / j.settings.spacing_m.powi(2)
    };
    eprintln!(
        "stress: {} cases ({}) on {cpus} threads, then the fine column alone",
        rest.len(),
        presets.join(" and ")
    );
    // One case per CPU, each on one thread (see `fan_out`); then the fine
    // column alone, with every CPU.
    let done: Vec<Done> = fan_out_jobs(&rest, (cpus, 1), cost, log_line)
        .into_iter()
        .chain(fan_out_jobs(&fine, (1, cpus), cost, log_line))
        .map(|(_, d)| d)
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
