//! Cell linked list (paper Fig. 1): square cells, particles counting-sorted
//! by cell so that each cell's particles are contiguous, and a search of the
//! cells around each particle. Cells are half the search radius, so the
//! search covers 5 x 5 cells, (5/2)^2 = 6.25 r^2 of candidates against
//! 9 r^2 for 3 x 3 cells of side r. Lists are built with a skin around the
//! kernel support so that one search serves both positions of a step.

use crate::team::Team;

/// A neighbour pair as seen from particle i, at the current positions: what
/// the step's sums need, precomputed once (32 bytes; the pair lists are the
/// step's largest arrays, read by four loops).
#[derive(Clone, Copy, Debug, Default)]
pub struct Pair {
    pub j: u32,
    /// W_ij, in the record's padding (f32: the shift's tensile term and its
    /// peak-slope test read it instead of recomputing r and the kernel).
    pub w: f32,
    /// grad_i W_ij.
    pub gx: f64,
    pub gy: f64,
    /// F_ij = (r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2), the kernel factor of
    /// the Laplacians (paper eq. 7 and 8).
    pub lap: f64,
}

// The pair lists are the step's largest arrays: W rides in the padding.
const _: () = assert!(std::mem::size_of::<Pair>() == 32);

/// A periodic box [0, lx) x [0, ly): separations are taken to the nearest
/// image (both sides at least twice the search radius).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Period {
    pub lx: f64,
    pub ly: f64,
}

impl Period {
    /// The separation (dx, dy) of the nearest images.
    #[inline(always)]
    pub fn nearest(&self, dx: f64, dy: f64) -> (f64, f64) {
        (
            dx - self.lx * (dx / self.lx).round(),
            dy - self.ly * (dy / self.ly).round(),
        )
    }
}

/// Separation x_i - x_j (nearest image when periodic).
#[inline(always)]
pub fn separation(period: Option<Period>, dx: f64, dy: f64) -> (f64, f64) {
    match period {
        None => (dx, dy),
        Some(p) => p.nearest(dx, dy),
    }
}

/// Guard cells on each side of the grid: the search reaches two cells out.
const GUARD: isize = 2;

/// The cell grid of one step.
#[derive(Default)]
pub struct CellGrid {
    pub cell_size: f64,
    pub x0: f64,
    pub y0: f64,
    pub nx: usize,
    pub ny: usize,
    /// Particles of cell c are sorted indices cell_start[c] .. cell_start[c+1].
    pub cell_start: Vec<u32>,
    cell_of: Vec<u32>,
    fill: Vec<u32>,
}

impl CellGrid {
    #[inline(always)]
    fn cell_coords(&self, x: f64, y: f64) -> (usize, usize) {
        // Two guard cells on each side keep the 5 x 5 search inside the grid.
        let cx = ((x - self.x0) / self.cell_size).floor() as isize;
        let cy = ((y - self.y0) / self.cell_size).floor() as isize;
        (
            cx.clamp(GUARD, self.nx as isize - 1 - GUARD) as usize,
            cy.clamp(GUARD, self.ny as isize - 1 - GUARD) as usize,
        )
    }

    /// Lay the grid for searches within `radius` over the points and compute
    /// the cell-sort order (`order[new] = old`), stable so that equal cells
    /// keep index order.
    pub fn sort(&mut self, team: &Team, x: &[f64], y: &[f64], radius: f64, order: &mut Vec<u32>) {
        let n = x.len();
        let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for i in 0..n {
            xmin = xmin.min(x[i]);
            xmax = xmax.max(x[i]);
            ymin = ymin.min(y[i]);
            ymax = ymax.max(y[i]);
        }
        if n == 0 {
            (xmin, xmax, ymin, ymax) = (0.0, 0.0, 0.0, 0.0);
        }
        // A hair wider than half the search radius, so that rounding in the
        // cell index can never put a neighbour three cells away.
        let cell_size = 0.5 * radius * (1.0 + 1e-9);
        self.cell_size = cell_size;
        let guard = GUARD as f64;
        self.x0 = xmin - guard * cell_size;
        self.y0 = ymin - guard * cell_size;
        self.nx = ((xmax - xmin) / cell_size).floor() as usize + 1 + 2 * GUARD as usize;
        self.ny = ((ymax - ymin) / cell_size).floor() as usize + 1 + 2 * GUARD as usize;
        let ncells = self.nx * self.ny;
        self.cell_of.resize(n, 0);
        let cells: &mut Vec<u32> = &mut self.cell_of;
        let grid = (self.x0, self.y0, self.nx, self.ny, cell_size);
        team.for_each_mut(cells, 1024, |i, c| {
            let g = CellGrid {
                x0: grid.0,
                y0: grid.1,
                nx: grid.2,
                ny: grid.3,
                cell_size: grid.4,
                ..Default::default()
            };
            let (cx, cy) = g.cell_coords(x[i], y[i]);
            *c = (cy * g.nx + cx) as u32;
        });
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        for &c in self.cell_of.iter() {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        order.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start);
        for (i, &c) in self.cell_of.iter().enumerate() {
            order[self.fill[c as usize] as usize] = i as u32;
            self.fill[c as usize] += 1;
        }
    }

    /// Candidate neighbours within `radius` (excluding the point itself), in
    /// increasing index order, of every point i with `wanted(i)` (the others
    /// get an empty list). Points must already be sorted by `sort`'s order,
    /// made for a radius at least this one.
    pub fn search(
        &self,
        team: &Team,
        x: &[f64],
        y: &[f64],
        radius: f64,
        wanted: impl Fn(usize) -> bool + Sync,
        lists: &mut Vec<Vec<u32>>,
    ) {
        let n = x.len();
        lists.resize_with(n, Vec::new);
        assert!(
            radius <= 2.0 * self.cell_size,
            "the grid was laid for a smaller radius"
        );
        let r2 = radius * radius;
        team.for_each_mut(lists, 256, |i, list| {
            list.clear();
            if !wanted(i) {
                return;
            }
            let (cx, cy) = self.cell_coords(x[i], y[i]);
            for ry in cy - 2..=cy + 2 {
                let row = ry * self.nx;
                let start = self.cell_start[row + cx - 2] as usize;
                let end = self.cell_start[row + cx + 3] as usize;
                for j in start..end {
                    if j == i {
                        continue;
                    }
                    let dx = x[i] - x[j];
                    let dy = y[i] - y[j];
                    if dx * dx + dy * dy < r2 {
                        list.push(j as u32);
                    }
                }
            }
        });
    }
}

impl CellGrid {
    /// `sort` for a periodic box: whole cells tile [0, lx) x [0, ly) (each a
    /// hair over half the search radius or more, at least 5 each way), and
    /// positions are taken modulo the box.
    pub fn sort_periodic(
        &mut self,
        team: &Team,
        x: &[f64],
        y: &[f64],
        radius: f64,
        period: Period,
        order: &mut Vec<u32>,
    ) {
        let n = x.len();
        let nx = ((period.lx / (0.5 * radius * (1.0 + 1e-9))).floor() as usize).max(1);
        let ny = ((period.ly / (0.5 * radius * (1.0 + 1e-9))).floor() as usize).max(1);
        assert!(
            nx >= 5 && ny >= 5,
            "a periodic box must span at least 2.5 search radii each way"
        );
        self.cell_size = (period.lx / nx as f64).min(period.ly / ny as f64);
        (self.x0, self.y0, self.nx, self.ny) = (0.0, 0.0, nx, ny);
        let ncells = nx * ny;
        self.cell_of.resize(n, 0);
        let (cw, ch) = (period.lx / nx as f64, period.ly / ny as f64);
        team.for_each_mut(&mut self.cell_of, 1024, |i, c| {
            let cx = ((x[i].rem_euclid(period.lx) / cw) as usize).min(nx - 1);
            let cy = ((y[i].rem_euclid(period.ly) / ch) as usize).min(ny - 1);
            *c = (cy * nx + cx) as u32;
        });
        self.cell_start.clear();
        self.cell_start.resize(ncells + 1, 0);
        for &c in self.cell_of.iter() {
            self.cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncells {
            self.cell_start[c + 1] += self.cell_start[c];
        }
        order.resize(n, 0);
        self.fill.clear();
        self.fill.extend_from_slice(&self.cell_start);
        for (i, &c) in self.cell_of.iter().enumerate() {
            order[self.fill[c as usize] as usize] = i as u32;
            self.fill[c as usize] += 1;
        }
    }

    /// `search` across the seams of a periodic box (nearest images), after
    /// `sort_periodic`; lists in increasing index order.
    #[allow(clippy::too_many_arguments)]
    pub fn search_periodic(
        &self,
        team: &Team,
        x: &[f64],
        y: &[f64],
        radius: f64,
        period: Period,
        wanted: impl Fn(usize) -> bool + Sync,
        lists: &mut Vec<Vec<u32>>,
    ) {
        let n = x.len();
        lists.resize_with(n, Vec::new);
        let (nx, ny) = (self.nx, self.ny);
        let (cw, ch) = (period.lx / nx as f64, period.ly / ny as f64);
        assert!(
            2.0 * cw.min(ch) >= radius,
            "the grid was laid for a smaller radius"
        );
        let r2 = radius * radius;
        team.for_each_mut(lists, 256, |i, list| {
            list.clear();
            if !wanted(i) {
                return;
            }
            let cx = ((x[i].rem_euclid(period.lx) / cw) as usize).min(nx - 1);
            let cy = ((y[i].rem_euclid(period.ly) / ch) as usize).min(ny - 1);
            for oy in 0..5 {
                let ry = (cy + ny + oy - 2) % ny;
                for ox in 0..5 {
                    let c = ry * nx + (cx + nx + ox - 2) % nx;
                    let (start, end) =
                        (self.cell_start[c] as usize, self.cell_start[c + 1] as usize);
                    for j in start..end {
                        if j == i {
                            continue;
                        }
                        let (dx, dy) = period.nearest(x[i] - x[j], y[i] - y[j]);
                        if dx * dx + dy * dy < r2 {
                            list.push(j as u32);
                        }
                    }
                }
            }
            list.sort_unstable();
        });
    }
}

/// Recompute the pairs of every candidate at the current positions, keeping
/// those inside the support, and the summation density (paper eq. 10) of
/// every particle in the same pass: rho_i = m_i W(0) + sum_j m_j W_ij.
#[allow(clippy::too_many_arguments)]
pub fn pairs_and_density<K: crate::kernel::Kernel>(
    team: &Team,
    x: &[f64],
    y: &[f64],
    h: f64,
    eta2: f64,
    mass: &[f64],
    candidates: &[Vec<u32>],
    period: Option<Period>,
    pairs: &mut Vec<Vec<Pair>>,
    rho: &mut [f64],
) {
    let n = x.len();
    pairs.resize_with(n, Vec::new);
    let support = K::SUPPORT * h;
    let s2 = support * support;
    let w0 = K::w(0.0, h);
    let (inv_h, alpha) = (1.0 / h, K::alpha(h));
    team.for_each_mut2(pairs, rho, 256, |i, out, rho_i| {
        out.clear();
        let mut density = mass[i] * w0;
        for &j in &candidates[i] {
            let (dx, dy) = separation(period, x[i] - x[j as usize], y[i] - y[j as usize]);
            let r2 = dx * dx + dy * dy;
            if r2 < s2 {
                let r = r2.sqrt();
                let (w, f) = if r > 0.0 {
                    K::w_and_gradient_factor(r, inv_h, alpha)
                } else {
                    (w0, 0.0)
                };
                density += mass[j as usize] * w;
                out.push(Pair {
                    j,
                    w: w as f32,
                    gx: f * dx,
                    gy: f * dy,
                    lap: r2 * f / (r2 + eta2),
                });
            }
        }
        *rho_i = density;
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Deterministic pseudo-random numbers (SplitMix64), no extra crates.
    fn rng(seed: &mut u64) -> f64 {
        *seed = seed.wrapping_add(0x9E3779B97F4A7C15);
        let mut z = *seed;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58476D1CE4E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D049BB133111EB);
        ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64
    }

    fn check_against_brute_force(x: &[f64], y: &[f64], radius: f64, cell: f64) {
        let mut grid = CellGrid::default();
        let mut order = Vec::new();
        let team = Team::new(2);
        grid.sort(&team, x, y, cell, &mut order);
        let xs: Vec<f64> = order.iter().map(|&o| x[o as usize]).collect();
        let ys: Vec<f64> = order.iter().map(|&o| y[o as usize]).collect();
        // Sorted: cells non-decreasing along the new order.
        let mut lists = Vec::new();
        grid.search(&team, &xs, &ys, radius, |i| i % 7 != 3, &mut lists);
        for i in 0..xs.len() {
            // Points that are not wanted get no list.
            let mut brute: Vec<u32> = (0..xs.len())
                .filter(|&j| {
                    i % 7 != 3
                        && j != i
                        && (xs[i] - xs[j]).powi(2) + (ys[i] - ys[j]).powi(2) < radius * radius
                })
                .map(|j| j as u32)
                .collect();
            brute.sort_unstable();
            let mut got = lists[i].clone();
            got.sort_unstable();
            assert_eq!(got, brute, "particle {i} at ({}, {})", xs[i], ys[i]);
        }
    }

    #[test]
    fn equals_brute_force_on_random_points() {
        let mut seed = 7;
        for trial in 0..5 {
            let n = 400 + 100 * trial;
            let x: Vec<f64> = (0..n).map(|_| rng(&mut seed) * 0.3 - 0.05).collect();
            let y: Vec<f64> = (0..n).map(|_| rng(&mut seed) * 0.2).collect();
            let radius = 0.0096;
            check_against_brute_force(&x, &y, radius, radius);
            check_against_brute_force(&x, &y, radius, radius * 1.25);
        }
    }

    #[test]
    fn equals_brute_force_with_points_on_cell_borders() {
        // A lattice whose spacing divides the cell size: many points lie
        // exactly on cell borders and at exactly the search radius.
        let cell = 0.01;
        let mut x = Vec::new();
        let mut y = Vec::new();
        for j in 0..30 {
            for i in 0..30 {
                x.push(i as f64 * 0.005);
                y.push(j as f64 * 0.005);
            }
        }
        check_against_brute_force(&x, &y, cell, cell);
        check_against_brute_force(&x, &y, 0.0099999999, cell);
        check_against_brute_force(&x, &y, 0.015, 0.015);
    }

    /// Across the seams of a periodic box the search finds exactly the pairs
    /// an ordinary search finds on the 3 x 3 tiling of the box (the centre
    /// tile's particles, neighbours mapped back to their originals), and
    /// the nearest-image separations are the tiled ones.
    #[test]
    fn periodic_search_equals_the_tiled_lattice() {
        let mut seed = 11;
        let period = Period { lx: 0.16, ly: 0.12 };
        let team = Team::new(2);
        for (n, radius) in [(300, 0.03), (500, 0.0301), (200, 0.047)] {
            let x: Vec<f64> = (0..n).map(|_| rng(&mut seed) * period.lx).collect();
            let y: Vec<f64> = (0..n).map(|_| rng(&mut seed) * period.ly).collect();
            let mut grid = CellGrid::default();
            let mut order = Vec::new();
            grid.sort_periodic(&team, &x, &y, radius, period, &mut order);
            let xs: Vec<f64> = order.iter().map(|&o| x[o as usize]).collect();
            let ys: Vec<f64> = order.iter().map(|&o| y[o as usize]).collect();
            let mut lists = Vec::new();
            grid.search_periodic(&team, &xs, &ys, radius, period, |_| true, &mut lists);
            // The tiling: copy k of particle i at (xs + a lx, ys + b ly).
            let (mut tx, mut ty, mut orig) = (Vec::new(), Vec::new(), Vec::new());
            for a in -1..=1 {
                for b in -1..=1 {
                    for i in 0..n {
                        tx.push(xs[i] + a as f64 * period.lx);
                        ty.push(ys[i] + b as f64 * period.ly);
                        orig.push(i);
                    }
                }
            }
            let centre = 4 * n; // (a, b) = (0, 0)
            let mut tgrid = CellGrid::default();
            let mut torder = Vec::new();
            tgrid.sort(&team, &tx, &ty, radius, &mut torder);
            let txs: Vec<f64> = torder.iter().map(|&o| tx[o as usize]).collect();
            let tys: Vec<f64> = torder.iter().map(|&o| ty[o as usize]).collect();
            let mut tlists = Vec::new();
            tgrid.search(&team, &txs, &tys, radius, |_| true, &mut tlists);
            let mut pairs = 0;
            for (k, &o) in torder.iter().enumerate() {
                let o = o as usize;
                if !(centre..centre + n).contains(&o) {
                    continue;
                }
                let i = orig[o];
                let mut want: Vec<u32> = tlists[k]
                    .iter()
                    .map(|&t| orig[torder[t as usize] as usize] as u32)
                    .collect();
                want.sort_unstable();
                assert_eq!(lists[i], want, "particle {i} at ({}, {})", xs[i], ys[i]);
                for &t in &tlists[k] {
                    let j = orig[torder[t as usize] as usize];
                    let (dx, dy) = period.nearest(xs[i] - xs[j], ys[i] - ys[j]);
                    assert!((dx - (txs[k] - txs[t as usize])).abs() < 1e-12);
                    assert!((dy - (tys[k] - tys[t as usize])).abs() < 1e-12);
                }
                pairs += lists[i].len();
            }
            assert!(pairs > 5 * n, "{pairs} pairs");
        }
    }

    #[test]
    fn sort_groups_cells_contiguously() {
        let mut seed = 3;
        let x: Vec<f64> = (0..1000).map(|_| rng(&mut seed)).collect();
        let y: Vec<f64> = (0..1000).map(|_| rng(&mut seed)).collect();
        let mut grid = CellGrid::default();
        let mut order = Vec::new();
        grid.sort(&Team::new(1), &x, &y, 0.05, &mut order);
        let mut seen = order.clone();
        seen.sort_unstable();
        assert_eq!(seen, (0..1000).collect::<Vec<u32>>(), "a permutation");
        for c in 0..grid.nx * grid.ny {
            for k in grid.cell_start[c]..grid.cell_start[c + 1] {
                let i = order[k as usize] as usize;
                let (cx, cy) = grid.cell_coords(x[i], y[i]);
                assert_eq!(cy * grid.nx + cx, c);
            }
        }
    }
}
