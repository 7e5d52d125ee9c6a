//! The efficiency report: run time against error over the efficiency
//! studies (one factor varied at a time around the default setting, since a
//! study's [overrides] are a cartesian product). Reads each study's
//! `reports/<study>/results.csv` (hand-parsed) and its case folders
//! (`case.json` for the settings, `timeseries.csv` for the error against the
//! finest run of the same settings); writes `reports/efficiency/README.md`
//! and one PNG per experiment.

use crate::stats;
use isph_harness::csv::parse_table;
use isph_harness::format::fixed as f;
use isph_harness::plots::{register_fonts, PlotResult, PALETTE};
use isph_harness::table::Table;
use plotters::prelude::*;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The efficiency studies, one factor each (studies/efficiency_*.toml).
pub const DEFAULT_STUDIES: [&str; 3] = [
    "efficiency_spacing",
    "efficiency_tolerance",
    "efficiency_cfl",
];

/// The default setting the one-factor studies vary around.
pub const DEFAULT_SPACING: f64 = 0.006;
pub const DEFAULT_CFL: f64 = 0.2;
pub const DEFAULT_TOLERANCE: f64 = 1e-6;

/// Absolute width (percentage points) of "within 10 % of the best error"
/// where the best is near zero (a sweep's next-to-finest run).
pub const FLOOR_POINTS: f64 = 0.1;

/// One case of an efficiency study, with its front errors.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub study: String,
    pub experiment: String,
    pub kernel: String,
    pub spacing_m: f64,
    pub cfl: f64,
    pub tolerance: f64,
    pub wall_s: f64,
    /// Front MRE % against the experiment (the primary reference).
    pub mre_pct: f64,
    pub reference: String,
    /// Front RMS difference % against the finest run of the same settings.
    pub self_pct: f64,
    /// Case id of that finest run (empty if this is it).
    pub finest: String,
    pub status: String,
    pub case_id: String,
    pub case_dir: PathBuf,
    pub tank_length_m: f64,
}

impl Point {
    /// What differs from the default setting ("default" if nothing).
    pub fn short_label(&self) -> String {
        let mut v = Vec::new();
        if self.kernel != "cubic" {
            v.push(self.kernel.clone());
        }
        if (self.spacing_m - DEFAULT_SPACING).abs() > 1e-12 {
            v.push(format!("dr {}", self.spacing_m));
        }
        if (self.cfl - DEFAULT_CFL).abs() > 1e-12 {
            v.push(format!("cfl {}", self.cfl));
        }
        if (self.tolerance / DEFAULT_TOLERANCE - 1.0).abs() > 1e-9 {
            v.push(format!("tol {:.0e}", self.tolerance));
        }
        if v.is_empty() {
            "default".into()
        } else {
            v.join(", ")
        }
    }

    pub fn label(&self) -> String {
        format!(
            "{}, dr = {} m, CFL = {}, PPE tol = {:.0e}",
            self.kernel, self.spacing_m, self.cfl, self.tolerance
        )
    }
}

/// The front-probe rows of a study's results.csv against the primary
/// reference, with the settings from each case's case.json.
pub fn read_study(root: &Path, study: &str) -> Result<Vec<Point>, String> {
    let dir = root.join("reports").join(study);
    let path = dir.join("results.csv");
    let text = std::fs::read_to_string(&path).map_err(|e| {
        format!(
            "{}: {e} (run `cargo xtask study {study} --jobs 1` first)",
            path.display()
        )
    })?;
    let (header, rows) = parse_table(&text).map_err(|e| format!("{}: {e}", path.display()))?;
    let col = |name: &str| header.iter().position(|h| h == name);
    for name in
        "experiment kernel spacing_m probe reference role mre_pct wall_s status case_id".split(' ')
    {
        col(name).ok_or(format!("{}: no column {name}", path.display()))?;
    }
    // a cell of a row by its column's name (checked above)
    let at = |r: &[String], name: &str| r[col(name).unwrap()].clone();
    let num = |r: &[String], name: &str| at(r, name).parse().unwrap_or(f64::NAN);
    let mut out = Vec::new();
    for r in rows {
        if at(&r, "probe") != "front_x_m" || at(&r, "role") != "primary" {
            continue;
        }
        // every study's case folders are in the shared reports/cases/
        let case_dir = root.join("reports/cases").join(at(&r, "case_id"));
        let case: serde_json::Value = std::fs::read_to_string(case_dir.join("case.json"))
            .ok()
            .and_then(|t| serde_json::from_str(&t).ok())
            .unwrap_or(serde_json::Value::Null);
        // a number of the case's scene, `d` if it has none
        let sn = |p: &str, d: f64| {
            let at = case.pointer(&format!("/config/scene/{p}"));
            at.and_then(serde_json::Value::as_f64).unwrap_or(d)
        };
        out.push(Point {
            study: study.to_string(),
            experiment: at(&r, "experiment"),
            kernel: at(&r, "kernel"),
            spacing_m: num(&r, "spacing_m"),
            cfl: sn("numerics/cfl", DEFAULT_CFL),
            tolerance: sn("numerics/ppe_tolerance", DEFAULT_TOLERANCE),
            wall_s: num(&r, "wall_s"),
            mre_pct: num(&r, "mre_pct"),
            reference: at(&r, "reference"),
            self_pct: f64::NAN,
            finest: String::new(),
            status: at(&r, "status"),
            case_id: at(&r, "case_id"),
            case_dir,
            tank_length_m: sn("tank/length_m", f64::NAN),
        });
    }
    Ok(out)
}

/// Index of the finest run of the same settings for each point: the same
/// study, experiment and kernel, the smallest (spacing, CFL, tolerance) in
/// that order. In a one-factor study that is the finest spacing, the
/// smallest CFL or the tightest tolerance of the sweep.
pub fn finest_of(points: &[Point]) -> Vec<usize> {
    let key = |x: &Point| (x.spacing_m, x.cfl, x.tolerance);
    let less = |q: &Point, b: &Point| key(q).partial_cmp(&key(b)) == Some(std::cmp::Ordering::Less);
    points
        .iter()
        .map(|p| {
            let same = |q: &&Point| {
                q.study == p.study && q.experiment == p.experiment && q.kernel == p.kernel
            };
            // the first of the smallest keys
            (0..points.len())
                .filter(|&j| same(&&points[j]))
                .reduce(|b, j| if less(&points[j], &points[b]) { j } else { b })
                .unwrap_or(0)
        })
        .collect()
}

fn front_series(dir: &Path) -> Option<(Vec<f64>, Vec<f64>)> {
    let (names, mut columns) = isph_io::read_timeseries(&dir.join("timeseries.csv")).ok()?;
    let k = names.iter().position(|n| n == "front_x_m")?;
    let front = std::mem::take(&mut columns[k]);
    Some((std::mem::take(&mut columns[0]), front))
}

/// Fill `self_pct`: the front's RMS difference from the finest run of the
/// same settings over that run's sample times while its front is short of
/// the right wall (by two spacings), over the range of its front there.
pub fn fill_self_errors(points: &mut [Point]) {
    let fin = finest_of(points);
    let series: Vec<Option<(Vec<f64>, Vec<f64>)>> =
        points.iter().map(|p| front_series(&p.case_dir)).collect();
    for (i, &f) in fin.iter().enumerate() {
        if i == f {
            continue;
        }
        points[i].finest = points[f].case_id.clone();
        if let (Some(a), Some(b)) = (&series[i], &series[f]) {
            let wall = points[f].tank_length_m - 2.0 * points[f].spacing_m;
            // until the finest run's front first reaches the wall (it may
            // recede later, when the reflected wave comes back)
            let t_cut =
                b.0.iter()
                    .zip(&b.1)
                    .find(|(_, v)| **v >= wall)
                    .map(|(t, _)| *t)
                    .unwrap_or(f64::INFINITY);
            points[i].self_pct =
                stats::nrms_diff_pct(&a.0, &a.1, &b.0, &b.1, |t, v| t < t_cut && v < wall);
        }
    }
}

/// Blue, red, green, orange.
const COLORS: [RGBColor; 4] = [PALETTE[0], PALETTE[1], PALETTE[2], PALETTE[3]];

fn log_range(v: impl Iterator<Item = f64>) -> (f64, f64) {
    let (lo, hi) = v
        .filter(|x| x.is_finite() && *x > 0.0)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), x| {
            (a.min(x), b.max(x))
        });
    if !lo.is_finite() {
        return (0.1, 10.0);
    }
    (lo / 1.4, hi * 1.4)
}

/// Round tick values (1, 2, 5 per decade; more when the range is narrow)
/// inside [lo, hi].
pub fn log_ticks(lo: f64, hi: f64) -> Vec<f64> {
    if !(lo > 0.0 && hi > lo && lo.is_finite() && hi.is_finite()) {
        return Vec::new();
    }
    let mults: &[f64] = if hi / lo < 4.0 {
        &[1.0, 1.2, 1.5, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0]
    } else if hi / lo < 30.0 {
        &[1.0, 1.5, 2.0, 3.0, 5.0, 7.0]
    } else {
        &[1.0, 2.0, 5.0]
    };
    let mut v = Vec::new();
    let mut e = lo.log10().floor() as i32;
    while 10f64.powi(e) <= hi {
        for m in mults {
            let x = m * 10f64.powi(e);
            if x >= lo && x <= hi {
                v.push(x);
            }
        }
        e += 1;
    }
    v
}

fn tick_label(x: &f64) -> String {
    if x.abs() < 1e-3 && *x != 0.0 {
        return format!("{x:.0e}");
    }
    let s = format!("{:.6}", x);
    let s = s.trim_end_matches('0').trim_end_matches('.');
    s.to_string()
}

/// Which points are on the Pareto front of (wall time, `err`): among all
/// of them, or (`per_study`) among those of their own study.
fn on_front(points: &[&Point], err: &dyn Fn(&Point) -> f64, per_study: bool) -> Vec<bool> {
    let xy: Vec<(f64, f64)> = points.iter().map(|p| (p.wall_s, err(p))).collect();
    (0..points.len())
        .map(|i| {
            let group: Vec<usize> = (0..points.len())
                .filter(|&j| !per_study || points[j].study == points[i].study)
                .collect();
            let k = group.iter().position(|&j| j == i).unwrap();
            stats::pareto_front(&group.iter().map(|&j| xy[j]).collect::<Vec<_>>())[k]
        })
        .collect()
}

/// One log-log panel: error (`err`) over wall time, one colour per study,
/// the Pareto front joined by a line and ringed.
fn panel(
    area: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    title: &str,
    y_desc: &str,
    points: &[&Point],
    studies: &[&str],
    err: &dyn Fn(&Point) -> f64,
    front_per_study: bool,
) -> PlotResult {
    let pts: Vec<(f64, f64)> = points.iter().map(|p| (p.wall_s, err(p))).collect();
    let ok = |x: &(f64, f64)| x.0 > 0.0 && x.1 > 0.0 && x.0.is_finite() && x.1.is_finite();
    let (x0, x1) = log_range(pts.iter().filter(|p| ok(p)).map(|p| p.0));
    let (y0, y1) = log_range(pts.iter().filter(|p| ok(p)).map(|p| p.1));
    let mut chart = ChartBuilder::on(area)
        .caption(title, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(42)
        .y_label_area_size(62)
        .build_cartesian_2d(
            (x0..x1).log_scale().with_key_points(log_ticks(x0, x1)),
            (y0..y1).log_scale().with_key_points(log_ticks(y0, y1)),
        )?;
    chart
        .configure_mesh()
        .x_label_formatter(&tick_label)
        .y_label_formatter(&tick_label)
        .x_desc("wall time (s)")
        .y_desc(y_desc)
        .label_style(("sans-serif", 14))
        .axis_desc_style(("sans-serif", 16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()?;
    let front = on_front(points, err, front_per_study);
    // one front line for each sweep, or one for all
    let groups: Vec<Option<&str>> = if front_per_study {
        studies.iter().map(|s| Some(*s)).collect()
    } else {
        vec![None]
    };
    for (g, study) in groups.iter().enumerate() {
        let mine = |i: &usize| study.is_none_or(|s| points[*i].study == s);
        let mut fp: Vec<(f64, f64)> = (0..points.len())
            .filter(|i| mine(i) && front[*i] && ok(&pts[*i]))
            .map(|i| pts[i])
            .collect();
        fp.sort_by(|a, b| a.0.total_cmp(&b.0));
        if fp.is_empty() {
            continue;
        }
        let color = if front_per_study {
            COLORS[g % COLORS.len()].mix(0.8)
        } else {
            BLACK.mix(0.6)
        };
        let series =
            chart.draw_series(LineSeries::new(fp.iter().copied(), color.stroke_width(1)))?;
        if g == 0 {
            series
                .label(if front_per_study {
                    "Pareto front of each sweep"
                } else {
                    "Pareto front"
                })
                .legend(|(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], BLACK.stroke_width(1))
                });
        }
        chart.draw_series(fp.iter().map(|&p| Circle::new(p, 8, BLACK.stroke_width(2))))?;
    }
    for (k, s) in studies.iter().enumerate() {
        let c = COLORS[k % COLORS.len()];
        let mine: Vec<(usize, &&Point)> = points
            .iter()
            .enumerate()
            .filter(|(i, p)| p.study == *s && ok(&pts[*i]))
            .collect();
        chart
            .draw_series(
                mine.iter()
                    .map(|(i, _)| Circle::new(pts[*i], 4, c.filled())),
            )?
            .label(s.trim_start_matches("efficiency_"))
            .legend(move |(x, y)| Circle::new((x + 9, y), 4, c.filled()));
        chart.draw_series(mine.iter().map(|(i, p)| {
            EmptyElement::at(pts[*i])
                + Text::new(
                    p.short_label(),
                    (7, -14),
                    ("sans-serif", 12).into_font().color(&c),
                )
        }))?;
    }
    chart
        .configure_series_labels()
        .background_style(WHITE.mix(0.85))
        .border_style(RGBColor(200, 200, 200))
        .label_font(("sans-serif", 14))
        .position(if front_per_study {
            SeriesLabelPosition::LowerLeft
        } else {
            SeriesLabelPosition::UpperRight
        })
        .draw()?;
    Ok(())
}

fn figure(path: &Path, exp: &str, points: &[&Point], studies: &[&str]) -> Result<(), String> {
    register_fonts();
    let tmp = path.with_extension("tmp.png");
    let r = (|| -> PlotResult {
        let root = BitMapBackend::new(&tmp, (1400, 560)).into_drawing_area();
        root.fill(&WHITE)?;
        let halves = root.split_evenly((1, 2));
        panel(
            &halves[0],
            &format!("{exp}: front MRE against the experiment"),
            "front MRE (%)",
            points,
            studies,
            &|p| p.mre_pct,
            false,
        )?;
        panel(
            &halves[1],
            &format!("{exp}: front against the finest run of the sweep"),
            "front RMS difference (% of range)",
            points,
            studies,
            &|p| p.self_pct,
            true,
        )?;
        root.present()?;
        Ok(())
    })();
    r.map_err(|e| format!("{}: {e}", path.display()))?;
    std::fs::rename(&tmp, path).map_err(|e| format!("{}: {e}", path.display()))
}

/// Read the studies, write reports/efficiency/README.md and its figures.
/// What `cargo xtask efficiency` and the bench binary print and exit with
/// after the report: 0 and its path, or 2 and the error.
pub fn efficiency_exit_code(root: &Path, studies: &[&str]) -> std::process::ExitCode {
    match efficiency_report(root, studies) {
        Ok(()) => {
            println!(
                "report: {}",
                root.join("reports/efficiency/README.md").display()
            );
            std::process::ExitCode::SUCCESS
        }
        Err(e) => {
            eprintln!("{e}");
            std::process::ExitCode::from(2)
        }
    }
}

/// One row of the "cheapest setting within 10 % of the best error" table.
fn best_line(s: &mut String, what: &str, sel: &[&Point], err: &dyn Fn(&Point) -> f64) {
    let xy: Vec<(f64, f64)> = sel.iter().map(|p| (p.wall_s, err(p))).collect();
    let Some(k) = stats::cheapest_within(&xy, 0.10, FLOOR_POINTS) else {
        let _ = writeln!(s, "| {what} | – | no finite error | | |");
        return;
    };
    let best = xy
        .iter()
        .filter(|p| p.0.is_finite() && p.1.is_finite())
        .map(|p| p.1)
        .fold(f64::INFINITY, f64::min);
    let _ = writeln!(
        s,
        "| {what} | {} | {} | {} | {} |",
        f(best, 2),
        sel[k].label(),
        f(sel[k].wall_s, 2),
        f(xy[k].1, 2)
    );
}

/// The solver these numbers come from: the source hash that the studies'
/// READMEs name (`cargo xtask reports` reads it here, so this summary is
/// flagged stale with them); each study's own hash where they differ.
fn solver_line(root: &Path, study_names: &[&str]) -> String {
    let hashes: Vec<(String, Option<String>)> = study_names
        .iter()
        .map(|n| {
            let readme = root.join("reports").join(n).join("README.md");
            let text = std::fs::read_to_string(readme).unwrap_or_default();
            (
                n.to_string(),
                isph_harness::report_status::written_at(&text),
            )
        })
        .collect();
    let first = hashes.first().and_then(|(_, h)| h.clone());
    match first {
        Some(h) if hashes.iter().all(|(_, x)| x.as_deref() == Some(h.as_str())) => {
            format!("Solver: source hash `{h}`, the one every study read here names in its README.")
        }
        _ => format!(
            "Solver: the studies were written at different solvers or name none ({}): \
             regenerate them (`cargo xtask efficiency`) before reading their numbers together.",
            hashes
                .iter()
                .map(|(n, h)| format!("`{n}` {}", h.as_deref().unwrap_or("none")))
                .collect::<Vec<_>>()
                .join(", ")
        ),
    }
}

pub fn efficiency_report(root: &Path, study_names: &[&str]) -> Result<(), String> {
    let mut points = Vec::new();
    for s in study_names {
        points.extend(read_study(root, s)?);
    }
    if points.is_empty() {
        return Err("no front rows against a primary reference in the studies' results".into());
    }
    fill_self_errors(&mut points);
    let out = root.join("reports/efficiency");
    std::fs::create_dir_all(out.join("figures")).map_err(|e| format!("{}: {e}", out.display()))?;
    let experiments: std::collections::BTreeSet<&String> =
        points.iter().map(|p| &p.experiment).collect();

    let mut s = String::new();
    s.push_str("# Efficiency: run time against error\n\n");
    let _ = writeln!(
        s,
        "Generated by `cargo xtask efficiency` from the studies {} (`studies/<name>.toml`, \
         results in `reports/<name>/`). A study's `[overrides]` are a cartesian product, so \
         each factor is swept in its own study around the default setting (cubic, dr = {} m, \
         CFL = {}, PPE tolerance = {:.0e}): spacing x kernel, PPE tolerance 1e-3 to 1e-8, CFL.\n",
        study_names
            .iter()
            .map(|n| format!("`{n}`"))
            .collect::<Vec<_>>()
            .join(", "),
        DEFAULT_SPACING,
        DEFAULT_CFL,
        DEFAULT_TOLERANCE
    );
    let _ = writeln!(s, "{}\n", solver_line(root, study_names));
    s.push_str(
        "Two errors of the surge front: the MRE % (docs/method.md eq. 20) against the experiment \
         (the primary reference of the study file, inside its valid window), and the RMS \
         difference from the finest run of the same settings (same study, experiment and \
         kernel; the smallest spacing, CFL or tolerance of the sweep), over that run's samples \
         until its front first comes within two spacings of the right wall or the run ends, in % \
         of its front's range there. The runs stop at `end_time_s = \"auto\"`: the last \
         valid point of the scored reference plus one sample interval. Wall time: the case's `wall_s` in results.csv (the solver's step loop), as \
         measured while the study ran (run it with `--jobs 1` for undisturbed times; the \
         machine is shared, so times are noisy). On the Pareto front: no other setting is both \
         faster and more accurate (over every setting for the experiment; within each sweep for \
         the finest run). The finest run of each sweep has no error against itself and is left \
         out of the second measure. The default setting is run once in each sweep: the spread of \
         its wall times is the measurement noise.\n\n",
    );
    for exp in &experiments {
        let pts: Vec<&Point> = points.iter().filter(|p| &p.experiment == *exp).collect();
        let fig = out.join(format!("figures/efficiency_{exp}.png"));
        figure(&fig, exp, &pts, study_names)?;
        let _ = writeln!(
            s,
            "## {exp}\n\n![run time against error, {exp}](figures/efficiency_{exp}.png)\n"
        );
        let _ = writeln!(
            s,
            "**Cheapest setting within 10 % of the best error** (or within {FLOOR_POINTS} points \
             of it where the best is near zero). Against the experiment, over every setting; \
             against the finest run, within each sweep (each sweep has its own finest run, so \
             those errors are not comparable across sweeps).\n\n\
             | error | best % | cheapest setting within 10 % | wall s | its error % |\n|---|---|---|---|---|"
        );
        best_line(
            &mut s,
            "front MRE against the experiment, all settings",
            &pts,
            &|p: &Point| p.mre_pct,
        );
        for st in study_names {
            let sel: Vec<&Point> = pts.iter().copied().filter(|p| p.study == *st).collect();
            if !sel.is_empty() {
                best_line(
                    &mut s,
                    &format!("front vs the finest run, sweep `{st}`"),
                    &sel,
                    &|p: &Point| p.self_pct,
                );
            }
        }
        s.push('\n');
        let front_mre = on_front(&pts, &|p| p.mre_pct, false);
        // the Pareto front against the finest run, within each sweep
        let front_self = on_front(&pts, &|p| p.self_pct, true);
        let mut t = Table::new(
            "study | setting | wall s | front MRE % | Pareto (MRE) | vs finest % | \
             Pareto in its sweep (finest) | status | case"
                .split(" | "),
        );
        let mut order: Vec<usize> = (0..pts.len()).collect();
        order.sort_by(|&a, &b| pts[a].wall_s.total_cmp(&pts[b].wall_s));
        let yes = |on: bool| (if on { "**yes**" } else { "" }).to_string();
        for i in order {
            let p = pts[i];
            t.row([
                p.study.trim_start_matches("efficiency_").to_string(),
                p.label(),
                f(p.wall_s, 2),
                f(p.mre_pct, 2),
                yes(front_mre[i]),
                if p.finest.is_empty() {
                    "(finest)".to_string()
                } else {
                    f(p.self_pct, 2)
                },
                yes(front_self[i]),
                p.status.clone(),
                format!("`{}`", p.case_id),
            ]);
        }
        t.write_to(&mut s);
        s.push('\n');
    }
    isph_io::write_atomic(&out.join("README.md"), s.as_bytes()).map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pt(study: &str, kernel: &str, dr: f64, cfl: f64, tol: f64) -> Point {
        Point {
            study: study.into(),
            experiment: "exp1".into(),
            kernel: kernel.into(),
            spacing_m: dr,
            cfl,
            tolerance: tol,
            wall_s: 1.0,
            mre_pct: 1.0,
            reference: String::new(),
            self_pct: f64::NAN,
            finest: String::new(),
            status: "complete".into(),
            case_id: format!("{study}-{kernel}-{dr}-{cfl}-{tol}"),
            case_dir: PathBuf::new(),
            tank_length_m: 0.584,
        }
    }

    #[test]
    fn the_finest_run_of_each_sweep() {
        let p = vec![
            pt("sp", "cubic", 0.006, 0.2, 1e-6),   // 0
            pt("sp", "cubic", 0.004, 0.2, 1e-6),   // 1: finest cubic
            pt("sp", "quintic", 0.006, 0.2, 1e-6), // 2
            pt("sp", "quintic", 0.005, 0.2, 1e-6), // 3: finest quintic
            pt("tol", "cubic", 0.006, 0.2, 1e-3),  // 4
            pt("tol", "cubic", 0.006, 0.2, 1e-8),  // 5: tightest
            pt("cfl", "cubic", 0.006, 0.4, 1e-6),  // 6
            pt("cfl", "cubic", 0.006, 0.1, 1e-6),  // 7: smallest CFL
        ];
        assert_eq!(finest_of(&p), vec![1, 1, 3, 3, 5, 5, 7, 7]);
        assert_eq!(p[0].short_label(), "default");
        assert_eq!(p[3].short_label(), "quintic, dr 0.005");
        assert_eq!(p[4].short_label(), "tol 1e-3");
    }

    #[test]
    fn pareto_fronts_over_all_points_and_within_each_sweep() {
        let mut p = [
            pt("sp", "cubic", 0.006, 0.2, 1e-6),
            pt("sp", "cubic", 0.004, 0.2, 1e-6),
            pt("tol", "cubic", 0.006, 0.2, 1e-3),
        ];
        // (wall, error): sp (1, 5), sp (2, 4), tol (3, 4.5)
        for (q, (w, e)) in p.iter_mut().zip([(1.0, 5.0), (2.0, 4.0), (3.0, 4.5)]) {
            (q.wall_s, q.mre_pct) = (w, e);
        }
        let refs: Vec<&Point> = p.iter().collect();
        assert_eq!(on_front(&refs, &|q| q.mre_pct, false), [true, true, false]);
        assert_eq!(on_front(&refs, &|q| q.mre_pct, true), [true, true, true]);
    }

    #[test]
    fn a_study_is_read_by_column_name_with_its_cases_settings() {
        let root = isph_harness::testing::temp("efficiency-read");
        let dir = root.join("reports/s");
        std::fs::create_dir_all(root.join("reports/cases/c1")).unwrap();
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(
            dir.join("results.csv"),
            "case_id,status,wall_s,mre_pct,role,reference,probe,spacing_m,kernel,experiment,x\n\
             c1,complete,2.5,10.5,primary,ref,front_x_m,0.004,cubic,exp1,\n\
             c1,complete,2.5,1,secondary,ref,front_x_m,0.004,cubic,exp1,\n\
             c2,complete,,,primary,ref,front_x_m,0.006,quintic,exp2,\n",
        )
        .unwrap();
        std::fs::write(
            root.join("reports/cases/c1/case.json"),
            r#"{"config": {"scene": {"numerics": {"cfl": 0.3}, "tank": {"length_m": 0.584}}}}"#,
        )
        .unwrap();
        let p = read_study(&root, "s").unwrap();
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].experiment.as_str(), p[0].spacing_m), ("exp1", 0.004));
        assert_eq!((p[0].wall_s, p[0].mre_pct, p[0].cfl), (2.5, 10.5, 0.3));
        assert_eq!(
            (p[0].tolerance, p[0].tank_length_m),
            (DEFAULT_TOLERANCE, 0.584)
        );
        // no case.json: the defaults; empty cells: NaN
        assert_eq!((p[1].cfl, p[1].kernel.as_str()), (DEFAULT_CFL, "quintic"));
        assert!(p[1].wall_s.is_nan() && p[1].tank_length_m.is_nan());
        std::fs::write(dir.join("results.csv"), "case_id,status\n").unwrap();
        let e = read_study(&root, "s").unwrap_err();
        assert!(e.ends_with("no column experiment"), "{e}");
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn the_summary_names_its_studies_solver_or_says_they_differ() {
        use isph_harness::report_status::written_at;
        let root = isph_harness::testing::temp("efficiency-solver");
        let put = |n: &str, h: &str| {
            let dir = root.join("reports").join(n);
            std::fs::create_dir_all(&dir).unwrap();
            let text = format!("# {n}\n\n| solver | isph-solver 0.1.0 (source hash {h}, part of every case id) |\n");
            std::fs::write(dir.join("README.md"), text).unwrap();
        };
        put("a", "0123456789abcdef");
        put("b", "0123456789abcdef");
        let same = solver_line(&root, &["a", "b"]);
        assert_eq!(
            written_at(&same).as_deref(),
            Some("0123456789abcdef"),
            "{same}"
        );
        put("b", "fedcba9876543210");
        let mixed = solver_line(&root, &["a", "b", "missing"]);
        // no single hash: `cargo xtask reports` cannot take it for current
        assert_eq!(written_at(&mixed), None, "{mixed}");
        assert!(mixed.contains("`b` fedcba9876543210") && mixed.contains("`missing` none"));
        let _ = std::fs::remove_dir_all(&root);
    }

    #[test]
    fn round_log_ticks() {
        assert_eq!(log_ticks(0.8, 60.0), vec![1.0, 2.0, 5.0, 10.0, 20.0, 50.0]);
        assert_eq!(log_ticks(8.0, 11.0), vec![8.0, 9.0, 10.0]);
        assert!(log_ticks(0.0, 1.0).is_empty());
        assert_eq!(tick_label(&2.5), "2.5");
        assert_eq!(tick_label(&10.0), "10");
        assert_eq!(tick_label(&2e-7), "2e-7");
    }
}
