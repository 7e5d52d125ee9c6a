//! A case's row: its figures from the repetitions, as CSV and back.

use super::*;
use crate::child::ChildResult;
use crate::stats::{self};
use isph_harness::csv::parse_table;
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

pub(super) fn csv_quote(s: &str) -> String {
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
