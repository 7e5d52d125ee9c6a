//! A case's row: its figures from the repetitions, as CSV and back.

use super::*;
use crate::child::ChildResult;
use crate::stats::{self};
use isph_harness::csv::parse_table;
/// The figures of one case (a row of bench.csv): the struct, its CSV line
/// and its reading back, from one list of fields (each a column of the same
/// name, written and read by [`Cell`]).
macro_rules! case_row {
    ($($(#[$doc:meta])* $field:ident: $ty:ty,)*) => {
        /// The figures of one case (a row of bench.csv).
        #[derive(Clone, Debug, PartialEq)]
        pub struct CaseRow {
            $($(#[$doc])* pub $field: $ty,)*
        }

        /// The columns of bench.csv, in order.
        pub const COLUMNS: &[&str] = &[$(stringify!($field)),*];

        impl CaseRow {
            pub fn csv_line(&self) -> String {
                [$(self.$field.to_cell()),*].join(",")
            }

            /// A row from its cells by column name (a missing column reads
            /// as an empty cell).
            fn from_cells<'a>(cell: impl Fn(&str) -> Option<&'a str>) -> CaseRow {
                CaseRow {
                    $($field: Cell::from_cell(cell(stringify!($field))),)*
                }
            }
        }
    };
}

case_row! {
    case: String,
    experiment: String,
    kernel: String,
    spacing_m: f64,
    end_time_s: f64,
    t_reached_s: f64,
    repetitions: usize,
    particles: usize,
    fluid_particles: usize,
    steps: usize,
    wall_median_s: f64,
    wall_min_s: f64,
    wall_max_s: f64,
    process_median_s: f64,
    us_per_particle_step: f64,
    ppe_iters_per_step: f64,
    ppe_unconverged_steps: usize,
    share_neighbours: f64,
    share_density: f64,
    share_assembly: f64,
    share_solve: f64,
    share_rest: f64,
    peak_rss_mb: f64,
    front_mre_pct: f64,
    front_mre_points: usize,
    threads: usize,
    /// Every repetition gave the same front series, bit for bit.
    reproducible: bool,
    /// "complete" or the fault.
    status: String,
    /// The CPU model the case ran on: wall times are compared only
    /// between rows of the same one.
    cpu: String,
}

/// A value in a cell of bench.csv: written, and read back (an empty or
/// unreadable cell is NaN, 0, false or empty).
trait Cell {
    fn to_cell(&self) -> String;
    fn from_cell(cell: Option<&str>) -> Self;
}

impl Cell for f64 {
    fn to_cell(&self) -> String {
        if self.is_finite() {
            format!("{self}")
        } else {
            String::new()
        }
    }
    fn from_cell(cell: Option<&str>) -> f64 {
        cell.and_then(|c| c.parse().ok()).unwrap_or(f64::NAN)
    }
}

impl Cell for usize {
    fn to_cell(&self) -> String {
        self.to_string()
    }
    fn from_cell(cell: Option<&str>) -> usize {
        cell.and_then(|c| c.parse().ok()).unwrap_or(0)
    }
}

impl Cell for bool {
    fn to_cell(&self) -> String {
        self.to_string()
    }
    fn from_cell(cell: Option<&str>) -> bool {
        cell == Some("true")
    }
}

impl Cell for String {
    fn to_cell(&self) -> String {
        if self.contains([',', '"', '\n']) {
            format!("\"{}\"", self.replace('"', "\"\"").replace('\n', " "))
        } else {
            self.clone()
        }
    }
    fn from_cell(cell: Option<&str>) -> String {
        cell.unwrap_or_default().to_string()
    }
}

pub fn rows_csv(rows: &[CaseRow]) -> String {
    let mut s = COLUMNS.join(",");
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
    for name in ["case", "wall_median_s", "front_mre_pct"] {
        col(name).ok_or(format!("no column {name}"))?;
    }
    Ok(rows
        .iter()
        .map(|r| CaseRow::from_cells(|name| col(name).and_then(|i| r.get(i)).map(String::as_str)))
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
        peak_rss_mb: crate::child::peak_mb(runs),
        front_mre_pct: mre.0,
        front_mre_points: mre.1,
        threads: s0.threads,
        reproducible,
        status,
        cpu: cpu_model(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_go_to_csv_and_back_unchanged() {
        // the header bench.csv has always had
        let header = "case,experiment,kernel,spacing_m,end_time_s,t_reached_s,repetitions,particles,fluid_particles,steps,wall_median_s,wall_min_s,wall_max_s,process_median_s,us_per_particle_step,ppe_iters_per_step,ppe_unconverged_steps,share_neighbours,share_density,share_assembly,share_solve,share_rest,peak_rss_mb,front_mre_pct,front_mre_points,threads,reproducible,status,cpu";
        assert_eq!(COLUMNS.join(","), header);
        let line = "exp1-cubic-0.008,exp1,cubic,0.008,1,1,3,1131,666,1685,7.38,7.3,7.5,8.25,3.872,10,0,0.118,0.38,0.127,0.161,0.214,10.3,9.68,8,2,true,\"fault: a, \"\"b\"\"\",AMD EPYC";
        let text = format!("{header}\n{line}\n");
        let rows = parse_rows(&text).unwrap();
        assert_eq!(rows_csv(&rows), text);
        let r = &rows[0];
        assert_eq!(
            (r.steps, r.front_mre_points, r.reproducible),
            (1685, 8, true)
        );
        assert_eq!(
            (r.wall_median_s, r.status.as_str()),
            (7.38, "fault: a, \"b\"")
        );
        // an older file: missing columns read as empty, a NaN is written empty
        let old = parse_rows("case,wall_median_s,front_mre_pct\na,2.5,\n").unwrap();
        assert!(old[0].front_mre_pct.is_nan() && old[0].cpu.is_empty() && old[0].steps == 0);
        assert!(old[0].csv_line().starts_with("a,,,,,,0,0,0,0,2.5,,"));
        assert_eq!(
            parse_rows("case,wall_median_s\na,1\n").unwrap_err(),
            "no column front_mre_pct"
        );
    }
}
