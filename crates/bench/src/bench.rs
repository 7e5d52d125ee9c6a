//! The fixed bench: every case run one at a time in its own child process,
//! `repetitions` times; medians; the front error beside the time; a
//! comparison with the figures of the previous run kept in the repository.

use crate::child::{run_child, CaseSpec, ChildResult};
use crate::profile::{self, Profile};
use crate::stats::{self, Comparison, THRESHOLDS};
use isph_harness::case_file::{CaseFile, RawReference};
use isph_harness::csv::parse_table;
use isph_harness::error::InputError;
use isph_harness::format::fixed as fmt;
use isph_harness::reference::RefTable;
use isph_solver::KernelKind;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Runs of every case; the median is reported (default 3).
    pub repetitions: usize,
    /// One repetition of the coarse (dr = 0.008) cases into reports/bench-quick/.
    pub quick: bool,
    /// Profile a short case with callgrind when valgrind is installed.
    pub profile: bool,
    /// One line per run on stderr.
    pub progress: bool,
    /// An older bench binary whose runs of every case are timed beside this
    /// one's, repetition by repetition (`--before PATH`).
    pub before: Option<PathBuf>,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions {
            repetitions: 3,
            quick: false,
            profile: true,
            progress: true,
            before: None,
        }
    }
}

/// How a reference series maps onto the model's SI front position (file
/// relative to the repository; the window: a surge front short of the right
/// wall): the reference section of a case file.
pub type FrontReference = isph_harness::case_file::ReferenceMeta;

/// One case of the fixed set.
#[derive(Clone, Debug, PartialEq)]
pub struct BenchCase {
    pub key: String,
    pub experiment: String,
    /// Relative to the repository.
    pub scene: String,
    pub spacing_m: f64,
    pub kernel: KernelKind,
    /// None: the scene's end time.
    pub end_time_s: Option<f64>,
    pub reference: FrontReference,
    /// Scene overrides (`numerics.scheme="stabilised"` for the stabilised
    /// preset's cases).
    pub overrides: Vec<String>,
}

/// `studies/bench.toml`: the fixed cases as data.
#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BenchFile {
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    presets: Vec<String>,
    #[serde(rename = "experiment")]
    experiments: Vec<BenchExperiment>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
struct BenchExperiment {
    key: String,
    scene: String,
    kernel: String,
    spacings_m: Vec<f64>,
    quick_spacings_m: Vec<f64>,
    reference: RawReference,
}

/// The bench file of the repository.
pub const BENCH_FILE: &str = "studies/bench.toml";

/// The fixed set of `studies/bench.toml` (experiments x spacings, or the
/// quick spacings), all of them for each preset in turn: the paper preset
/// as the scenes say, any other with `numerics.scheme` set (keys ending in
/// `-<preset>`).
pub fn fixed_cases(root: &Path, quick: bool) -> Result<Vec<BenchCase>, String> {
    let file = CaseFile::new(root, BENCH_FILE);
    let text = std::fs::read_to_string(root.join(BENCH_FILE))
        .map_err(|e| format!("{BENCH_FILE}: cannot read: {e}"))?;
    parse_cases(&file, &text, quick).map_err(|e| e.to_string())
}

fn parse_cases(cf: &CaseFile, text: &str, quick: bool) -> Result<Vec<BenchCase>, InputError> {
    let file: BenchFile = cf.parse(text)?;
    let mut paper = Vec::new();
    for (k, e) in file.experiments.iter().enumerate() {
        let f = |x: &str| format!("experiment[{k}].{x}");
        let kernel: KernelKind = e
            .kernel
            .parse()
            .map_err(|m: String| cf.err(&f("kernel"), m))?;
        let reference = cf.reference(&f("reference"), &e.reference)?;
        let scene = cf.scene(&f("scene"), &e.scene)?;
        let (field, spacings) = if quick {
            ("quick_spacings_m", &e.quick_spacings_m)
        } else {
            ("spacings_m", &e.spacings_m)
        };
        let spacings = cf.list(&f(field), spacings, |k, v| cf.spacing(k, v))?;
        for dr in spacings {
            paper.push(BenchCase {
                key: format!("{}-{}-{dr}", e.key, kernel.name()),
                experiment: e.key.clone(),
                scene: scene.clone(),
                spacing_m: dr,
                kernel,
                end_time_s: None,
                reference: reference.clone(),
                overrides: Vec::new(),
            });
        }
    }
    let mut v = Vec::new();
    for preset in &file.presets {
        v.extend(paper.iter().map(|c| match preset.as_str() {
            "paper" => c.clone(),
            other => BenchCase {
                key: format!("{}-{other}", c.key),
                overrides: vec![format!("numerics.scheme=\"{other}\"")],
                ..c.clone()
            },
        }));
    }
    Ok(v)
}

/// The figures of one case (a row of bench.csv).
#[derive(Clone, Debug, PartialEq)]
pub struct CaseRow {
    pub case: String,
    pub experiment: String,
    pub kernel: String,
    pub spacing_m: f64,
    pub end_time_s: f64,
    pub t_reached_s: f64,
    pub repetitions: usize,
    pub particles: usize,
    pub fluid_particles: usize,
    pub steps: usize,
    pub wall_median_s: f64,
    pub wall_min_s: f64,
    pub wall_max_s: f64,
    pub process_median_s: f64,
    pub us_per_particle_step: f64,
    pub ppe_iters_per_step: f64,
    pub ppe_unconverged_steps: usize,
    pub share_neighbours: f64,
    pub share_density: f64,
    pub share_assembly: f64,
    pub share_solve: f64,
    pub share_rest: f64,
    pub peak_rss_mb: f64,
    pub mre_pct: f64,
    pub mre_points: usize,
    pub threads: usize,
    /// Every repetition gave the same front series, bit for bit.
    pub reproducible: bool,
    /// "complete" or the fault.
    pub status: String,
    /// The CPU model the case ran on: wall times are compared only
    /// between rows of the same one.
    pub cpu: String,
}

pub const CSV_HEADER: &str = "case,experiment,kernel,spacing_m,end_time_s,t_reached_s,repetitions,particles,fluid_particles,steps,wall_median_s,wall_min_s,wall_max_s,process_median_s,us_per_particle_step,ppe_iters_per_step,ppe_unconverged_steps,share_neighbours,share_density,share_assembly,share_solve,share_rest,peak_rss_mb,front_mre_pct,front_mre_points,threads,reproducible,status,cpu";

fn csv_quote(s: &str) -> String {
    if s.contains([',', '"', '\n']) {
        format!("\"{}\"", s.replace('"', "\"\"").replace('\n', " "))
    } else {
        s.to_string()
    }
}

impl CaseRow {
    pub fn csv_line(&self) -> String {
        let f = |x: f64| {
            if x.is_finite() {
                format!("{x}")
            } else {
                String::new()
            }
        };
        [
            csv_quote(&self.case),
            csv_quote(&self.experiment),
            csv_quote(&self.kernel),
            f(self.spacing_m),
            f(self.end_time_s),
            f(self.t_reached_s),
            self.repetitions.to_string(),
            self.particles.to_string(),
            self.fluid_particles.to_string(),
            self.steps.to_string(),
            f(self.wall_median_s),
            f(self.wall_min_s),
            f(self.wall_max_s),
            f(self.process_median_s),
            f(self.us_per_particle_step),
            f(self.ppe_iters_per_step),
            self.ppe_unconverged_steps.to_string(),
            f(self.share_neighbours),
            f(self.share_density),
            f(self.share_assembly),
            f(self.share_solve),
            f(self.share_rest),
            f(self.peak_rss_mb),
            f(self.mre_pct),
            self.mre_points.to_string(),
            self.threads.to_string(),
            self.reproducible.to_string(),
            csv_quote(&self.status),
            csv_quote(&self.cpu),
        ]
        .join(",")
    }
}

pub fn rows_csv(rows: &[CaseRow]) -> String {
    let mut s = String::from(CSV_HEADER);
    s.push('\n');
    for r in rows {
        s.push_str(&r.csv_line());
        s.push('\n');
    }
    s
}

/// Read bench.csv / baseline.csv back (by column name, so a baseline written
/// by an older version with fewer columns still reads).
pub fn parse_rows(text: &str) -> Result<Vec<CaseRow>, String> {
    let (header, rows) = parse_table(text)?;
    let col = |name: &str| header.iter().position(|h| h == name);
    let need = |name: &str| col(name).ok_or(format!("no column {name}"));
    let (ic, iw, im) = (
        need("case")?,
        need("wall_median_s")?,
        need("front_mre_pct")?,
    );
    let num = |r: &[String], name: &str| -> f64 {
        col(name)
            .and_then(|i| r[i].parse::<f64>().ok())
            .unwrap_or(f64::NAN)
    };
    let int = |r: &[String], name: &str| -> usize {
        col(name)
            .and_then(|i| r[i].parse::<usize>().ok())
            .unwrap_or(0)
    };
    let text_of = |r: &[String], name: &str| col(name).map(|i| r[i].clone()).unwrap_or_default();
    Ok(rows
        .iter()
        .map(|r| CaseRow {
            case: r[ic].clone(),
            experiment: text_of(r, "experiment"),
            kernel: text_of(r, "kernel"),
            spacing_m: num(r, "spacing_m"),
            end_time_s: num(r, "end_time_s"),
            t_reached_s: num(r, "t_reached_s"),
            repetitions: int(r, "repetitions"),
            particles: int(r, "particles"),
            fluid_particles: int(r, "fluid_particles"),
            steps: int(r, "steps"),
            wall_median_s: r[iw].parse().unwrap_or(f64::NAN),
            wall_min_s: num(r, "wall_min_s"),
            wall_max_s: num(r, "wall_max_s"),
            process_median_s: num(r, "process_median_s"),
            us_per_particle_step: num(r, "us_per_particle_step"),
            ppe_iters_per_step: num(r, "ppe_iters_per_step"),
            ppe_unconverged_steps: int(r, "ppe_unconverged_steps"),
            share_neighbours: num(r, "share_neighbours"),
            share_density: num(r, "share_density"),
            share_assembly: num(r, "share_assembly"),
            share_solve: num(r, "share_solve"),
            share_rest: num(r, "share_rest"),
            peak_rss_mb: num(r, "peak_rss_mb"),
            mre_pct: r[im].parse().unwrap_or(f64::NAN),
            mre_points: int(r, "front_mre_points"),
            threads: int(r, "threads"),
            reproducible: text_of(r, "reproducible") == "true",
            status: text_of(r, "status"),
            cpu: text_of(r, "cpu"),
        })
        .collect())
}

/// The reference front inside its valid window (before the front reaches
/// the right wall), less the points fixed by the initial condition (the
/// studies' rule), in its own units, with the factors that take the
/// model's seconds and metres to them.
struct WindowedReference {
    /// Reference time = t_s * time_factor.
    time_factor: f64,
    /// Reference value = x_m * value_factor.
    value_factor: f64,
    t: Vec<f64>,
    v: Vec<f64>,
}

/// The (time, value) columns of a reference CSV.
fn read_reference(root: &Path, refr: &FrontReference) -> Result<(Vec<f64>, Vec<f64>), String> {
    RefTable::load(&root.join(&refr.file))
        .and_then(|t| t.series(&refr.time_column, &refr.value_column))
        .map_err(|e| e.to_string())
}

fn windowed_reference(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
) -> Result<WindowedReference, String> {
    let refr = &case.reference;
    let (rt, rv) = read_reference(root, refr)?;
    let time_factor = refr.time_unit.factor(scene);
    let value_factor = refr.value_unit.factor(scene);
    let (t, v) = rt
        .iter()
        .zip(&rv)
        .filter(|(t, v)| {
            refr.window
                .scores(**t, **v, refr.time_unit, refr.value_unit, scene)
        })
        .map(|(t, v)| (*t, *v))
        .unzip();
    Ok(WindowedReference {
        time_factor,
        value_factor,
        t,
        v,
    })
}

/// The front error (docs/method.md eq. 20) of one run against a case's
/// reference, inside the reference's valid window.
pub fn front_mre(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
    r: &ChildResult,
) -> Result<(f64, usize), String> {
    let w = windowed_reference(root, case, scene)?;
    Ok(score_front(&w, &r.t_s, &r.front_x_m))
}

/// The MRE % of a model front (s, m) against a windowed reference, and the
/// number of reference points it was scored over.
fn score_front(w: &WindowedReference, t_s: &[f64], front_x_m: &[f64]) -> (f64, usize) {
    let (mt, mv): (Vec<f64>, Vec<f64>) = t_s
        .iter()
        .zip(front_x_m)
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .map(|(t, v)| (t * w.time_factor, v * w.value_factor))
        .unzip();
    stats::mre_pct(&mt, &mv, &w.t, &w.v)
}

/// The end of the last reference window, as `end_time_s = "auto"` of a
/// study resolves it: the last reference point short of the right wall, in
/// simulated seconds, plus one probe sample interval.
pub fn auto_end_time_s(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
) -> Result<f64, String> {
    let w = windowed_reference(root, case, scene)?;
    let last =
        w.t.iter()
            .map(|t| t / w.time_factor)
            .fold(f64::NAN, f64::max);
    if !last.is_finite() {
        return Err(format!(
            "{}: no reference point short of the right wall",
            case.reference.file
        ));
    }
    Ok((last - scene.numerics.time_shift_s + scene.probes.sample_interval_s).min(scene.end_time_s))
}

/// A skip measured: the same case stopped at the end of the last reference
/// window (`end_time_s = "auto"`) against the full run.
#[derive(Clone, Debug, PartialEq)]
pub struct SkipRow {
    pub case: String,
    pub full_end_s: f64,
    pub auto_end_s: f64,
    pub full_wall_s: f64,
    pub auto_wall_s: f64,
    pub full_mre_pct: f64,
    pub auto_mre_pct: f64,
    /// Every sample of the short run equals the full run's at the same time.
    pub samples_identical: bool,
}

/// A skip measured: a case whose gate plate was removed once clear, against
/// the same case keeping it (`numerics.drop_clear_gate = false`).
#[derive(Clone, Debug, PartialEq)]
pub struct GateSkipRow {
    pub case: String,
    pub dropped_at_s: f64,
    pub drop_wall_s: f64,
    pub keep_wall_s: f64,
    pub drop_mre_pct: f64,
    pub keep_mre_pct: f64,
    /// Largest front difference between the two runs over common samples.
    pub max_front_diff_m: f64,
    /// Both runs have the same sample times and fronts, bit for bit.
    pub samples_identical: bool,
}

/// What one bench run produced.
#[derive(Clone, Debug)]
pub struct BenchReport {
    pub rows: Vec<CaseRow>,
    pub comparisons: Vec<(String, Option<Comparison>)>,
    /// A baseline was written by this run (none existed).
    pub wrote_baseline: bool,
    pub out_dir: PathBuf,
    pub loadavg_start: String,
    pub loadavg_end: String,
    pub profile: Option<Result<Profile, String>>,
    pub skips: Vec<SkipRow>,
    pub gate_skips: Vec<GateSkipRow>,
    /// Against the previous run (bench.csv as it was before this run).
    pub previous_comparisons: Vec<(String, Option<Comparison>)>,
    pub wall_s: f64,
    /// Each case's steps by the bound that set dt, per phase (first run).
    pub step_sources: Vec<(String, Vec<crate::child::StepPhase>)>,
    /// With `--before`: each case's row from the older binary and this one.
    pub before_after: Vec<(CaseRow, CaseRow)>,
}

impl BenchReport {
    /// Any case flagged slower or less accurate than the baseline or the
    /// previous run.
    pub fn regressions(&self) -> Vec<String> {
        let mut v = flagged(&self.comparisons);
        for k in flagged(&self.previous_comparisons) {
            if !v.contains(&k) {
                v.push(k);
            }
        }
        v
    }
}

/// What `cargo xtask bench` prints and exits with: 0 if nothing is flagged,
/// 1 if a case is flagged against the baseline or the previous run, 2 if
/// the bench could not run.
pub fn bench_exit_code(result: Result<BenchReport, String>) -> std::process::ExitCode {
    use std::process::ExitCode;
    match result {
        Ok(r) => {
            println!("report: {}", r.out_dir.join("README.md").display());
            let flagged = r.regressions();
            if flagged.is_empty() {
                ExitCode::SUCCESS
            } else {
                println!(
                    "flagged against the baseline or the previous run: {}",
                    flagged.join(", ")
                );
                ExitCode::from(1)
            }
        }
        Err(e) => {
            eprintln!("{e}");
            ExitCode::from(2)
        }
    }
}

fn flagged(comparisons: &[(String, Option<Comparison>)]) -> Vec<String> {
    comparisons
        .iter()
        .filter_map(|(k, c)| {
            let c = c.as_ref()?;
            (c.slower || c.less_accurate).then(|| k.clone())
        })
        .collect()
}

/// Each row against the same case in `reference`.
fn compare_rows(
    rows: &[CaseRow],
    reference: Option<&[CaseRow]>,
) -> Vec<(String, Option<Comparison>)> {
    rows.iter()
        .map(|r| {
            let c = reference.and_then(|b| {
                b.iter().find(|x| x.case == r.case).map(|x| {
                    let mut c = stats::compare(
                        (r.wall_median_s, r.mre_pct),
                        (x.wall_median_s, x.mre_pct),
                        THRESHOLDS,
                    );
                    // Wall times of two CPUs say nothing of the code.
                    if x.cpu != r.cpu {
                        c.slower = false;
                        c.other_cpu = Some(if x.cpu.is_empty() {
                            "not recorded".into()
                        } else {
                            x.cpu.clone()
                        });
                    }
                    // MREs over different reference points are different
                    // measures (the initial-condition rule, studies/README.md).
                    if x.mre_points != r.mre_points {
                        c.less_accurate = false;
                        c.other_points = Some((r.mre_points, x.mre_points));
                    }
                    c
                })
            });
            (r.case.clone(), c)
        })
        .collect()
}

pub(crate) fn loadavg() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.trim().to_string())
        .unwrap_or_else(|_| "unavailable".into())
}

fn load1(s: &str) -> f64 {
    s.split_whitespace()
        .next()
        .and_then(|x| x.parse().ok())
        .unwrap_or(f64::NAN)
}

use isph_harness::date::utc_now;
use isph_harness::machine::logical_cpus as cpus;

fn cpu_model() -> String {
    isph_harness::machine::cpu_model().unwrap_or_else(|| "unknown CPU".into())
}

/// Which solver the figures belong to: the source hash the binary was
/// built from, whether that is the source on disk, and the git state.
pub(crate) fn solver_provenance(root: &Path) -> String {
    let run = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let head = run(&["rev-parse", "--short", "HEAD"]).unwrap_or_else(|| "unknown".into());
    let last = run(&["log", "-1", "--format=%h %s", "--", "crates/solver"])
        .unwrap_or_else(|| "unknown".into());
    let dirty = run(&["status", "--porcelain", "--", "crates/solver"])
        .map(|s| !s.is_empty())
        .unwrap_or(false);
    let on_disk = format!(
        "{:016x}",
        crate::source_hash_on_disk(&root.join("crates/solver"))
    );
    let built = crate::built_solver_hash();
    format!(
        "solver source hash `{built}`{}; git HEAD `{head}`, last solver commit `{last}`{}",
        if on_disk == built {
            " (the source on disk)".to_string()
        } else {
            format!(" (**the source on disk is now `{on_disk}`: the binary is stale**)")
        },
        if dirty {
            ", with uncommitted changes in crates/solver"
        } else {
            ""
        }
    )
}

/// Figures of one case from its repetitions.
pub fn case_row(case: &BenchCase, runs: &[ChildResult], mre: (f64, usize)) -> CaseRow {
    let s0 = &runs[0].summary;
    let walls: Vec<f64> = runs.iter().map(|r| r.summary.wall_time.total_s).collect();
    let share = |f: &dyn Fn(&isph_solver::PhaseTimes) -> f64| {
        stats::median(
            &runs
                .iter()
                .map(|r| f(&r.summary.wall_time) / r.summary.wall_time.total_s)
                .collect::<Vec<_>>(),
        )
    };
    let (wmin, wmax) = stats::min_max(&walls);
    let wall_median_s = stats::median(&walls);
    let reproducible = runs
        .iter()
        .all(|r| r.front_x_m == runs[0].front_x_m && r.summary.steps == s0.steps);
    let status = runs
        .iter()
        .find_map(|r| r.fault.clone())
        .map(|f| format!("fault: {f}"))
        .unwrap_or_else(|| "complete".into());
    CaseRow {
        case: case.key.clone(),
        experiment: case.experiment.clone(),
        kernel: case.kernel.name().into(),
        spacing_m: case.spacing_m,
        end_time_s: s0.end_time_s,
        t_reached_s: s0.t_reached_s,
        repetitions: runs.len(),
        particles: s0.particles.total,
        fluid_particles: s0.particles.fluid,
        steps: s0.steps,
        wall_median_s,
        wall_min_s: wmin,
        wall_max_s: wmax,
        process_median_s: stats::median(&runs.iter().map(|r| r.process_s).collect::<Vec<_>>()),
        us_per_particle_step: stats::us_per_particle_step(
            wall_median_s,
            s0.particles.total,
            s0.steps,
        ),
        ppe_iters_per_step: s0.ppe_iterations.mean,
        ppe_unconverged_steps: s0.ppe_unconverged_steps,
        share_neighbours: share(&|p| p.neighbours_s),
        share_density: share(&|p| p.density_s),
        share_assembly: share(&|p| p.assembly_s),
        share_solve: share(&|p| p.solve_s),
        share_rest: share(&|p| p.rest_s),
        peak_rss_mb: runs
            .iter()
            .filter_map(|r| r.vm_hwm_kb)
            .max()
            .map(|kb| kb as f64 / 1024.0)
            .unwrap_or(f64::NAN),
        mre_pct: mre.0,
        mre_points: mre.1,
        threads: s0.threads,
        reproducible,
        status,
        cpu: cpu_model(),
    }
}

/// Run the fixed set, write `reports/bench/` (or `reports/bench-quick/`):
/// README.md, bench.csv and, if absent, baseline.csv.
pub fn run_bench(root: &Path, opts: &BenchOptions) -> Result<BenchReport, String> {
    let started = std::time::Instant::now();
    let out_dir = root.join(if opts.quick {
        "reports/bench-quick"
    } else {
        "reports/bench"
    });
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let reps = if opts.quick {
        1
    } else {
        opts.repetitions.max(1)
    };
    let work = std::env::temp_dir().join(format!("isph-bench-{}", std::process::id()));
    let loadavg_start = loadavg();
    if opts.progress {
        eprintln!("bench: load average at start {loadavg_start}");
    }
    let cases = fixed_cases(root, opts.quick)?;
    // every scene and reference is read before any case runs
    let mut scenes = Vec::new();
    for c in &cases {
        let scene = isph_io::load_scene(&root.join(&c.scene)).map_err(|e| e.to_string())?;
        scene
            .validate_spacing(c.spacing_m)
            .map_err(|e| format!("{}: {}", c.key, e.message))?;
        read_reference(root, &c.reference)?;
        scenes.push(scene);
    }
    let mut rows = Vec::new();
    let mut skips = Vec::new();
    let mut gate_skips = Vec::new();
    let mut step_sources = Vec::new();
    let mut before_after = Vec::new();
    let this_binary = std::env::current_exe().map_err(|e| format!("current executable: {e}"))?;
    for (case, scene) in cases.iter().zip(&scenes) {
        let spec = CaseSpec {
            scene: root.join(&case.scene),
            spacing_m: case.spacing_m,
            kernel: case.kernel,
            end_time_s: case.end_time_s,
            overrides: case.overrides.clone(),
        };
        // `reps` runs of the case by one binary; `which` names them ("" for
        // this binary, "-before" for `--before`).
        let repeat = |exe: &Path, which: &str| -> Result<Vec<ChildResult>, String> {
            let mut runs = Vec::new();
            for rep in 0..reps {
                let tag = format!("{}{which}-{rep}", case.key);
                let r = crate::child::run_child_of(exe, &spec, &work, &tag, &[], &[])?;
                if opts.progress {
                    eprintln!(
                        "bench: {}{which} run {}/{}: {:.2} s, {} particles, {} steps, load {}",
                        case.key,
                        rep + 1,
                        reps,
                        r.summary.wall_time.total_s,
                        r.summary.particles.total,
                        r.summary.steps,
                        loadavg()
                    );
                }
                runs.push(r);
            }
            Ok(runs)
        };
        let runs = repeat(&this_binary, "")?;
        let mre = front_mre(root, case, scene, &runs[0])?;
        rows.push(case_row(case, &runs, mre));
        if let Some(exe) = &opts.before {
            let before = repeat(exe, "-before")?;
            let before_mre = front_mre(root, case, scene, &before[0])?;
            before_after.push((
                case_row(case, &before, before_mre),
                rows.last().unwrap().clone(),
            ));
        }
        step_sources.push((case.key.clone(), runs[0].step_phases.clone()));
        // The same case to the end of its reference window, once.
        let auto_end = auto_end_time_s(root, case, scene)?;
        let short = run_child(
            &CaseSpec {
                end_time_s: Some(auto_end),
                ..spec.clone()
            },
            &work,
            &format!("{}-auto", case.key),
            &[],
            &[],
        )?;
        let short_mre = front_mre(root, case, scene, &short)?;
        let full = &runs[0];
        // The short run's last step is cut to land on its end time, so its
        // last sample may fall between the full run's: compare the others.
        let before_end = short.t_s.len().saturating_sub(1);
        let samples_identical = before_end > 0
            && short.t_s[..before_end]
                .iter()
                .zip(&short.front_x_m)
                .all(|(t, x)| {
                    full.t_s
                        .iter()
                        .position(|ft| ft.to_bits() == t.to_bits())
                        .is_some_and(|k| full.front_x_m[k].to_bits() == x.to_bits())
                });
        if opts.progress {
            eprintln!(
                "bench: {} to the reference window's end ({auto_end:.3} s): {:.2} s",
                case.key, short.summary.wall_time.total_s
            );
        }
        skips.push(SkipRow {
            case: case.key.clone(),
            full_end_s: full.summary.t_reached_s,
            auto_end_s: auto_end,
            full_wall_s: rows.last().map_or(f64::NAN, |r: &CaseRow| r.wall_median_s),
            auto_wall_s: short.summary.wall_time.total_s,
            full_mre_pct: mre.0,
            auto_mre_pct: short_mre.0,
            samples_identical,
        });
        // A case whose gate was dropped once clear, once more keeping it.
        if let Some(dropped_at_s) = full.summary.gate_dropped_at_s {
            let kept = run_child(
                &CaseSpec {
                    overrides: [
                        spec.overrides.clone(),
                        vec!["numerics.drop_clear_gate=false".into()],
                    ]
                    .concat(),
                    ..spec.clone()
                },
                &work,
                &format!("{}-gate", case.key),
                &[],
                &[],
            )?;
            let kept_mre = front_mre(root, case, scene, &kept)?;
            let samples_identical = full.t_s.len() == kept.t_s.len()
                && full
                    .t_s
                    .iter()
                    .zip(&kept.t_s)
                    .all(|(a, b)| a.to_bits() == b.to_bits())
                && full
                    .front_x_m
                    .iter()
                    .zip(&kept.front_x_m)
                    .all(|(a, b)| a.to_bits() == b.to_bits());
            let max_front_diff_m = full
                .t_s
                .iter()
                .zip(&full.front_x_m)
                .filter_map(|(t, x)| {
                    let k = kept.t_s.iter().position(|kt| kt.to_bits() == t.to_bits())?;
                    Some((x - kept.front_x_m[k]).abs())
                })
                .fold(0.0, f64::max);
            if opts.progress {
                eprintln!(
                    "bench: {} keeping the gate: {:.2} s",
                    case.key, kept.summary.wall_time.total_s
                );
            }
            gate_skips.push(GateSkipRow {
                case: case.key.clone(),
                dropped_at_s,
                drop_wall_s: rows.last().map_or(f64::NAN, |r: &CaseRow| r.wall_median_s),
                keep_wall_s: kept.summary.wall_time.total_s,
                drop_mre_pct: mre.0,
                keep_mre_pct: kept_mre.0,
                max_front_diff_m,
                samples_identical,
            });
        }
    }
    let prof = if opts.profile {
        if opts.progress {
            eprintln!("bench: profiling a short case (callgrind, 1 thread) ...");
        }
        Some(profile::profile_short_case(root, &work, opts.quick))
    } else {
        None
    };
    let loadavg_end = loadavg();
    let _ = std::fs::remove_dir_all(&work);

    let baseline_path = out_dir.join("baseline.csv");
    let baseline = match std::fs::read_to_string(&baseline_path) {
        Ok(t) => Some(parse_rows(&t).map_err(|e| format!("{}: {e}", baseline_path.display()))?),
        Err(_) => None,
    };
    let previous_path = out_dir.join("bench.csv");
    let previous = match std::fs::read_to_string(&previous_path) {
        Ok(t) => Some(parse_rows(&t).map_err(|e| format!("{}: {e}", previous_path.display()))?),
        Err(_) => None,
    };
    let comparisons = compare_rows(&rows, baseline.as_deref());
    let previous_comparisons = compare_rows(&rows, previous.as_deref());
    let csv = rows_csv(&rows);
    let wrote_baseline = baseline.is_none();
    let report = BenchReport {
        rows,
        comparisons,
        wrote_baseline,
        out_dir: out_dir.clone(),
        loadavg_start,
        loadavg_end,
        profile: prof,
        skips,
        gate_skips,
        previous_comparisons,
        wall_s: started.elapsed().as_secs_f64(),
        step_sources,
        before_after,
    };
    let readme = readme(
        root,
        opts,
        reps,
        &report,
        baseline.as_deref(),
        previous.as_deref(),
    );
    let w = |p: &Path, b: &[u8]| isph_io::write_atomic(p, b).map_err(|e| e.to_string());
    w(&out_dir.join("bench.csv"), csv.as_bytes())?;
    if wrote_baseline {
        w(&baseline_path, csv.as_bytes())?;
    }
    w(&out_dir.join("README.md"), readme.as_bytes())?;
    if opts.progress {
        eprintln!("bench: load average at end {}", report.loadavg_end);
    }
    Ok(report)
}

fn pct(x: f64) -> String {
    fmt(100.0 * x, 1)
}

fn readme(
    root: &Path,
    opts: &BenchOptions,
    reps: usize,
    rep: &BenchReport,
    baseline: Option<&[CaseRow]>,
    previous: Option<&[CaseRow]>,
) -> String {
    let mut s = String::new();
    let n = cpus();
    let (l0, l1) = (load1(&rep.loadavg_start), load1(&rep.loadavg_end));
    let _ = writeln!(
        s,
        "# Bench{}\n\nGenerated by `cargo xtask bench{}` on {}; {}. \
         {} CPUs ({}); whole bench {:.0} s.\n",
        if opts.quick { " (quick)" } else { "" },
        if opts.quick { " --quick" } else { "" },
        utc_now(),
        solver_provenance(root),
        n,
        cpu_model(),
        rep.wall_s
    );
    let _ = writeln!(
        s,
        "Load average (/proc/loadavg) at start `{}`, at end `{}`.",
        rep.loadavg_start, rep.loadavg_end
    );
    if l0 > 0.5 || l1 > n as f64 + 0.5 {
        let _ = writeln!(
            s,
            "\n> **NOISY MACHINE**: the 1-minute load was {l0:.2} before the bench started \
             ({n} CPUs): other work shared the cores, so the wall times below are upper bounds \
             and the min-max spread shows the noise. Compare ratios of runs made on a quiet machine.\n"
        );
    } else {
        s.push_str("\nNo other load detected at the start.\n\n");
    }
    s.push_str(
        "Fixed set: cubic spline, each scene to its end time (1.0 s). Every run is a child \
         process started one at a time (never two at once). Wall time is the solver's own \
         step-loop total (`summary.wall_time.total_s`); the figures are medians of the \
         repetitions. µs/particle-step = median wall / (particles x steps), particles = all \
         kinds (fluid + wall + dummy + gate at the start). PPE iterations/step: the mean of the \
         run. Peak memory: VmHWM of the child's /proc/self/status read after its run (its own \
         resident high-water mark, the max over repetitions; it includes the resident pages of the \
         host binary, so compare it between runs of the same command). Front MRE: docs/method.md eq. 20, the \
         model front interpolated onto the reference times while the reference front is short \
         of the right wall, less the points fixed by the initial condition (at the model's t = 0, \
         matched by construction: the studies' rule, studies/README.md).\n\n",
    );
    if let Some(exe) = &opts.before {
        before_after_section(&mut s, exe, &rep.before_after);
    }
    let _ = writeln!(
        s,
        "## Cases ({reps} repetition{})\n",
        if reps == 1 { "" } else { "s" }
    );
    s.push_str(
        "| case | particles (fluid) | steps | wall median s | min - max s | µs/particle-step | \
         PPE iters/step | peak MB | front MRE % (points) | threads | status |\n\
         |---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    for r in &rep.rows {
        let _ = writeln!(
            s,
            "| {} | {} ({}) | {} | {} | {} - {} | {} | {} | {} | {} ({}) | {} | {}{} |",
            r.case,
            r.particles,
            r.fluid_particles,
            r.steps,
            fmt(r.wall_median_s, 2),
            fmt(r.wall_min_s, 2),
            fmt(r.wall_max_s, 2),
            fmt(r.us_per_particle_step, 3),
            fmt(r.ppe_iters_per_step, 1),
            fmt(r.peak_rss_mb, 1),
            fmt(r.mre_pct, 2),
            r.mre_points,
            r.threads,
            r.status,
            if r.reproducible {
                ""
            } else {
                " (repetitions differ!)"
            }
        );
    }
    s.push_str(
        "\n### Share of the wall time per phase (median over repetitions)\n\n\
         Neighbours: cell sort, permutation of the arrays, candidate search. Density: pair \
         kernels (grad W, F_ij) with the summation density, at r^n and at r*, and the \
         free-surface marks. Assembly: PPE matrix and source. Solve: the PPE solve with its \
         preconditioner's set-up. Rest: predictor, corrector, pressure scatter, checks, gate. \
         *Without the solve*: the median wall time times (1 - the solve's share), what the \
         case would take at the same steps were the PPE solve free: a floor that no \
         faster solver can go below.\n\n\
         | case | neighbours % | density % | assembly % | solve % | rest % | without the solve s |\n\
         |---|---|---|---|---|---|---|\n",
    );
    for r in &rep.rows {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {:.2} |",
            r.case,
            pct(r.share_neighbours),
            pct(r.share_density),
            pct(r.share_assembly),
            pct(r.share_solve),
            pct(r.share_rest),
            r.wall_median_s * (1.0 - r.share_solve)
        );
    }
    if let [a, b, ..] = &rep.rows[..] {
        if a.experiment == b.experiment && a.wall_median_s > 0.0 {
            let _ = writeln!(
                s,
                "\nRatios within this run: {} / {}: wall x{:.2}, particles x{:.2}, steps x{:.2}, \
                 µs/particle-step x{:.2}.",
                b.case,
                a.case,
                b.wall_median_s / a.wall_median_s,
                b.particles as f64 / a.particles as f64,
                b.steps as f64 / a.steps as f64,
                b.us_per_particle_step / a.us_per_particle_step
            );
        }
    }
    step_sources_section(&mut s, &rep.step_sources);
    s.push_str(
        "\n## Skips\n\nBy construction, with no other path to compare: dummy particles are \
         no PPE unknowns and get no neighbour lists or density sums of their own (each copies \
         its wall particle's pressure and density); probes are evaluated at the sample times \
         only; snapshots are made only at the times a scene or study asks for. Measured below: \
         stopping at the end of the reference window, and removing a clear gate.\n",
    );
    s.push_str("\n## Skips: stopping at the end of the reference window\n\n");
    s.push_str(
        "A study that only scores the front against a reference may stop where the reference \
         ends (`end_time_s = \"auto\"` in a study file: the last reference point short of the \
         right wall plus one sample interval). Each case once more, to that time: the front MRE \
         and every sample before the last must be the full run's, bit for bit (the step \
         sequence does not depend on the end time; only the last step is cut to land on it). Wall times: the full run's median above, the short \
         run's single run.\n\n| case | end s (full) | end s (auto) | wall s (full) | wall s (auto) | wall ratio | front MRE % (full) | front MRE % (auto) | samples identical |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for k in &rep.skips {
        let _ = writeln!(
            s,
            "| {} | {:.3} | {:.3} | {:.2} | {:.2} | {:.3} | {} | {} | {} |",
            k.case,
            k.full_end_s,
            k.auto_end_s,
            k.full_wall_s,
            k.auto_wall_s,
            k.auto_wall_s / k.full_wall_s,
            fmt(k.full_mre_pct, 2),
            fmt(k.auto_mre_pct, 2),
            if k.samples_identical && k.full_mre_pct.to_bits() == k.auto_mre_pct.to_bits() {
                "yes"
            } else {
                "**no**"
            }
        );
    }
    if !rep.gate_skips.is_empty() {
        s.push_str("\n## Skips: removing the gate once it is clear\n\n");
        s.push_str(
            "A lifted gate's plate (and its dummies) is removed once no fluid particle is within \
             the kernel support of it (`numerics.drop_clear_gate`, on by default). No fluid \
             particle then has the plate in its support, and a plate particle, with no fluid in \
             its own, has rho* below beta rho0: a free-surface particle (p = 0), no PPE unknown. \
             Removing the plate changes no fluid equation, so the runs should agree; were the \
             PPE systems to differ at all, round-off and the flow's chaos would show it. Each \
             case with a gate once more, keeping the gate to the end; wall times: the median \
             above, the single run. Front samples identical: every front sample of the two runs \
             equal, bit for bit.\n\n\
             | case | gate removed at s | wall s (removed) | wall s (kept) | wall ratio | front MRE % (removed) | front MRE % (kept) | MRE change, points | largest front difference (m) | front samples identical |\n\
             |---|---|---|---|---|---|---|---|---|---|\n",
        );
        for g in &rep.gate_skips {
            let _ = writeln!(
                s,
                "| {} | {:.3} | {:.2} | {:.2} | {:.3} | {} | {} | {:+.2} | {:.1e} | {} |",
                g.case,
                g.dropped_at_s,
                g.drop_wall_s,
                g.keep_wall_s,
                g.drop_wall_s / g.keep_wall_s,
                fmt(g.drop_mre_pct, 2),
                fmt(g.keep_mre_pct, 2),
                g.drop_mre_pct - g.keep_mre_pct,
                g.max_front_diff_m,
                if g.samples_identical { "yes" } else { "no" }
            );
        }
    }
    s.push_str("\n## Against the baseline\n\n");
    match baseline {
        None => s.push_str(
            "No `baseline.csv` existed: this run wrote it (these figures are the baseline).\n",
        ),
        Some(base) => {
            let _ = writeln!(
                s,
                "Baseline: `baseline.csv` in this folder, written by the first bench run here (for reports/bench: before any speed work)."
            );
            comparison_table(&mut s, "baseline", &rep.rows, base, &rep.comparisons);
        }
    }
    s.push_str("\n## Against the previous run\n\n");
    match previous {
        None => s.push_str("No previous `bench.csv` in this folder.\n"),
        Some(prev) => {
            let _ = writeln!(
                s,
                "Previous run: `bench.csv` in this folder as it was before this run (the figures of the last committed bench)."
            );
            comparison_table(
                &mut s,
                "previous",
                &rep.rows,
                prev,
                &rep.previous_comparisons,
            );
        }
    }
    s.push_str("\n## Profile\n\n");
    match &rep.profile {
        None => s.push_str("Not run (`--no-profile`).\n"),
        Some(Err(e)) => {
            let _ = writeln!(s, "Skipped: {e}");
        }
        Some(Ok(p)) => s.push_str(&profile::markdown(p)),
    }
    s.push_str("\n## Files\n\n`bench.csv`: every figure above, one row per case. `baseline.csv`: the baseline compared with; delete it to make the next run the baseline. The previous run's `bench.csv` is read before this run overwrites it.\n");
    s
}

/// Where the steps come from: the bound of the time-step rule that set dt,
/// per phase of the flow.
/// Each case timed with the older binary and this one in the same run,
/// repetition by repetition (medians).
fn before_after_section(s: &mut String, exe: &Path, pairs: &[(CaseRow, CaseRow)]) {
    let _ = writeln!(
        s,
        "## Before and after (`--before {}`)\n\n\
         Every case run by this binary, then by the older one, in this one bench run (same \
         machine, same repetitions, one child process at a time). *Outside the solve*: the median wall time times (1 - the \
         solve's share) over particles x steps; *solve*: the median wall time times the solve's \
         share over the steps. Ratio: after / before.\n",
        exe.display()
    );
    s.push_str(
        "| case | wall s before | after | ratio | steps before | after | solve ms/step before | after | \
         outside the solve µs/particle-step before | after | PPE iters/step before | after | \
         front MRE % before | after |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|---|\n",
    );
    let solve_ms = |r: &CaseRow| r.wall_median_s * r.share_solve / r.steps.max(1) as f64 * 1e3;
    let outside_us = |r: &CaseRow| {
        r.wall_median_s * (1.0 - r.share_solve) / (r.particles * r.steps).max(1) as f64 * 1e6
    };
    for (b, a) in pairs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            a.case,
            fmt(b.wall_median_s, 2),
            fmt(a.wall_median_s, 2),
            fmt(a.wall_median_s / b.wall_median_s, 3),
            b.steps,
            a.steps,
            fmt(solve_ms(b), 2),
            fmt(solve_ms(a), 2),
            fmt(outside_us(b), 3),
            fmt(outside_us(a), 3),
            fmt(b.ppe_iters_per_step, 1),
            fmt(a.ppe_iters_per_step, 1),
            fmt(b.mre_pct, 2),
            fmt(a.mre_pct, 2)
        );
    }
    s.push('\n');
}

fn step_sources_section(s: &mut String, sources: &[(String, Vec<crate::child::StepPhase>)]) {
    if sources.is_empty() {
        return;
    }
    let _ = write!(
        s,
        "\n### Where the steps come from\n\nEach step's dt is the smallest of dt_max, the CFL \
         bound cfl h / |u|max, the viscous bound 0.125 h² / nu, the force bound \
         0.25 sqrt(h / g) and, in the stabilised preset, the gravity-wave bound {} dr / \
         sqrt(g H) with H the column's height (`steps.csv` column `dt_bound`, `summary.json` \
         `steps_by_dt_bound`); *landing* steps are shortened to land on a sample time or the \
         end. Phases: the collapse, until the surge front is within half a spacing of the \
         right wall (the first sample there), and the impact and after. First repetition of \
         each case.\n\n| case | phase | t (s) | steps | dt_max | CFL | viscous | force | gravity wave \
         | landing | mean dt (ms) | smallest dt (ms) |\n|---|---|---|---|---|---|---|---|---|---|---|---|\n",
        isph_solver::scene::STABILISED_GRAVITY_WAVE,
    );
    for (case, phases) in sources {
        for p in phases {
            let n = p.total();
            let share = |k: usize| {
                if n == 0 {
                    "0".to_string()
                } else {
                    format!("{k} ({:.0} %)", 100.0 * k as f64 / n as f64)
                }
            };
            let _ = writeln!(
                s,
                "| {case} | {} | {:.3} - {:.3} | {n} | {} | {} | {} | {} | {} | {} | {} | {} |",
                p.name,
                p.t_from_s,
                p.t_to_s,
                share(p.steps.dt_max),
                share(p.steps.cfl),
                share(p.steps.viscous),
                share(p.steps.force),
                share(p.steps.gravity_wave),
                share(p.steps.landing),
                fmt(1e3 * p.dt_mean_s, 3),
                fmt(1e3 * p.dt_min_s, 3),
            );
        }
    }
}

/// The rows against `reference` (the baseline or the previous run), with
/// the flags.
fn comparison_table(
    s: &mut String,
    name: &str,
    rows: &[CaseRow],
    reference: &[CaseRow],
    comparisons: &[(String, Option<Comparison>)],
) {
    let _ = writeln!(
        s,
        "Flagged: a median wall time more than {:.0} % above the {name}'s, or a front MRE more \
         than {} points above it.\n",
        THRESHOLDS.slowdown * 100.0,
        THRESHOLDS.mre_points
    );
    let _ = writeln!(
        s,
        "| case | wall s ({name}) | wall ratio | µs/particle-step ({name}) | MRE % ({name}) | \
         MRE change, points | flag |\n|---|---|---|---|---|---|---|"
    );
    for (r, (_, c)) in rows.iter().zip(comparisons) {
        match (c, reference.iter().find(|b| b.case == r.case)) {
            (Some(c), Some(b)) => {
                let mut flag = Vec::new();
                if c.slower {
                    flag.push("**⚠ SLOWER**");
                }
                if c.less_accurate {
                    flag.push("**⚠ LESS ACCURATE**");
                }
                let other;
                if let Some(cpu) = &c.other_cpu {
                    other = format!("wall not compared: its CPU {cpu}, this run's {}", r.cpu);
                    flag.push(&other);
                }
                let points;
                if let Some((now, then)) = c.other_points {
                    points = format!(
                        "MRE not compared: scored over {now} reference points, the {name}'s over \
                         {then} (the points fixed by the initial condition are left out now, \
                         studies/README.md)"
                    );
                    flag.push(&points);
                }
                let _ = writeln!(
                    s,
                    "| {} | {} ({}) | {} | {} ({}) | {} ({}) | {} | {} |",
                    r.case,
                    fmt(r.wall_median_s, 2),
                    fmt(b.wall_median_s, 2),
                    fmt(c.wall_ratio, 3),
                    fmt(r.us_per_particle_step, 3),
                    fmt(b.us_per_particle_step, 3),
                    fmt(r.mre_pct, 2),
                    fmt(b.mre_pct, 2),
                    if c.other_points.is_some() {
                        "–".to_string()
                    } else {
                        format!("{:+.2}", c.mre_change_points)
                    },
                    if flag.is_empty() {
                        "ok".to_string()
                    } else {
                        flag.join(" ")
                    }
                );
            }
            _ => {
                let _ = writeln!(s, "| {} | not in the {name} | | | | | |", r.case);
            }
        }
    }
    let reg = flagged(comparisons);
    if reg.is_empty() {
        s.push_str("\nNo case is flagged.\n");
    } else {
        let _ = writeln!(s, "\n**⚠ REGRESSION** in: {}.", reg.join(", "));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use isph_harness::reference::TimeUnit;

    #[test]
    fn the_shipped_bench_file_gives_the_fixed_cases() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cases = fixed_cases(&root, false).unwrap();
        let keys: Vec<&str> = cases.iter().map(|c| c.key.as_str()).collect();
        assert_eq!(
            keys,
            [
                "exp1-cubic-0.006",
                "exp1-cubic-0.003",
                "exp2-cubic-0.003",
                "exp1-cubic-0.006-stabilised",
                "exp1-cubic-0.003-stabilised",
                "exp2-cubic-0.003-stabilised"
            ]
        );
        assert_eq!(fixed_cases(&root, true).unwrap().len(), 4);
        let c = &cases[0];
        assert_eq!(c.scene, "studies/scenes/koshizuka_oka_1996.toml");
        assert_eq!(
            c.reference.file,
            "reference_data/koshizuka_oka_1996_front_exp.csv"
        );
        assert_eq!(c.reference.time_unit, TimeUnit::SqrtLOver2g);
        assert!(c.reference.window.below_right_wall);
        assert_eq!(cases[3].overrides, ["numerics.scheme=\"stabilised\""]);
        for c in &cases {
            assert!(root.join(&c.scene).is_file() && root.join(&c.reference.file).is_file());
        }
        let cf = CaseFile::new(&root, BENCH_FILE);
        assert!(parse_cases(&cf, "presets = []\n[[experiment]]\nkey = \"x\"\n", false).is_err());
    }

    #[test]
    fn wall_times_are_compared_only_on_the_same_cpu() {
        let rows = |text: &str| parse_rows(text).unwrap();
        let now = rows("case,wall_median_s,front_mre_pct,cpu\na,20,10,EPYC\n");
        let same = rows("case,wall_median_s,front_mre_pct,cpu\na,10,10,EPYC\n");
        let other = rows("case,wall_median_s,front_mre_pct,cpu\na,10,9,Xeon\n");
        let unknown = rows("case,wall_median_s,front_mre_pct\na,10,10\n");
        let c = |reference: &[CaseRow]| compare_rows(&now, Some(reference))[0].1.clone().unwrap();
        assert!(c(&same).slower && c(&same).other_cpu.is_none());
        let o = c(&other);
        assert!(!o.slower && o.other_cpu.as_deref() == Some("Xeon"));
        // The front MRE is the machine's no matter the CPU: still judged.
        assert!(o.less_accurate);
        assert_eq!(c(&unknown).other_cpu.as_deref(), Some("not recorded"));
    }

    #[test]
    fn mres_over_different_reference_points_are_not_compared() {
        let rows = |text: &str| parse_rows(text).unwrap();
        let head = "case,wall_median_s,front_mre_pct,front_mre_points,cpu\n";
        let now = rows(&format!("{head}a,10,12.2,8,EPYC\n"));
        let more_points = rows(&format!("{head}a,10,11.0,9,EPYC\n"));
        let same_points = rows(&format!("{head}a,10,11.0,8,EPYC\n"));
        let c = |reference: &[CaseRow]| compare_rows(&now, Some(reference))[0].1.clone().unwrap();
        let o = c(&more_points);
        assert!(!o.less_accurate && o.other_points == Some((8, 9)), "{o:?}");
        let s = c(&same_points);
        assert!(s.less_accurate && s.other_points.is_none(), "{s:?}");
    }

    #[test]
    fn the_bench_front_leaves_out_the_points_the_initial_condition_fixes() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cases = fixed_cases(&root, false).unwrap();
        let c = &cases[0];
        let scene = isph_io::load_scene(&root.join(&c.scene)).unwrap();
        let (all_t, _) = read_reference(&root, &c.reference).unwrap();
        let w = windowed_reference(&root, c, &scene).unwrap();
        // Koshizuka & Oka's front starts at (T = 0, Z = 1), the column's
        // own width: not scored; the next points are.
        assert_eq!(all_t[0], 0.0);
        assert!(w.t.iter().all(|&t| t > 0.0));
        assert_eq!(w.t.len(), 8, "{:?}", w.t);
        assert_eq!(w.t[0], all_t[1]);
        // A model front equal to the reference at every scored point but
        // one, off by 8 %: the MRE is 1 % over the 8 points.
        let mt: Vec<f64> = w.t.iter().map(|t| t / w.time_factor).collect();
        let mut mv: Vec<f64> = w.v.iter().map(|v| v / w.value_factor).collect();
        mv[3] *= 1.08;
        let (mre, n) = score_front(&w, &mt, &mv);
        assert_eq!(n, 8);
        assert!((mre - 1.0).abs() < 1e-9, "{mre}");
    }

    #[test]
    fn bench_file_errors_name_the_field() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let cf = CaseFile::new(&root, BENCH_FILE);
        let text = std::fs::read_to_string(root.join(BENCH_FILE)).unwrap();
        let bad = |from: &str, to: &str| {
            assert!(text.contains(from), "{from}");
            parse_cases(&cf, &text.replacen(from, to, 1), false)
                .unwrap_err()
                .to_string()
        };
        assert_eq!(
            bad("time_unit = \"sqrt(L/2g)\"", "time_unit = \"min\""),
            format!(
                "studies/bench.toml: field `experiment[0].reference.time_unit`: \
                 unknown time unit 'min'; allowed: {}",
                TimeUnit::ALLOWED
            )
        );
        let e = bad("scenes/cruchaga_2007.toml", "scenes/nope.toml");
        assert!(
            e.starts_with("studies/bench.toml: field `experiment[1].scene`: no scene file"),
            "{e}"
        );
        let e = bad("spacings_m = [0.006, 0.003]", "spacings_m = [0.006, 3.0]");
        assert_eq!(
            e,
            "studies/bench.toml: field `experiment[0].spacings_m[1]`: is 3; allowed: a spacing in m, 0 < dr < 1"
        );
        let e = bad("value_column = \"Z\"\n", "");
        assert!(e.contains("missing field `value_column`"), "{e}");
    }
}
