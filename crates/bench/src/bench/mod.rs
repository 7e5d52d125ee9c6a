//! The fixed bench: every case run one at a time in its own child process,
//! `repetitions` times; medians; the front error beside the time; a
//! comparison with the figures of the previous run kept in the repository.

mod cases;
mod front;
mod readme;
mod rows;

use crate::child::{run_child, CaseSpec, ChildResult};
use crate::profile::{self, Profile};
use crate::stats::{self, Comparison, THRESHOLDS};
pub use cases::*;
pub use front::*;
use readme::*;
pub use rows::*;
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
                        (r.wall_median_s, r.front_mre_pct),
                        (x.wall_median_s, x.front_mre_pct),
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
                    if x.front_mre_points != r.front_mre_points {
                        c.less_accurate = false;
                        c.other_points = Some((r.front_mre_points, x.front_mre_points));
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
use isph_harness::machine::command_output;
pub(crate) use isph_harness::machine::logical_cpus as cpus;

pub(crate) fn cpu_model() -> String {
    isph_harness::machine::cpu_model().unwrap_or_else(|| "unknown CPU".into())
}

/// Which solver the figures belong to: the source hash the binary was
/// built from, whether that is the source on disk, and the git state.
pub(crate) fn solver_provenance(root: &Path) -> String {
    let dir = root.to_string_lossy();
    let run = |args: &[&str]| command_output("git", &[&["-C", &dir], args].concat());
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

/// Every case's scene, checked at its spacing, and its reference read:
/// all before any case runs.
fn load_scenes(root: &Path, cases: &[BenchCase]) -> Result<Vec<isph_solver::Scene>, String> {
    let mut scenes = Vec::new();
    for c in cases {
        let scene = isph_io::load_scene(&root.join(&c.scene)).map_err(|e| e.to_string())?;
        scene
            .validate_spacing(c.spacing_m)
            .map_err(|e| format!("{}: {}", c.key, e.message))?;
        read_reference(root, &c.reference)?;
        scenes.push(scene);
    }
    Ok(scenes)
}

/// One case of the fixed bench, run: what its extra runs need.
#[derive(Clone, Copy)]
struct CaseAt<'a> {
    root: &'a Path,
    case: &'a BenchCase,
    scene: &'a isph_solver::Scene,
    spec: &'a CaseSpec,
    work: &'a Path,
    /// The first full run and the median wall time of the repetitions.
    full: &'a ChildResult,
    full_wall: f64,
    mre: (f64, usize),
    progress: bool,
}

/// The case once more, to the end of its reference window only.
fn auto_end_row(at: &CaseAt) -> Result<SkipRow, String> {
    let auto_end = auto_end_time_s(at.root, at.case, at.scene)?;
    let short = at.run_again("auto", |spec| spec.end_time_s = Some(auto_end))?;
    let short_mre = front_mre(at.root, at.case, at.scene, &short)?;
    let full = at.full;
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
    at.note(
        &format!("to the reference window's end ({auto_end:.3} s)"),
        &short,
    );
    Ok(SkipRow {
        case: at.case.key.clone(),
        full_end_s: full.summary.t_reached_s,
        auto_end_s: auto_end,
        full_wall_s: at.full_wall,
        auto_wall_s: short.summary.wall_time.total_s,
        full_mre_pct: at.mre.0,
        auto_mre_pct: short_mre.0,
        samples_identical,
    })
}

/// A case whose gate was dropped once clear, once more keeping it.
fn gate_row(at: &CaseAt) -> Result<Option<GateSkipRow>, String> {
    let full = at.full;
    // a series' bits, to compare two runs exactly
    let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let Some(dropped_at_s) = full.summary.gate_dropped_at_s else {
        return Ok(None);
    };
    let kept = at.run_again("gate", |spec| {
        spec.overrides.push("numerics.drop_clear_gate=false".into())
    })?;
    let kept_mre = front_mre(at.root, at.case, at.scene, &kept)?;
    let samples_identical =
        bits(&full.t_s) == bits(&kept.t_s) && bits(&full.front_x_m) == bits(&kept.front_x_m);
    let max_front_diff_m = full
        .t_s
        .iter()
        .zip(&full.front_x_m)
        .filter_map(|(t, x)| {
            let k = kept.t_s.iter().position(|kt| kt.to_bits() == t.to_bits())?;
            Some((x - kept.front_x_m[k]).abs())
        })
        .fold(0.0, f64::max);
    at.note("keeping the gate", &kept);
    Ok(Some(GateSkipRow {
        case: at.case.key.clone(),
        dropped_at_s,
        drop_wall_s: at.full_wall,
        keep_wall_s: kept.summary.wall_time.total_s,
        drop_mre_pct: at.mre.0,
        keep_mre_pct: kept_mre.0,
        max_front_diff_m,
        samples_identical,
    }))
}

impl CaseAt<'_> {
    /// The case once more in a child (files tagged `<key>-<tag>`), its
    /// spec changed by `change`.
    fn run_again(
        &self,
        tag: &str,
        change: impl FnOnce(&mut CaseSpec),
    ) -> Result<ChildResult, String> {
        let mut spec = self.spec.clone();
        change(&mut spec);
        let tag = format!("{}-{tag}", self.case.key);
        run_child(None, &spec, self.work, &tag, &[], &[])
    }

    /// The progress line of an extra run.
    fn note(&self, what: &str, r: &ChildResult) {
        if self.progress {
            eprintln!(
                "bench: {} {what}: {:.2} s",
                self.case.key, r.summary.wall_time.total_s
            );
        }
    }
}

/// Run the fixed set, write `reports/bench/` (or `reports/bench-quick/`):
/// README.md, bench.csv and, if absent, baseline.csv.
pub fn run_bench(root: &Path, opts: &BenchOptions) -> Result<BenchReport, String> {
    let started = std::time::Instant::now();
    let out_dir = root
        .join("reports")
        .join(if opts.quick { "bench-quick" } else { "bench" });
    std::fs::create_dir_all(&out_dir).map_err(|e| format!("{}: {e}", out_dir.display()))?;
    let reps = if opts.quick { 1 } else { opts.repetitions }.max(1);
    let work = std::env::temp_dir().join(format!("isph-bench-{}", std::process::id()));
    let loadavg_start = loadavg();
    if opts.progress {
        eprintln!("bench: load average at start {loadavg_start}");
    }
    let cases = fixed_cases(root, opts.quick)?;
    let scenes = load_scenes(root, &cases)?;
    let mut rows = Vec::new();
    let mut skips = Vec::new();
    let mut gate_skips = Vec::new();
    let mut step_sources = Vec::new();
    let mut before_after = Vec::new();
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
        let repeat = |exe: Option<&Path>, which: &str| {
            let tag = format!("{}{which}", case.key);
            crate::child::repeat(exe, &spec, &work, &tag, reps, |rep, r| {
                if opts.progress {
                    eprintln!(
                        "bench: {tag} run {}/{reps}: {:.2} s, {} particles, {} steps, load {}",
                        rep + 1,
                        r.summary.wall_time.total_s,
                        r.summary.particles.total,
                        r.summary.steps,
                        loadavg()
                    );
                }
            })
        };
        let runs = repeat(None, "")?;
        let mre = front_mre(root, case, scene, &runs[0])?;
        let row = case_row(case, &runs, mre);
        if let Some(exe) = &opts.before {
            let before = repeat(Some(exe), "-before")?;
            let before_mre = front_mre(root, case, scene, &before[0])?;
            before_after.push((case_row(case, &before, before_mre), row.clone()));
        }
        step_sources.push((case.key.clone(), runs[0].step_phases.clone()));
        let full_wall = row.wall_median_s;
        rows.push(row);
        let at = CaseAt {
            root,
            case,
            scene,
            spec: &spec,
            work: &work,
            full: &runs[0],
            full_wall,
            mre,
            progress: opts.progress,
        };
        skips.push(auto_end_row(&at)?);
        gate_skips.extend(gate_row(&at)?);
    }
    if opts.profile && opts.progress {
        eprintln!("bench: profiling a short case (callgrind, 1 thread) ...");
    }
    let prof = opts
        .profile
        .then(|| profile::profile_short_case(root, &work, opts.quick));
    let loadavg_end = loadavg();
    let _ = std::fs::remove_dir_all(&work);

    // The rows of a CSV in the folder, if it is there.
    let read = |name: &str| -> Result<Option<Vec<CaseRow>>, String> {
        let path = out_dir.join(name);
        std::fs::read_to_string(&path).ok().map_or(Ok(None), |t| {
            parse_rows(&t)
                .map(Some)
                .map_err(|e| format!("{}: {e}", path.display()))
        })
    };
    let baseline_path = out_dir.join("baseline.csv");
    let baseline = read("baseline.csv")?;
    let previous = read("bench.csv")?;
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

#[cfg(test)]
mod tests {
    use super::*;
    use isph_harness::case_file::CaseFile;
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
