//! Measures of a snapshot: the main body, the front reference, the
//! snapshot at a time.

use crate::observe::{near_pairs, nearest_neighbour};
use isph_harness::reference::{TimeUnit, ValueUnit, Window};
use isph_solver::{ParticleKind, Scene, Snapshot};
use std::collections::HashMap;
use std::path::Path;

// ---------------------------------------------------------------------------
// Measures.

/// Sizes of the connected groups of the points, largest first; two points
/// are connected when closer than `link` (chains of such pairs form a group).
pub fn connected_sizes(x: &[f64], y: &[f64], link: f64) -> Vec<usize> {
    let n = x.len();
    let mut parent: Vec<usize> = (0..n).collect();
    pub(super) fn root(p: &mut [usize], mut i: usize) -> usize {
        while p[i] != i {
            p[i] = p[p[i]];
            i = p[i];
        }
        i
    }
    let all: Vec<usize> = (0..n).collect();
    let link2 = link * link;
    near_pairs(&all, x, y, link, |i, j, d2| {
        if j > i && d2 < link2 {
            let (a, b) = (root(&mut parent, i), root(&mut parent, j));
            if a != b {
                parent[a.max(b)] = a.min(b);
            }
        }
    });
    let mut size: HashMap<usize, usize> = HashMap::new();
    for i in 0..n {
        *size.entry(root(&mut parent, i)).or_default() += 1;
    }
    let mut v: Vec<usize> = size.into_values().collect();
    v.sort_unstable_by(|a, b| b.cmp(a));
    v
}

/// The fluid of one snapshot: % of the fluid particles outside the main
/// connected body (links shorter than 1.5 dr), the closest fluid pair over
/// dr, and the fluid particles marked free surface.
#[derive(Clone, Copy, Debug)]
pub struct BodyStats {
    pub fluid: usize,
    pub outside_pct: f64,
    pub closest_dr: f64,
    pub free_surface: usize,
}

pub fn body_stats(s: &Snapshot, dr: f64) -> BodyStats {
    let idx: Vec<usize> = (0..s.kind.len())
        .filter(|&i| s.kind[i] == ParticleKind::Fluid)
        .collect();
    let x: Vec<f64> = idx.iter().map(|&i| s.x[i]).collect();
    let y: Vec<f64> = idx.iter().map(|&i| s.y[i]).collect();
    let sizes = connected_sizes(&x, &y, 1.5 * dr);
    let main = sizes.first().copied().unwrap_or(0);
    let nn = nearest_neighbour(&idx, &s.x, &s.y, dr);
    BodyStats {
        fluid: idx.len(),
        outside_pct: if idx.is_empty() {
            f64::NAN
        } else {
            100.0 * (idx.len() - main) as f64 / idx.len() as f64
        },
        closest_dr: nn.iter().copied().fold(f64::INFINITY, f64::min) / dr,
        free_surface: idx.iter().filter(|&&i| s.free_surface[i]).count(),
    }
}

/// A front reference CSV (comment lines `#`, header `T,Z`; T in
/// sqrt(L/2g), Z in L) as (t s, x m) for `scene`, keeping the points short
/// of the right wall, as the convergence study's window does, less the
/// points fixed by the initial condition (the studies' rule).
pub fn read_front_reference(path: &Path, scene: &Scene) -> Result<Vec<(f64, f64)>, String> {
    let (tt, zz) = isph_harness::reference::RefTable::load(path)
        .and_then(|t| t.series("T", "Z"))
        .map_err(|e| e.to_string())?;
    let (time, value) = (TimeUnit::SqrtLOver2g, ValueUnit::L);
    let window = Window {
        below_right_wall: true,
        ..Window::default()
    };
    Ok(tt
        .iter()
        .zip(&zz)
        .filter(|(t, z)| window.scores(**t, **z, time, value, scene))
        .map(|(t, z)| (t / time.factor(scene), z * scene.column.width_m))
        .collect())
}

pub use isph_harness::metrics::mre_pct_of_points as mre_pct;

/// The snapshot written for time `t`: the first at or after it, at most
/// 5 ms after (a run that lands writes it at t exactly; one that
/// interpolates its samples, `numerics.sampling = "interpolate"`, at the
/// first step past t, a fraction of a millisecond later here).
pub(super) fn snapshot_at(snaps: &[Snapshot], t: f64) -> Option<&Snapshot> {
    snaps
        .iter()
        .filter(|s| s.t_s >= t - 1e-6 && s.t_s <= t + 5e-3)
        .min_by(|a, b| a.t_s.total_cmp(&b.t_s))
}
