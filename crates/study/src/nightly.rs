//! `cargo xtask nightly`: the full study's results against error thresholds
//! kept in `studies/nightly_thresholds.toml`, and every row against the
//! committed `results.csv` (the runs are deterministic: a change beyond the
//! stated tolerance fails until the committed report is regenerated on
//! purpose; the thresholds stay the outer bound).

use crate::analysis::ResultRow;
use crate::error::{line_of, StudyError};
use serde::Deserialize;
use std::path::Path;

#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Thresholds {
    /// Study the thresholds apply to.
    pub study: String,
    /// Cases allowed to fail or fault.
    #[serde(default)]
    pub max_failed_cases: usize,
    /// The committed results every row is compared with (relative to the
    /// repository), e.g. "reports/convergence/results.csv"; none: no
    /// comparison.
    #[serde(default)]
    pub compare_with: Option<String>,
    /// Largest change of a row's MRE or NRMSE from the committed value, in
    /// percentage points.
    #[serde(default = "d_tolerance")]
    pub tolerance_points: f64,
    #[serde(rename = "check", default)]
    pub checks: Vec<Check>,
}

fn d_tolerance() -> f64 {
    0.2
}

/// Rows matched by every given selector must stay below the limits.
#[derive(Clone, Debug, Deserialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct Check {
    pub name: String,
    pub experiment: String,
    pub probe: String,
    pub reference: String,
    pub kernel: Option<String>,
    pub spacing_m: Option<f64>,
    pub max_mre_pct: Option<f64>,
    pub max_nrmse_pct: Option<f64>,
    /// Fewest reference points a matched row must use.
    pub min_points: Option<usize>,
}

impl Thresholds {
    pub fn load(path: &Path) -> Result<Thresholds, StudyError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| StudyError::new(path, format!("cannot read: {e}")))?;
        let t: Thresholds = toml::from_str(&text).map_err(|e| {
            StudyError::new(path, e.message().trim().to_string())
                .with_line(e.span().map(|s| line_of(&text, s.start)))
        })?;
        for (k, c) in t.checks.iter().enumerate() {
            if c.max_mre_pct.is_none() && c.max_nrmse_pct.is_none() && c.min_points.is_none() {
                return Err(StudyError::new(
                    path,
                    format!(
                        "check '{}' sets no limit; allowed: max_mre_pct, max_nrmse_pct, min_points",
                        c.name
                    ),
                )
                .field(format!("check[{k}]")));
            }
        }
        Ok(t)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct CheckLine {
    pub name: String,
    pub rows: usize,
    pub worst_mre: f64,
    pub worst_nrmse: f64,
    pub min_points: usize,
    pub limits: String,
    pub pass: bool,
    pub why: String,
}

fn worst(vals: impl Iterator<Item = f64>) -> f64 {
    // A missing value (NaN) is the worst of all.
    vals.fold(f64::NEG_INFINITY, |a, v| {
        if v.is_nan() || a.is_nan() {
            f64::NAN
        } else {
            a.max(v)
        }
    })
}

pub fn evaluate(t: &Thresholds, rows: &[ResultRow]) -> Vec<CheckLine> {
    let mut out = Vec::new();
    let failed: std::collections::BTreeSet<&str> = rows
        .iter()
        .filter(|r| r.status != "complete")
        .map(|r| r.case_id.as_str())
        .collect();
    out.push(CheckLine {
        name: "failed or faulted cases".into(),
        rows: failed.len(),
        worst_mre: f64::NAN,
        worst_nrmse: f64::NAN,
        min_points: 0,
        limits: format!("<= {}", t.max_failed_cases),
        pass: failed.len() <= t.max_failed_cases,
        why: failed.iter().copied().collect::<Vec<_>>().join(", "),
    });
    for c in &t.checks {
        let m: Vec<&ResultRow> = rows
            .iter()
            .filter(|r| {
                r.experiment == c.experiment
                    && r.probe == c.probe
                    && r.reference == c.reference
                    && c.kernel.as_ref().is_none_or(|k| &r.kernel == k)
                    && c.spacing_m.is_none_or(|d| (r.spacing_m - d).abs() < 1e-12)
            })
            .collect();
        let wm = worst(m.iter().map(|r| r.mre_pct));
        let wn = worst(m.iter().map(|r| r.nrmse_pct));
        let mp = m.iter().map(|r| r.n_points).min().unwrap_or(0);
        let mut why = Vec::new();
        if m.is_empty() {
            why.push("no result row matches (study changed?)".to_string());
        }
        if let Some(lim) = c.max_mre_pct {
            if wm.is_nan() || wm > lim {
                why.push(format!("MRE {wm:.2} % > {lim}"));
            }
        }
        if let Some(lim) = c.max_nrmse_pct {
            if wn.is_nan() || wn > lim {
                why.push(format!("NRMSE {wn:.2} % > {lim}"));
            }
        }
        if let Some(lim) = c.min_points {
            if mp < lim {
                why.push(format!("{mp} points < {lim}"));
            }
        }
        let mut limits = Vec::new();
        if let Some(l) = c.max_mre_pct {
            limits.push(format!("MRE <= {l}"));
        }
        if let Some(l) = c.max_nrmse_pct {
            limits.push(format!("NRMSE <= {l}"));
        }
        if let Some(l) = c.min_points {
            limits.push(format!("points >= {l}"));
        }
        out.push(CheckLine {
            name: c.name.clone(),
            rows: m.len(),
            worst_mre: wm,
            worst_nrmse: wn,
            min_points: mp,
            limits: limits.join(", "),
            pass: why.is_empty(),
            why: why.join("; "),
        });
    }
    out
}

/// The committed values of one row: (mre_pct, nrmse_pct), keyed by
/// experiment, variant, kernel, spacing, probe and reference.
pub type Committed = std::collections::BTreeMap<String, (f64, f64)>;

fn row_key(
    experiment: &str,
    variant: &str,
    kernel: &str,
    dr: f64,
    probe: &str,
    reference: &str,
) -> String {
    format!("{experiment} {variant} {kernel} {dr} {probe} {reference}")
}

/// The rows of a results.csv as written by the study, by key.
pub fn read_committed(text: &str) -> Result<Committed, String> {
    let (header, rows) = isph_harness::csv::parse_table(text)?;
    let col = |n: &str| {
        header
            .iter()
            .position(|h| h == n)
            .ok_or(format!("no column {n}"))
    };
    let c = [
        col("experiment")?,
        col("variant")?,
        col("kernel")?,
        col("spacing_m")?,
        col("probe")?,
        col("reference")?,
        col("mre_pct")?,
        col("nrmse_pct")?,
    ];
    let num = |s: &str| s.parse::<f64>().unwrap_or(f64::NAN);
    Ok(rows
        .iter()
        .map(|r| {
            (
                row_key(
                    &r[c[0]],
                    &r[c[1]],
                    &r[c[2]],
                    num(&r[c[3]]),
                    &r[c[4]],
                    &r[c[5]],
                ),
                (num(&r[c[6]]), num(&r[c[7]])),
            )
        })
        .collect())
}

/// Every row against the committed one: a check line that fails if a row's
/// MRE or NRMSE moved by more than `tol` points (a value that appeared or
/// disappeared counts as moved), or if a row is new or gone.
pub fn compare(committed: &Committed, rows: &[ResultRow], tol: f64, file: &str) -> CheckLine {
    let moved = |a: f64, b: f64| match (a.is_nan(), b.is_nan()) {
        (true, true) => false,
        (false, false) => (a - b).abs() > tol,
        _ => true,
    };
    let mut why = Vec::new();
    let mut seen = std::collections::BTreeSet::new();
    let (mut worst_mre, mut worst_nrmse) = (0.0f64, 0.0f64);
    for r in rows {
        let key = row_key(
            &r.experiment,
            &r.variant,
            &r.kernel,
            r.spacing_m,
            &r.probe,
            &r.reference,
        );
        match committed.get(&key) {
            None => why.push(format!("{key}: not in {file}")),
            Some(&(m, n)) => {
                if (r.mre_pct - m).is_finite() {
                    worst_mre = worst_mre.max((r.mre_pct - m).abs());
                }
                if (r.nrmse_pct - n).is_finite() {
                    worst_nrmse = worst_nrmse.max((r.nrmse_pct - n).abs());
                }
                if moved(r.mre_pct, m) || moved(r.nrmse_pct, n) {
                    why.push(format!(
                        "{key}: MRE {:.2} (committed {m:.2}), NRMSE {:.2} (committed {n:.2})",
                        r.mre_pct, r.nrmse_pct
                    ));
                }
            }
        }
        seen.insert(key);
    }
    for key in committed.keys().filter(|k| !seen.contains(*k)) {
        why.push(format!("{key}: in {file}, not computed"));
    }
    let n_why = why.len();
    if n_why > 5 {
        why.truncate(5);
        why.push(format!("and {} more", n_why - 5));
    }
    CheckLine {
        name: format!("every row against {file}"),
        rows: rows.len(),
        worst_mre,
        worst_nrmse,
        min_points: 0,
        limits: format!("change <= {tol} points"),
        pass: n_why == 0,
        why: why.join("; "),
    }
}

/// A plain-text table of the checks.
pub fn render(lines: &[CheckLine]) -> String {
    let f = |v: f64| isph_harness::format::fixed(v, 2);
    let mut rows = vec![[
        "check".to_string(),
        "rows".into(),
        "worst MRE %".into(),
        "worst NRMSE %".into(),
        "limits".into(),
        "result".into(),
    ]];
    for l in lines {
        rows.push([
            l.name.clone(),
            l.rows.to_string(),
            f(l.worst_mre),
            f(l.worst_nrmse),
            l.limits.clone(),
            if l.pass {
                "ok".into()
            } else {
                format!("REGRESSION: {}", l.why)
            },
        ]);
    }
    let mut w = [0usize; 6];
    for r in &rows {
        for (k, c) in r.iter().enumerate() {
            w[k] = w[k].max(c.chars().count());
        }
    }
    let mut s = String::new();
    for (i, r) in rows.iter().enumerate() {
        let cells: Vec<String> = r
            .iter()
            .enumerate()
            .map(|(k, c)| format!("{c:<width$}", width = w[k]))
            .collect();
        s.push_str(cells.join(" | ").trim_end());
        s.push('\n');
        if i == 0 {
            s.push_str(
                &w.iter()
                    .map(|n| "-".repeat(*n))
                    .collect::<Vec<_>>()
                    .join("-+-"),
            );
            s.push('\n');
        }
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_are_compared_with_the_committed_results() {
        let csv = "experiment,variant,kernel,spacing_m,probe,reference,mre_pct,nrmse_pct\n\
                   exp1,\"\",cubic,0.003,front_x_m,ko,11.0,12.0\n\
                   exp1,\"\",cubic,0.006,front_x_m,ko,,\n";
        let committed = read_committed(csv).unwrap();
        assert_eq!(committed.len(), 2);
        let mut a = row("cubic", 0.003, 11.1, "complete");
        a.nrmse_pct = 12.0;
        let mut b = row("cubic", 0.006, f64::NAN, "complete");
        b.nrmse_pct = f64::NAN;
        let ok = compare(&committed, &[a.clone(), b.clone()], 0.2, "results.csv");
        assert!(ok.pass, "{ok:?}");
        // 11.0 -> 11.3: more than 0.2 points
        a.mre_pct = 11.3;
        let bad = compare(&committed, &[a.clone(), b.clone()], 0.2, "results.csv");
        assert!(!bad.pass && bad.why.contains("committed 11.00"), "{bad:?}");
        // a value that appears, a row that is gone
        a.mre_pct = 11.0;
        b.mre_pct = 5.0;
        assert!(!compare(&committed, &[a.clone(), b], 0.2, "r").pass);
        let gone = compare(&committed, &[a], 0.2, "r");
        assert!(!gone.pass && gone.why.contains("not computed"), "{gone:?}");
        // the committed full report reads, every row with a key of its own
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let text = std::fs::read_to_string(root.join("reports/convergence/results.csv")).unwrap();
        let n_lines = text.lines().count() - 1;
        let rows = read_committed(&text).unwrap();
        assert_eq!(rows.len(), n_lines);
        assert!(rows.keys().any(|k| k.contains("numerics.scheme=\"paper\"")));
    }

    fn row(kernel: &str, dr: f64, mre: f64, status: &str) -> ResultRow {
        ResultRow {
            experiment: "exp1".into(),
            scene: "s".into(),
            variant: String::new(),
            kernel: kernel.into(),
            spacing_m: dr,
            probe: "front_x_m".into(),
            reference: "ko".into(),
            reference_file: String::new(),
            role: "primary".into(),
            mre_pct: mre,
            nrmse_pct: mre,
            n_points: 9,
            model_max: 1.0,
            wall_s: 1.0,
            particles: 1,
            steps: 1,
            ppe_iters_mean: 1.0,
            t_reached_s: 1.0,
            status: status.into(),
            case_id: format!("{kernel}{dr}"),
            pressure: None,
        }
    }

    fn thresholds(text: &str) -> Thresholds {
        toml::from_str(text).unwrap()
    }

    #[test]
    fn a_regression_fails_and_names_itself() {
        let t = thresholds(
            "study = \"x\"\n[[check]]\nname = \"front cubic\"\nexperiment = \"exp1\"\nprobe = \"front_x_m\"\nreference = \"ko\"\nkernel = \"cubic\"\nmax_mre_pct = 20.0\n",
        );
        let rows = vec![
            row("cubic", 0.006, 15.0, "complete"),
            row("cubic", 0.008, 25.0, "complete"),
            row("beta", 0.006, 99.0, "complete"),
        ];
        let lines = evaluate(&t, &rows);
        assert_eq!(lines.len(), 2);
        assert!(lines[0].pass);
        assert!(!lines[1].pass);
        assert_eq!(lines[1].rows, 2, "beta is not selected");
        assert_eq!(lines[1].worst_mre, 25.0);
        let table = render(&lines);
        assert!(table.contains("REGRESSION: MRE 25.00 % > 20"), "{table}");
        let ok = evaluate(&t, &rows[..1]);
        assert!(ok.iter().all(|l| l.pass));
    }

    #[test]
    fn missing_values_failed_cases_and_empty_matches_fail() {
        let t = thresholds(
            "study = \"x\"\n[[check]]\nname = \"c\"\nexperiment = \"exp1\"\nprobe = \"front_x_m\"\nreference = \"ko\"\nmax_mre_pct = 50.0\n[[check]]\nname = \"none\"\nexperiment = \"exp9\"\nprobe = \"front_x_m\"\nreference = \"ko\"\nmax_mre_pct = 50.0\n",
        );
        let rows = vec![row("cubic", 0.006, f64::NAN, "failed: boom")];
        let lines = evaluate(&t, &rows);
        assert!(!lines[0].pass, "one failed case > 0 allowed");
        assert!(!lines[1].pass, "NaN is a regression");
        assert!(!lines[2].pass);
        assert!(lines[2].why.contains("no result row"));
    }

    #[test]
    fn the_shipped_thresholds_match_the_shipped_study() {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("../..");
        let t = Thresholds::load(&root.join("studies/nightly_thresholds.toml")).unwrap();
        let study = crate::load_study(&root, &t.study).unwrap();
        assert!(!t.checks.is_empty());
        for c in &t.checks {
            let exp = study.experiments.iter().find(|e| e.key == c.experiment);
            let exp =
                exp.unwrap_or_else(|| panic!("check '{}': no experiment {}", c.name, c.experiment));
            let probe = exp
                .probes
                .iter()
                .find(|p| p.name == c.probe)
                .unwrap_or_else(|| panic!("check '{}': no probe", c.name));
            assert!(
                probe.scored().any(|r| r.name == c.reference),
                "check '{}': no scored reference {}",
                c.name,
                c.reference
            );
            if let Some(k) = &c.kernel {
                assert!(
                    study.kernels.iter().any(|x| x.name() == k),
                    "check '{}'",
                    c.name
                );
            }
            if let Some(d) = c.spacing_m {
                assert!(study.spacings_m.contains(&d), "check '{}'", c.name);
            }
        }
    }

    #[test]
    fn a_check_without_limits_is_rejected_with_its_name() {
        let dir = std::env::temp_dir().join(format!("isph-nightly-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p = dir.join("t.toml");
        std::fs::write(&p, "study = \"x\"\n[[check]]\nname = \"empty\"\nexperiment = \"e\"\nprobe = \"p\"\nreference = \"r\"\n").unwrap();
        let e = Thresholds::load(&p).unwrap_err();
        assert!(e.message.contains("'empty' sets no limit"), "{e}");
        std::fs::write(&p, "study = \"x\"\nbogus = 1\n").unwrap();
        let e = Thresholds::load(&p).unwrap_err();
        assert_eq!(e.line, Some(2), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
