//! reports/<study>/README.md and its figures. `write_report` lists the
//! sections in order; each is a function of its file: `setup` (the
//! introduction, set-up, machine, unfinished cases, references), `tables`
//! (the paper-layout tables), `convergence`, `figures`. The prose is in
//! `text.toml` beside this file, and sentences about one study's paper in
//! that study file's `[report]` table: a new study's report needs no Rust.

mod convergence;
mod figures;
mod pressure_section;
mod setup;
mod tables;

use convergence::*;
use figures::*;
use setup::*;
pub use setup::{machine_facts, machine_table};
use tables::*;

use crate::analysis::{self, ErrorConvergence, ResultRow, SelfConvergence};
use crate::case::Case;
use crate::convergence::in_asymptotic_range;
use crate::plots::{self, color, Line, Marker, Panel, Points};
use crate::runner::{CaseResult, Outcome};
use crate::spec::{Experiment, ProbeSpec, Reference, Role, Study};
use crate::store::{self, CaseData};
use isph_harness::table::Table;
use isph_solver::KernelKind;
use polars::prelude::DataFrame;
use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

pub struct ReportInput<'a> {
    pub study: &'a Study,
    pub quick: bool,
    pub cases: &'a [Case],
    pub data: &'a BTreeMap<String, CaseData>,
    pub failures: &'a BTreeMap<String, String>,
    pub rows: &'a [ResultRow],
    pub frame: &'a DataFrame,
    pub results: &'a [CaseResult],
    pub invocation_wall_s: f64,
    pub shard: Option<(usize, usize)>,
    /// Cases run at once.
    pub jobs: usize,
}

pub(super) use isph_harness::format::fixed_unsigned_zero as f;

/// [`f`] of a value that may be missing.
pub(super) fn fo(v: Option<f64>, prec: usize) -> String {
    v.map_or(isph_harness::format::NO_VALUE.into(), |v| f(v, prec))
}

pub(super) fn kernel_key(k: KernelKind) -> String {
    format!("{}_spline", k.name())
}

pub(super) struct Ctx<'a> {
    pub(super) input: &'a ReportInput<'a>,
    pub(super) paper: serde_json::Value,
    pub(super) spacings: Vec<f64>,
    pub(super) out_dir: PathBuf,
}

/// The result row of one case's probe against one reference.
pub(super) fn find_row<'a>(
    rows: &'a [ResultRow],
    exp: &str,
    (variant, kernel, dr): (&str, KernelKind, f64),
    probe: &str,
    reference: &str,
) -> Option<&'a ResultRow> {
    rows.iter().find(|r| {
        r.experiment == exp
            && r.variant == variant
            && r.kernel == kernel.name()
            && (r.spacing_m - dr).abs() < 1e-12
            && r.probe == probe
            && r.reference == reference
    })
}

/// The planned case of an experiment, variant, kernel and spacing.
pub(super) fn find_case<'a>(
    cases: &'a [Case],
    exp_index: usize,
    (variant, kernel, dr): (&str, KernelKind, f64),
) -> Option<&'a Case> {
    cases.iter().find(|c| {
        c.experiment == exp_index
            && c.variant == variant
            && c.kernel == kernel
            && (c.spacing_m - dr).abs() < 1e-12
    })
}

impl<'a> Ctx<'a> {
    pub(super) fn row(
        &self,
        exp: &str,
        variant: &str,
        kernel: KernelKind,
        dr: f64,
        probe: &str,
        reference: &str,
    ) -> Option<&'a ResultRow> {
        find_row(
            self.input.rows,
            exp,
            (variant, kernel, dr),
            probe,
            reference,
        )
    }
    pub(super) fn case(
        &self,
        exp_index: usize,
        variant: &str,
        kernel: KernelKind,
        dr: f64,
    ) -> Option<&'a Case> {
        find_case(self.input.cases, exp_index, (variant, kernel, dr))
    }
    pub(super) fn data(&self, case: Option<&Case>) -> Option<&'a CaseData> {
        case.and_then(|c| self.input.data.get(&c.id))
    }
    pub(super) fn variants(&self) -> Vec<String> {
        let mut v: Vec<String> = self.input.cases.iter().map(|c| c.variant.clone()).collect();
        v.sort();
        v.dedup();
        v
    }
}

/// A variant's label in a table cell ("default" for none).
pub(super) fn variant_label(v: &str) -> String {
    if v.is_empty() {
        "default".into()
    } else {
        format!("`{v}`")
    }
}

/// A variant as a part of a figure's file name, by what it sets (e.g.
/// `numerics.scheme="stabilised"` -> "_scheme-stabilised"; "" for none):
/// a reader of the folder sees which figure is which.
pub fn variant_file_tag(v: &str) -> String {
    let mut tag = String::new();
    for part in v.split(", ").filter(|p| !p.is_empty()) {
        let (key, value) = part.split_once('=').unwrap_or((part, ""));
        let key = key.strip_prefix("numerics.").unwrap_or(key);
        tag.push('_');
        for c in format!("{key}-{value}").chars() {
            match c {
                'a'..='z' | 'A'..='Z' | '0'..='9' | '.' | '-' => tag.push(c.to_ascii_lowercase()),
                '"' | '\'' | ' ' => {}
                _ => tag.push('-'),
            }
        }
    }
    tag
}

/// " (variant)" after an experiment's key, or nothing.
pub(super) fn variant_suffix(v: &str) -> String {
    if v.is_empty() {
        String::new()
    } else {
        format!(" ({v})")
    }
}

/// The report's prose (`text.toml`), by key.
fn texts() -> &'static BTreeMap<String, String> {
    static TEXT: std::sync::OnceLock<BTreeMap<String, String>> = std::sync::OnceLock::new();
    TEXT.get_or_init(|| toml::from_str(include_str!("text.toml")).expect("report/text.toml parses"))
}

/// The text `key` of `text.toml` with each `{name}` replaced by its value.
pub(super) fn text(key: &str, values: &[(&str, String)]) -> String {
    let mut s = texts()
        .get(key)
        .unwrap_or_else(|| panic!("report/text.toml has no `{key}`"))
        .clone();
    for (name, v) in values {
        s = s.replace(&format!("{{{name}}}"), v);
    }
    s
}

/// A text of the study file's `[report]` table with each `{paper:a.b}`
/// replaced by that value of the paper's tables (numbers as written there).
pub(super) fn study_text(ctx: &Ctx, key: &str) -> Option<String> {
    let mut s = ctx.input.study.report_text.get(key)?.clone();
    while let Some(a) = s.find("{paper:") {
        let Some(len) = s[a..].find('}') else { break };
        let path = &s[a + 7..a + len];
        let v = path
            .split('.')
            .try_fold(&ctx.paper, |v, k| v.get(k))
            .map(|v| match v {
                serde_json::Value::String(t) => t.clone(),
                other => other.to_string(),
            })
            .unwrap_or_else(|| "?".into());
        s.replace_range(a..a + len + 1, &v);
    }
    Some(s)
}

/// The scoring rule for reference points fixed by the initial condition.
pub fn initial_condition_rule() -> String {
    text("initial_condition_rule", &[])
}

pub fn write_report(
    input: &ReportInput,
    out_dir: &Path,
) -> Result<PathBuf, Box<dyn std::error::Error>> {
    let study = input.study;
    let paper: serde_json::Value = match &study.paper_tables {
        Some(p) => serde_json::from_str(&std::fs::read_to_string(p)?)?,
        None => serde_json::Value::Null,
    };
    let mut spacings: Vec<f64> = input.cases.iter().map(|c| c.spacing_m).collect();
    spacings.sort_by(f64::total_cmp);
    spacings.dedup();
    let ctx = Ctx {
        input,
        paper,
        spacings,
        out_dir: out_dir.to_path_buf(),
    };
    let kt = table_kernel(study);
    let mut md = String::new();
    intro(&ctx, &mut md);
    set_up(&ctx, &mut md);
    unfinished(&ctx, &mut md);
    for variant in ctx.variants() {
        if !variant.is_empty() {
            let _ = writeln!(md, "# Variant: {variant}\n");
        }
        tables(&ctx, &variant, &mut md, kt);
    }
    let ec = analysis::error_convergences(input.rows);
    let sc = analysis::self_convergences(study, input.cases, input.data);
    convergence_section(&ctx, &mut md, &ec, &sc);
    sampling_section(&ctx, &mut md);
    pressure_section::section(input, &figures_dir(out_dir)?, &mut md)?;
    all_figures(&ctx, &mut md)?;
    kernel_ranking(&ctx, &mut md);
    references(&ctx, &mut md);
    reproduce(&ctx, &mut md);

    let path = out_dir.join("README.md");
    isph_io::write_atomic(&path, md.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn figure_files_are_named_by_what_their_variant_sets() {
        assert_eq!(variant_file_tag(""), "");
        assert_eq!(
            variant_file_tag("numerics.scheme=\"stabilised\""),
            "_scheme-stabilised"
        );
        assert_eq!(
            variant_file_tag("numerics.sampling=\"land\", numerics.scheme=\"stabilised\""),
            "_sampling-land_scheme-stabilised"
        );
        assert_eq!(
            variant_file_tag("fluid.density=998.2"),
            "_fluid.density-998.2"
        );
    }
}
