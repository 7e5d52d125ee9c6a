//! The fixed cases of `studies/bench.toml`.

use super::*;
use isph_harness::case_file::{CaseFile, RawReference};
use isph_harness::error::InputError;
use isph_solver::KernelKind;
use std::path::Path;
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
pub(super) struct BenchFile {
    #[serde(default)]
    #[allow(dead_code)]
    description: String,
    presets: Vec<String>,
    #[serde(rename = "experiment")]
    experiments: Vec<BenchExperiment>,
}

#[derive(serde::Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct BenchExperiment {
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

pub(super) fn parse_cases(
    cf: &CaseFile,
    text: &str,
    quick: bool,
) -> Result<Vec<BenchCase>, InputError> {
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
