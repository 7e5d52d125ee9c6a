//! The results table as a polars DataFrame, written as CSV and Parquet.

use crate::analysis::ResultRow;
use crate::pressure::PressureMeasures;
use polars::prelude::*;
use polars_io::csv::write::CsvWriter;
use polars_io::parquet::write::ParquetWriter;
use polars_io::SerWriter;
use std::path::Path;

fn opt(v: f64) -> Option<f64> {
    v.is_finite().then_some(v)
}

/// One row per (experiment, variant, kernel, spacing_m, probe, reference).
pub fn results_frame(rows: &[ResultRow]) -> PolarsResult<DataFrame> {
    let s = |name: &str, f: &dyn Fn(&ResultRow) -> String| {
        Column::new(name.into(), rows.iter().map(f).collect::<Vec<String>>())
    };
    let f = |name: &str, g: &dyn Fn(&ResultRow) -> f64| {
        Column::new(
            name.into(),
            rows.iter().map(|r| opt(g(r))).collect::<Vec<Option<f64>>>(),
        )
    };
    let u = |name: &str, g: &dyn Fn(&ResultRow) -> usize| {
        Column::new(
            name.into(),
            rows.iter().map(|r| g(r) as u64).collect::<Vec<u64>>(),
        )
    };
    DataFrame::new_infer_height(vec![
        s("experiment", &|r| r.experiment.clone()),
        s("scene", &|r| r.scene.clone()),
        s("variant", &|r| r.variant.clone()),
        s("kernel", &|r| r.kernel.clone()),
        f("spacing_m", &|r| r.spacing_m),
        s("probe", &|r| r.probe.clone()),
        s("reference", &|r| r.reference.clone()),
        s("reference_file", &|r| r.reference_file.clone()),
        s("role", &|r| r.role.clone()),
        f("mre_pct", &|r| r.mre_pct),
        f("nrmse_pct", &|r| r.nrmse_pct),
        u("n_points", &|r| r.n_points),
        f("model_max", &|r| r.model_max),
        f("wall_s", &|r| r.wall_s),
        u("particles", &|r| r.particles),
        u("steps", &|r| r.steps),
        f("ppe_iters_mean", &|r| r.ppe_iters_mean),
        f("t_reached_s", &|r| r.t_reached_s),
        s("status", &|r| r.status.clone()),
        s("case_id", &|r| r.case_id.clone()),
        f("p_arrival", &|r| pm(r, false).arrival_t),
        f("p_peak_raw", &|r| pm(r, false).peak_raw),
        f("p_peak_raw_t", &|r| pm(r, false).peak_raw_t),
        f("p_peak_filtered", &|r| pm(r, false).peak_filtered),
        f("p_peak_filtered_t", &|r| pm(r, false).peak_filtered_t),
        f("p_plateau_mean", &|r| pm(r, false).plateau_mean),
        f("p_noise_rms", &|r| pm(r, false).noise_rms),
        f("ref_p_arrival", &|r| pm(r, true).arrival_t),
        f("ref_p_peak_raw", &|r| pm(r, true).peak_raw),
        f("ref_p_peak_raw_t", &|r| pm(r, true).peak_raw_t),
        f("ref_p_peak_filtered", &|r| pm(r, true).peak_filtered),
        f("ref_p_peak_filtered_t", &|r| pm(r, true).peak_filtered_t),
        f("ref_p_plateau_mean", &|r| pm(r, true).plateau_mean),
        f("ref_p_noise_rms", &|r| pm(r, true).noise_rms),
    ])
}

/// The pressure measures of a row (the model's, or the reference's); NaN
/// (an empty cell) on a row that is not scored against a pressure reference.
fn pm(r: &ResultRow, reference: bool) -> PressureMeasures {
    match &r.pressure {
        Some((ours, theirs)) => {
            if reference {
                *theirs
            } else {
                *ours
            }
        }
        None => PressureMeasures {
            arrival_t: f64::NAN,
            peak_raw: f64::NAN,
            peak_raw_t: f64::NAN,
            peak_filtered: f64::NAN,
            peak_filtered_t: f64::NAN,
            plateau_mean: f64::NAN,
            noise_rms: f64::NAN,
        },
    }
}

/// results.csv and results.parquet, each encoded in memory and written
/// atomically (isph-io: `<file>.tmp`, fsync, rename; the temporary file is
/// removed on failure, and the error names the file).
pub fn write_results(df: &mut DataFrame, dir: &Path) -> Result<(), Box<dyn std::error::Error>> {
    let mut csv = Vec::new();
    CsvWriter::new(&mut csv).finish(df)?;
    isph_io::write_atomic(&dir.join("results.csv"), &csv)?;
    let mut pq = Vec::new();
    ParquetWriter::new(&mut pq).finish(df)?;
    isph_io::write_atomic(&dir.join("results.parquet"), &pq)?;
    Ok(())
}

/// Mean, min and max error over spacings per (experiment, probe, reference,
/// kernel): the kernels' overall ranking, sorted by experiment, probe,
/// reference and mean MRE. Eager (polars' `lazy` feature costs a minute of
/// every clean build and nothing else here needs it).
pub fn kernel_ranking(df: &DataFrame) -> PolarsResult<DataFrame> {
    let text = |name: &str| -> PolarsResult<Vec<Option<String>>> {
        let c = df.column(name)?.str()?;
        Ok((0..c.len()).map(|i| c.get(i).map(str::to_string)).collect())
    };
    let (experiment, probe, reference, kernel, role) = (
        text("experiment")?,
        text("probe")?,
        text("reference")?,
        text("kernel")?,
        text("role")?,
    );
    let mre = df.column("mre_pct")?.f64()?;
    let mre: Vec<Option<f64>> = (0..mre.len()).map(|i| mre.get(i)).collect();
    type Key = (String, String, String, String);
    let mut groups: std::collections::BTreeMap<Key, Vec<f64>> = Default::default();
    for i in 0..df.height() {
        let (Some(m), Some(r)) = (mre[i], role[i].as_deref()) else {
            continue;
        };
        if r == "none" {
            continue;
        }
        let key = |v: &[Option<String>]| v[i].clone().unwrap_or_default();
        groups
            .entry((key(&experiment), key(&probe), key(&reference), key(&kernel)))
            .or_default()
            .push(m);
    }
    let mut out: Vec<(Key, f64, f64, f64, u32)> = groups
        .into_iter()
        .map(|(k, v)| {
            let mean = v.iter().sum::<f64>() / v.len() as f64;
            let min = v.iter().copied().fold(f64::INFINITY, f64::min);
            let max = v.iter().copied().fold(f64::NEG_INFINITY, f64::max);
            (k, mean, min, max, v.len() as u32)
        })
        .collect();
    out.sort_by(|a, b| {
        (&a.0 .0, &a.0 .1, &a.0 .2)
            .cmp(&(&b.0 .0, &b.0 .1, &b.0 .2))
            .then(a.1.total_cmp(&b.1))
    });
    let s = |name: &str, f: fn(&Key) -> &String| {
        Column::new(
            name.into(),
            out.iter().map(|r| f(&r.0).clone()).collect::<Vec<String>>(),
        )
    };
    let f = |name: &str, g: fn(&(Key, f64, f64, f64, u32)) -> f64| {
        Column::new(name.into(), out.iter().map(g).collect::<Vec<f64>>())
    };
    DataFrame::new_infer_height(vec![
        s("experiment", |k| &k.0),
        s("probe", |k| &k.1),
        s("reference", |k| &k.2),
        s("kernel", |k| &k.3),
        f("mre_mean", |r| r.1),
        f("mre_min", |r| r.2),
        f("mre_max", |r| r.3),
        Column::new(
            "spacings".into(),
            out.iter().map(|r| r.4).collect::<Vec<u32>>(),
        ),
    ])
}

/// A DataFrame as a Markdown table (floats with two decimals).
pub fn to_markdown(df: &DataFrame) -> PolarsResult<String> {
    let cols = df.columns();
    let mut s = String::from("|");
    for c in cols {
        s.push_str(&format!(" {} |", c.name()));
    }
    s.push_str("\n|");
    s.push_str(&"---|".repeat(cols.len()));
    s.push('\n');
    for i in 0..df.height() {
        s.push('|');
        for c in cols {
            let cell = match c.get(i)? {
                AnyValue::Float64(v) => format!("{v:.2}"),
                AnyValue::Null => "–".to_string(),
                other => other.str_value().to_string(),
            };
            s.push_str(&format!(" {cell} |"));
        }
        s.push('\n');
    }
    Ok(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use polars_io::parquet::read::ParquetReader;
    use polars_io::SerReader;

    fn row(kernel: &str, dr: f64, mre: f64) -> ResultRow {
        ResultRow {
            experiment: "exp1".into(),
            scene: "s".into(),
            variant: String::new(),
            kernel: kernel.into(),
            spacing_m: dr,
            probe: "front_x_m".into(),
            reference: "ko".into(),
            reference_file: "ref.csv".into(),
            role: "primary".into(),
            mre_pct: mre,
            nrmse_pct: mre * 1.5,
            n_points: 9,
            model_max: 0.5,
            wall_s: 1.0,
            particles: 100,
            steps: 10,
            ppe_iters_mean: 20.0,
            t_reached_s: 1.0,
            status: "complete".into(),
            case_id: format!("{kernel}-{dr}"),
            pressure: None,
        }
    }

    #[test]
    fn frame_round_trips_through_csv_and_parquet() {
        let rows = vec![
            row("cubic", 0.006, 10.0),
            row("cubic", 0.008, 14.0),
            row("beta", 0.006, f64::NAN),
        ];
        let mut df = results_frame(&rows).unwrap();
        assert_eq!(df.height(), 3);
        let dir = std::env::temp_dir().join(format!("isph-study-results-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        write_results(&mut df, &dir).unwrap();
        let text = std::fs::read_to_string(dir.join("results.csv")).unwrap();
        let header = text.lines().next().unwrap();
        for c in [
            "mre_pct",
            "nrmse_pct",
            "n_points",
            "wall_s",
            "particles",
            "steps",
            "ppe_iters_mean",
            "case_id",
        ] {
            assert!(
                header.split(',').any(|h| h == c),
                "{c} missing from {header}"
            );
        }
        assert_eq!(text.lines().count(), 4);
        let back = ParquetReader::new(std::fs::File::open(dir.join("results.parquet")).unwrap())
            .finish()
            .unwrap();
        assert_eq!(back.height(), 3);
        assert_eq!(back.column("mre_pct").unwrap().null_count(), 1);
        let rank = kernel_ranking(&df).unwrap();
        // beta has no finite MRE: only cubic remains, mean of 10 and 14
        assert_eq!(rank.height(), 1);
        let mean = rank
            .column("mre_mean")
            .unwrap()
            .f64()
            .unwrap()
            .get(0)
            .unwrap();
        assert!((mean - 12.0).abs() < 1e-12);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn pressure_measures_are_columns_empty_on_other_rows() {
        let m = |a: f64| PressureMeasures {
            arrival_t: a,
            peak_raw: 2.0,
            peak_raw_t: a + 0.02,
            peak_filtered: 1.5,
            peak_filtered_t: a + 0.05,
            plateau_mean: 0.6,
            noise_rms: 0.1,
        };
        let mut p = row("cubic", 0.006, f64::NAN);
        p.pressure = Some((m(2.3), m(2.43)));
        let rows = vec![row("cubic", 0.006, 10.0), p];
        let df = results_frame(&rows).unwrap();
        let get = |c: &str| df.column(c).unwrap().f64().unwrap().clone();
        assert_eq!(
            get("p_arrival").get(0),
            None,
            "a front row has no pressure measures"
        );
        assert_eq!(get("p_arrival").get(1), Some(2.3));
        assert_eq!(get("ref_p_arrival").get(1), Some(2.43));
        assert!((get("p_peak_filtered_t").get(1).unwrap() - 2.35).abs() < 1e-12);
        assert_eq!(get("ref_p_noise_rms").get(1), Some(0.1));
        assert_eq!(
            get("mre_pct").get(1),
            None,
            "the MRE of a pressure row is empty"
        );
    }
}
