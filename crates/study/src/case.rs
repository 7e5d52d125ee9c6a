//! A case: one scene (after overrides), spacing, kernel and end time, with a
//! stable id hashed from its canonical configuration and the solver version.

use crate::error::{StudyError, StudyErrors};
use crate::spec::{scene_from_table, set_dotted, Study};
use isph_solver::{KernelKind, Scene, SOLVER_VERSION};
use serde::Serialize;

#[derive(Clone, Debug, PartialEq)]
pub struct Case {
    pub id: String,
    /// Index into `Study::experiments`.
    pub experiment: usize,
    pub experiment_key: String,
    /// Sweep values applied, "key=value" joined by ", " ("" without sweeps).
    pub variant: String,
    pub overrides: Vec<(String, toml::Value)>,
    pub scene: Scene,
    pub spacing_m: f64,
    pub kernel: KernelKind,
    pub end_time_s: f64,
    /// The canonical JSON the id is hashed from.
    pub config_json: String,
}

/// Hash of the source the linked solver was compiled from
/// (`isph_solver::source`).
pub fn solver_source_hash() -> &'static str {
    isph_solver::source::source_hash_hex()
}

#[derive(Serialize)]
struct CaseKey<'a> {
    solver_version: &'a str,
    solver_source: &'a str,
    scene: &'a Scene,
    spacing_m: f64,
    kernel: KernelKind,
    end_time_s: f64,
}

pub use isph_harness::hash::fnv1a64;

impl Case {
    pub fn new(
        experiment: usize,
        experiment_key: &str,
        overrides: Vec<(String, toml::Value)>,
        mut scene: Scene,
        spacing_m: f64,
        kernel: KernelKind,
        end_time_s: f64,
    ) -> Case {
        scene.end_time_s = end_time_s;
        let key = CaseKey {
            solver_version: SOLVER_VERSION,
            solver_source: solver_source_hash(),
            scene: &scene,
            spacing_m,
            kernel,
            end_time_s,
        };
        let config_json = serde_json::to_string(&key).expect("a scene serialises");
        let id = format!(
            "{}-{}-{}-{:016x}",
            scene.name,
            kernel.name(),
            (spacing_m * 1e4).round() as i64,
            fnv1a64(config_json.as_bytes())
        );
        let variant = overrides
            .iter()
            .map(|(k, v)| format!("{k}={v}"))
            .collect::<Vec<_>>()
            .join(", ");
        Case {
            id,
            experiment,
            experiment_key: experiment_key.to_string(),
            variant,
            overrides,
            scene,
            spacing_m,
            kernel,
            end_time_s,
            config_json,
        }
    }

    pub fn label(&self) -> String {
        let mut s = format!(
            "{} {} dr={}",
            self.experiment_key,
            self.kernel.name(),
            self.spacing_m
        );
        if !self.variant.is_empty() {
            s.push_str(&format!(" [{}]", self.variant));
        }
        s
    }
}

/// Cartesian product of the sweeps: every combination of values.
pub fn sweep_combinations(
    sweeps: &[(String, Vec<toml::Value>)],
) -> Vec<Vec<(String, toml::Value)>> {
    let mut out: Vec<Vec<(String, toml::Value)>> = vec![Vec::new()];
    for (key, values) in sweeps {
        let mut next = Vec::new();
        for combo in &out {
            for v in values {
                let mut c = combo.clone();
                c.push((key.clone(), v.clone()));
                next.push(c);
            }
        }
        out = next;
    }
    out
}

/// Every case of a study (quick: the quick spacings only), checked against
/// the solver's own scene and spacing rules before anything runs.
pub fn plan(study: &Study, quick: bool) -> Result<Vec<Case>, StudyErrors> {
    let mut cases = Vec::new();
    let mut errs = Vec::new();
    for (ei, exp) in study.experiments.iter().enumerate() {
        let spacings = if quick {
            exp.quick_spacings_m
                .as_ref()
                .unwrap_or(&study.quick_spacings_m)
        } else {
            exp.spacings_m.as_ref().unwrap_or(&study.spacings_m)
        };
        for combo in sweep_combinations(&study.sweeps) {
            let mut table = exp.base.clone();
            for (k, v) in &combo {
                set_dotted(&mut table, k, v.clone()).expect("checked when the study was read");
            }
            let mut scene = match scene_from_table(&table) {
                Ok(s) => s,
                Err(m) => {
                    errs.push(
                        StudyError::new(&study.file, m).field(format!("experiment {}", exp.key)),
                    );
                    continue;
                }
            };
            let auto = exp.end_time_s.or(study.end_time_s) == Some(crate::spec::EndTime::Auto);
            let Some(end) = exp.end_time_s(study, &scene) else {
                errs.push(
                    StudyError::new(
                        &study.file,
                        format!("experiment '{}': end_time_s = \"auto\" needs a scored reference with points in its window; allowed: a time in seconds, or add a reference", exp.key),
                    )
                    .field("end_time_s"),
                );
                continue;
            };
            if auto {
                // A run cut at its last reference point skips the scene's
                // later snapshots, which are pictures, not scores.
                scene.snapshots.times_s.retain(|t| *t <= end);
            }
            let mut all: Vec<(String, toml::Value)> = exp.fixed_overrides.clone();
            all.extend(combo.iter().cloned());
            for &kernel in &study.kernels {
                for &dr in spacings {
                    if let Err(e) = scene.validate_spacing(dr) {
                        errs.push(
                            StudyError::new(
                                &study.file,
                                format!(
                                    "experiment '{}', scene {}: {}",
                                    exp.key, exp.display_scene, e.message
                                ),
                            )
                            .field(if quick {
                                "quick_spacings_m"
                            } else {
                                "spacings_m"
                            }),
                        );
                        continue;
                    }
                    if scene.snapshots.times_s.iter().any(|t| *t > end)
                        || scene.probes.sample_interval_s > end
                    {
                        errs.push(
                            StudyError::new(
                                &study.file,
                                format!("experiment '{}': end time {end} s is before a snapshot time or the sample interval", exp.key),
                            )
                            .field("end_time_s"),
                        );
                        continue;
                    }
                    cases.push(Case::new(
                        ei,
                        &exp.key,
                        all.clone(),
                        scene.clone(),
                        dr,
                        kernel,
                        end,
                    ));
                }
            }
        }
    }
    errs.dedup();
    if errs.is_empty() {
        Ok(cases)
    } else {
        Err(StudyErrors(errs))
    }
}

/// Parse "K/N" (1 <= K <= N).
pub fn parse_shard(s: &str) -> Result<(usize, usize), String> {
    let bad = || format!("--shard '{s}': expected K/N with 1 <= K <= N, e.g. 1/2");
    let (k, n) = s.split_once('/').ok_or_else(bad)?;
    let k: usize = k.trim().parse().map_err(|_| bad())?;
    let n: usize = n.trim().parse().map_err(|_| bad())?;
    if n == 0 || k == 0 || k > n {
        return Err(bad());
    }
    Ok((k, n))
}

/// The cases of shard K of N: every N-th case in plan order, from the K-th.
pub fn shard(cases: &[Case], k: usize, n: usize) -> Vec<Case> {
    cases
        .iter()
        .enumerate()
        .filter(|(i, _)| i % n == k - 1)
        .map(|(_, c)| c.clone())
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_partition_the_cases() {
        assert_eq!(parse_shard("2/3"), Ok((2, 3)));
        assert!(parse_shard("0/3").is_err());
        assert!(parse_shard("4/3").is_err());
        assert!(parse_shard("x").is_err());
    }

    #[test]
    fn sweep_product() {
        let s = vec![
            (
                "a".to_string(),
                vec![toml::Value::Integer(1), toml::Value::Integer(2)],
            ),
            (
                "b".to_string(),
                vec![
                    toml::Value::Float(0.5),
                    toml::Value::Float(0.25),
                    toml::Value::Float(1.0),
                ],
            ),
        ];
        let c = sweep_combinations(&s);
        assert_eq!(c.len(), 6);
        assert_eq!(c[0][0].0, "a");
        assert_eq!(c[5][1].1, toml::Value::Float(1.0));
        assert_eq!(sweep_combinations(&[]).len(), 1);
    }
}
