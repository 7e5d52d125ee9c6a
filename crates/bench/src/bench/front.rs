//! The front error of a bench run against its reference.

use super::*;
use crate::child::ChildResult;
use crate::stats::{self};
use isph_harness::reference::RefTable;
use std::path::Path;
/// The reference front inside its valid window (before the front reaches
/// the right wall), less the points fixed by the initial condition (the
/// studies' rule), in its own units, with the factors that take the
/// model's seconds and metres to them.
pub(super) struct WindowedReference {
    /// Reference time = t_s * time_factor.
    pub(super) time_factor: f64,
    /// Reference value = x_m * value_factor.
    pub(super) value_factor: f64,
    pub(super) t: Vec<f64>,
    pub(super) v: Vec<f64>,
}

/// The (time, value) columns of a reference CSV.
pub(super) fn read_reference(
    root: &Path,
    refr: &FrontReference,
) -> Result<(Vec<f64>, Vec<f64>), String> {
    RefTable::load(&root.join(&refr.file))
        .and_then(|t| t.series(&refr.time_column, &refr.value_column))
        .map_err(|e| e.to_string())
}

pub(super) fn windowed_reference(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
) -> Result<WindowedReference, String> {
    let refr = &case.reference;
    let (rt, rv) = read_reference(root, refr)?;
    let time_factor = refr.time_unit.factor(scene);
    let value_factor = refr.value_unit.factor(scene);
    let (t, v) = rt
        .iter()
        .zip(&rv)
        .filter(|(t, v)| {
            refr.window
                .scores(**t, **v, refr.time_unit, refr.value_unit, scene)
        })
        .map(|(t, v)| (*t, *v))
        .unzip();
    Ok(WindowedReference {
        time_factor,
        value_factor,
        t,
        v,
    })
}

/// The front error (docs/method.md eq. 20) of one run against a case's
/// reference, inside the reference's valid window.
pub fn front_mre(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
    r: &ChildResult,
) -> Result<(f64, usize), String> {
    let w = windowed_reference(root, case, scene)?;
    Ok(score_front(&w, &r.t_s, &r.front_x_m))
}

/// The MRE % of a model front (s, m) against a windowed reference, and the
/// number of reference points it was scored over.
pub(super) fn score_front(w: &WindowedReference, t_s: &[f64], front_x_m: &[f64]) -> (f64, usize) {
    let (mt, mv): (Vec<f64>, Vec<f64>) = t_s
        .iter()
        .zip(front_x_m)
        .filter(|(t, v)| t.is_finite() && v.is_finite())
        .map(|(t, v)| (t * w.time_factor, v * w.value_factor))
        .unzip();
    stats::mre_pct(&mt, &mv, &w.t, &w.v)
}

/// The end of the last reference window, as `end_time_s = "auto"` of a
/// study resolves it: the last reference point short of the right wall, in
/// simulated seconds, plus one probe sample interval.
pub fn auto_end_time_s(
    root: &Path,
    case: &BenchCase,
    scene: &isph_solver::Scene,
) -> Result<f64, String> {
    let w = windowed_reference(root, case, scene)?;
    let last =
        w.t.iter()
            .map(|t| t / w.time_factor)
            .fold(f64::NAN, f64::max);
    if !last.is_finite() {
        return Err(format!(
            "{}: no reference point short of the right wall",
            case.reference.file
        ));
    }
    Ok((last - scene.numerics.time_shift_s + scene.probes.sample_interval_s).min(scene.end_time_s))
}
