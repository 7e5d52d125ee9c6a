//! Watching a run: per-snapshot statistics (spurious velocity, particle
//! disorder, mechanical energy), the energy carried away by particles that
//! leave the tank, and the process's resident memory while it runs.

use isph_solver::{Observer, ParticleKind, Snapshot, StepRecord};

/// Statistics of the fluid at one snapshot.
#[derive(Clone, Debug, Default)]
pub struct SnapStats {
    pub t_s: f64,
    pub fluid: usize,
    /// Largest and mass-weighted RMS fluid speed (m/s).
    pub max_speed: f64,
    pub rms_speed: f64,
    /// Where the fastest fluid particle is (m).
    pub fastest_at: (f64, f64),
    /// Distance from each fluid particle to its nearest fluid neighbour over
    /// dr: mean, standard deviation and minimum (NaN when not computed).
    pub nn_mean: f64,
    pub nn_std: f64,
    pub nn_min: f64,
    /// Mechanical energy of particles removed at the outflow so far (J/m),
    /// each counted with its energy at the last snapshot it was seen in.
    pub removed_energy: f64,
}

/// What the observer keeps of a run.
pub struct Watcher {
    pub dr: f64,
    pub g: f64,
    /// Fluid particle mass (J/m per m^2/s^2): the lattice gives one mass to all.
    pub mass: f64,
    pub disorder: bool,
    pub stats: Vec<SnapStats>,
    /// The last snapshot seen (for the final-state analysis).
    pub last: Option<Snapshot>,
    /// Keep every snapshot in `snapshots` (off by default: memory).
    pub keep: bool,
    pub snapshots: Vec<Snapshot>,
    /// Mechanical energy of each fluid particle at its last snapshot, by id.
    energy_of: Vec<Option<f64>>,
    removed: f64,
    rss_base: Option<f64>,
    pub rss_peak_mb: Option<f64>,
    steps: usize,
}

impl Watcher {
    pub fn new(dr: f64, g: f64, mass: f64, disorder: bool) -> Watcher {
        let rss = rss_mb();
        Watcher {
            dr,
            g,
            mass,
            disorder,
            stats: Vec::new(),
            last: None,
            keep: false,
            snapshots: Vec::new(),
            energy_of: Vec::new(),
            removed: 0.0,
            rss_base: rss,
            rss_peak_mb: rss,
            steps: 0,
        }
    }

    /// Resident memory the run added on top of the process before it (MB).
    pub fn rss_added_mb(&self) -> Option<f64> {
        Some(self.rss_peak_mb? - self.rss_base?)
    }
}

/// Resident set size of this process (MB), from /proc (Linux only).
pub fn rss_mb() -> Option<f64> {
    let text = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = text.lines().find(|l| l.starts_with("VmRSS:"))?;
    let kb: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kb / 1024.0)
}

impl Observer for Watcher {
    fn on_step(&mut self, _record: &StepRecord, _end: f64) {
        self.steps += 1;
        if let (Some(now), Some(peak)) = (rss_mb(), self.rss_peak_mb) {
            self.rss_peak_mb = Some(peak.max(now));
        }
    }

    fn on_snapshot(&mut self, s: &Snapshot) {
        let fluid: Vec<usize> = (0..s.kind.len())
            .filter(|&i| s.kind[i] == ParticleKind::Fluid)
            .collect();
        let max_id = s.id.iter().copied().max().unwrap_or(0) as usize;
        if self.energy_of.len() <= max_id {
            self.energy_of.resize(max_id + 1, None);
        }
        // Particles seen before and gone now have left the tank.
        let mut present = vec![false; self.energy_of.len()];
        for &i in &fluid {
            present[s.id[i] as usize] = true;
        }
        for (id, e) in self.energy_of.iter_mut().enumerate() {
            if !present[id] {
                if let Some(energy) = e.take() {
                    self.removed += energy;
                }
            }
        }
        let (mut max2, mut sum2) = (0.0f64, 0.0);
        let mut fastest_at = (f64::NAN, f64::NAN);
        for &i in &fluid {
            let v2 = s.vx[i] * s.vx[i] + s.vy[i] * s.vy[i];
            if v2 > max2 {
                max2 = v2;
                fastest_at = (s.x[i], s.y[i]);
            }
            sum2 += v2;
            self.energy_of[s.id[i] as usize] =
                Some(0.5 * self.mass * v2 + self.mass * self.g * s.y[i]);
        }
        let n = fluid.len().max(1) as f64;
        let (nn_mean, nn_std, nn_min) = if self.disorder {
            let d = nearest_neighbour(&fluid, &s.x, &s.y, self.dr);
            let m = d.iter().sum::<f64>() / d.len().max(1) as f64;
            let v = d.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / d.len().max(1) as f64;
            let lo = d.iter().copied().fold(f64::INFINITY, f64::min);
            (m / self.dr, v.sqrt() / self.dr, lo / self.dr)
        } else {
            (f64::NAN, f64::NAN, f64::NAN)
        };
        self.stats.push(SnapStats {
            t_s: s.t_s,
            fluid: fluid.len(),
            max_speed: max2.sqrt(),
            rms_speed: (sum2 / n).sqrt(),
            fastest_at,
            nn_mean,
            nn_std,
            nn_min,
            removed_energy: self.removed,
        });
        if self.keep {
            self.snapshots.push(s.clone());
        }
        self.last = Some(s.clone());
    }
}

/// Every pair of listed points in the same or neighbouring cells of a grid
/// of `cell` (so every pair closer than `cell`, and some farther): `f(i, j,
/// squared distance)` for each listed `i` in order and each other `j` near it.
pub fn near_pairs(
    idx: &[usize],
    x: &[f64],
    y: &[f64],
    cell: f64,
    mut f: impl FnMut(usize, usize, f64),
) {
    use std::collections::HashMap;
    let key = |i: usize| ((x[i] / cell).floor() as i64, (y[i] / cell).floor() as i64);
    let mut grid: HashMap<(i64, i64), Vec<usize>> = HashMap::new();
    for &i in idx {
        grid.entry(key(i)).or_default().push(i);
    }
    for &i in idx {
        let (cx, cy) = key(i);
        for dx in -1..=1 {
            for dy in -1..=1 {
                for &j in grid.get(&(cx + dx, cy + dy)).into_iter().flatten() {
                    if j != i {
                        f(i, j, (x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2));
                    }
                }
            }
        }
    }
}

/// Distance from each listed particle to its nearest listed neighbour
/// (searched within 2 dr; particles with none that close are skipped).
pub fn nearest_neighbour(idx: &[usize], x: &[f64], y: &[f64], dr: f64) -> Vec<f64> {
    let cell = 2.0 * dr;
    // Nearest squared distance, by listed position.
    let mut best = vec![f64::INFINITY; x.len()];
    near_pairs(idx, x, y, cell, |i, _, d2| best[i] = best[i].min(d2));
    idx.iter()
        .map(|&i| best[i].sqrt())
        .filter(|d| *d <= cell)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_neighbour_of_a_lattice_is_the_spacing() {
        let dr = 0.01;
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for i in 0..10 {
            for j in 0..10 {
                x.push(i as f64 * dr);
                y.push(j as f64 * dr);
            }
        }
        // Move one particle 0.3 dr towards its right neighbour.
        x[0] += 0.3 * dr;
        let idx: Vec<usize> = (0..100).collect();
        let d = nearest_neighbour(&idx, &x, &y, dr);
        assert_eq!(d.len(), 100);
        let close = d.iter().filter(|v| (*v - dr).abs() < 1e-12).count();
        assert_eq!(close, 99 - 1, "all but the moved one and its neighbour");
        let lo = d.iter().copied().fold(f64::INFINITY, f64::min);
        assert!((lo - 0.7 * dr).abs() < 1e-12, "{lo}");
    }
}
