//! The report of one preset: number formats, `stress.csv`, the outcome of a
//! run, the side-by-side table of both presets, and `README.md` assembled
//! from the sections.

use super::*;

// ---------------------------------------------------------------------------
// Formatting.

pub(crate) use isph_harness::format::{fixed_unsigned_zero as f, sci3 as e3};

pub(super) fn yes(b: bool) -> &'static str {
    if b {
        "yes"
    } else {
        "**no**"
    }
}

pub(crate) use isph_harness::date::utc_now_minutes as utc_now;
pub(crate) use isph_harness::machine::one_line as machine;

/// Long-format rows of stress.csv: section, case, metric, value.
#[derive(Default)]
pub(super) struct Csv(Vec<(String, String, String, f64)>);
impl Csv {
    pub(super) fn put(&mut self, section: &str, case: &str, metric: &str, value: f64) {
        self.0
            .push((section.into(), case.into(), metric.into(), value));
    }
    /// Several metrics of one case.
    pub(super) fn put_all<const N: usize>(
        &mut self,
        section: &str,
        case: &str,
        metrics: [(&str, f64); N],
    ) {
        for (metric, value) in metrics {
            self.put(section, case, metric, value);
        }
    }
    pub(super) fn text(&self) -> String {
        let mut s = String::from("section,case,metric,value\n");
        for (a, b, c, v) in &self.0 {
            let _ = writeln!(s, "{a},{b},{c},{v}");
        }
        s
    }
}

/// A row of a "measure | value" table: name, text, CSV key ("" for none),
/// value.
pub(super) type MeasureRow = (&'static str, String, &'static str, f64);

/// A "measure | value" table into `md`, each row's value with a key into
/// `csv` (section, case).
pub(super) fn measure_table(
    md: &mut String,
    csv: &mut Csv,
    section: &str,
    case: &str,
    rows: Vec<MeasureRow>,
) {
    let mut t = Table::new(["measure", "value"]);
    for (name, text, key, v) in rows {
        t.row([name.to_string(), text]);
        if !key.is_empty() {
            csv.put(section, case, key, v);
        }
    }
    t.write_to(md);
}

/// The rows on wall reflections and unconverged PPE steps of a run (`ppe`
/// the latter's name, `keys` their CSV keys).
pub(super) fn wall_ppe_rows(
    o: &RunOutput,
    ppe: &'static str,
    keys: [&'static str; 2],
) -> [MeasureRow; 2] {
    let s = &o.summary;
    [
        (
            "wall reflections / deepest penetration",
            format!(
                "{} / {} m",
                s.wall_reflections,
                e3(s.max_wall_penetration_m)
            ),
            keys[0],
            s.wall_reflections as f64,
        ),
        (
            ppe,
            format!("{} of {}", s.ppe_unconverged_steps, s.steps),
            keys[1],
            s.ppe_unconverged_steps as f64,
        ),
    ]
}

/// Where the "Both presets" table goes in the paper's README.
pub(super) const BOTH_MARK: &str = "<!-- both presets -->\n";
/// What the stabilised README says in its place.
pub(super) const STAB_NOTE: &str = "Both presets side by side: the table at the top of \
                         [the paper preset's report](../README.md).\n\n";

pub(super) fn copy_dir(from: &Path, to: &Path) -> std::io::Result<()> {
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
pub(super) fn both_table(p: &StressReport, s: &StressReport, quick: bool) -> String {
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
    let names = [
        "still water: bounded?",
        "still water: fastest particle after settling / sqrt(gH)",
        "still water: largest RMS speed after settling / sqrt(gH)",
        "still water: closest pair / dr at the end",
        "still water: largest single bottom-pressure sample error (%)",
        "still water: drift of the bottom-pressure error (points)",
        "CFL sweep: largest stable CFL",
        "CFL sweep: smallest stable CFL",
        "long run: close to hydrostatic?",
        "fine column (dr = 0.00075 m): outcome",
        "fine column: wall time (s)",
        "fine column: memory added (peak resident set)",
    ];
    let (a, b) = (side_cells(&p.side), side_cells(&s.side));
    let mut t = Table::new(["measure", "paper", "stabilised"]);
    for ((name, a), b) in names.into_iter().zip(a).zip(b) {
        t.row([name.to_string(), a, b]);
    }
    t.write_to(&mut md);
    md.push('\n');
    md
}

/// One preset's column of the "Both presets" table, in its rows' order.
fn side_cells(s: &Side) -> [String; 12] {
    let b = |v: Option<bool>| v.map_or("n/a".to_string(), |x| yes(x).to_string());
    let c = |v: Option<f64>| v.map_or("none".to_string(), |x| x.to_string());
    [
        b(s.still_bounded),
        e3(s.vmax_settled_over_sqrt_gh),
        e3(s.vrms_settled_over_sqrt_gh),
        f(s.closest_pair_end_dr, 3),
        f(s.max_sample_error_pct, 2),
        f(s.drift_pct, 2),
        c(s.largest_stable_cfl),
        c(s.smallest_stable_cfl),
        b(s.long_settled),
        s.fine_outcome.replace('|', "/"),
        f(s.fine_wall_s, 1),
        s.fine_memory_mb
            .map_or("not measured".to_string(), |x| format!("{} MB", f(x, 0))),
    ]
}

// ---------------------------------------------------------------------------
// The report.

pub(super) fn by(done: &[Done], s: Section) -> Vec<&Done> {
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
pub(super) fn write_report(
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
        "Written by `cargo xtask stress{}` on {}{quick_note}. Every case is a \
         case folder of `reports/cases/` (the study pipeline's, computed once for a \
         solver source and read back after; the fine column alone runs again each time, \
         for the memory it adds): cubic kernel, h = 1.2 dr, the scene's numerics unless \
         stated, with the **{preset}** scheme preset (`numerics.scheme = \"{preset}\"` \
         added to every case); `stress.csv` holds every number below, `figures/` the plots.\n",
        if opts.quick { " --quick" } else { "" },
        utc_now()
    );
    md.push_str(BOTH_MARK);

    // ---------------- still water
    let hydro = by(done, Section::Hydro)[0];
    section_hydro(&mut md, &mut csv, hydro, plan, &figs)?;

    // ---------------- CFL sweep
    let (largest, smallest) = section_cfl(&mut md, &mut csv, &by(done, Section::Cfl), plan, &figs)?;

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
        "- solver: `{}`, solver source hash `{}` (built into the binary that ran)\n- configuration hash (FNV-1a 64 of every case's scene, spacing, kernel, end time): `{h:016x}`\n\
         - machine: {}\n- rayon threads per run: {}; {} cases, total wall time {} s\n\
         - runs are bit-identical whatever the thread count (solver design, checked by the solver's tests); \
         per-case hashes are in `stress.csv` (`config_hash_lo32`).\n",
        isph_solver::SOLVER_VERSION,
        isph_solver::source::source_hash_hex(),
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
    let win = plan.still_window();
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
        energy_max_growth_pct: growth_closed,
        energy_max_growth_open_pct: growth_open,
        harder,
        wall_s: total_wall_s,
    };
    Ok((report, md))
}
