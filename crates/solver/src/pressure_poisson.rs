//! Assembly of the pressure Poisson equation (paper eq. 14) over fluid, wall
//! and gate particles:
//!
//!   div(grad p / rho*)_i = source_i  (eq. 14's (rho0 - rho*_i) / (rho0 dt^2)
//!                                     or another `scheme::ppe_source`),
//!
//! with the Laplacian of Shao & Lo (2003) (paper eq. 7)
//!
//!   div(grad p / rho)_i = sum_j m_j 8 / (rho_i + rho_j)^2 (p_i - p_j) F_ij,
//!   F_ij = (r_ij . grad_i W_ij) / (|r_ij|^2 + eta^2),  eta = 0.1 h.
//!
//! Rows are multiplied by -1 so that the diagonal is positive. A free-surface
//! particle (eq. 17) has p = 0 and is no unknown; a dummy's pressure is its
//! wall particle's (homogeneous Neumann), so its column is the wall's.

use crate::neighbours::Pair;
use crate::particles::ParticleKind;
use crate::team::Team;
use sprs::CsMat;

pub const NOT_UNKNOWN: u32 = u32::MAX;

/// Reusable buffers of the assembly: rows are built in parallel into per-row
/// vectors, then packed into CSR arrays handed to sprs.
#[derive(Default)]
pub struct PressurePoisson {
    /// Particle index -> unknown index, or NOT_UNKNOWN.
    pub unknown_of: Vec<u32>,
    /// Unknown index -> particle index.
    pub particle_of: Vec<u32>,
    rows: Vec<Vec<(u32, f64)>>,
    pub rhs: Vec<f64>,
    pub solution: Vec<f64>,
    indptr: Vec<usize>,
    indices: Vec<usize>,
    data: Vec<f64>,
    /// Entry offsets of the row chunks packed in parallel.
    bounds: Vec<usize>,
}

/// Rows per part of the parallel CSR packing.
const PACK_ROWS: usize = 512;

/// What the assembly reads of the particles.
pub struct PpeInput<'a> {
    pub kind: &'a [ParticleKind],
    pub mass: &'a [f64],
    pub rho: &'a [f64],
    pub mirror: &'a [u32],
    pub free_surface: &'a [bool],
    /// Warm start: the pressure of the last step.
    pub p_old: &'a [f64],
    pub pairs: &'a [Vec<Pair>],
    /// Source of every particle's row (`scheme::ppe_source`).
    pub source: &'a [f64],
    /// `Some(full diagonal)`: the air-ghost free surface
    /// (`FreeSurfacePressure::AirGhost`): a marked fluid particle is an
    /// unknown and its row keeps the full lattice's diagonal
    /// (`geometry::lattice_laplacian_diagonal`) where its neighbours fill
    /// less: couplings to air particles at p = 0. `None`: p = 0 on every
    /// marked particle (eq. 17).
    pub air_diagonal: Option<f64>,
    /// Rest density (air-ghost rows).
    pub rho0: f64,
    /// w_i of the first-order-corrected Laplacian per particle
    /// (`scheme::ppe_laplacian`); empty: eq. 7 in every row.
    pub laplacian_correction: &'a [(f64, f64)],
}

/// The coupling a_ij >= 0 of row i to particle j: eq. 7's, or with the
/// first-order correction of `scheme::ppe_laplacian` where row i's w_i
/// (`w`, looked up once a row) is set.
#[inline(always)]
fn coefficient(inp: &PpeInput, i: usize, w: Option<(f64, f64)>, pr: &Pair) -> f64 {
    let j = pr.j as usize;
    let rho_sum = inp.rho[i] + inp.rho[j];
    // -c_ij >= 0 since r . grad W <= 0.
    let a = -8.0 * inp.mass[j] * pr.lap / (rho_sum * rho_sum);
    match w {
        // scheme::ppe_laplacian: a_ij + V_j w_i . grad W_ij.
        Some((wx, wy)) => a + inp.mass[j] / inp.rho[j] * (wx * pr.gx + wy * pr.gy),
        None => a,
    }
}

impl PressurePoisson {
    /// Build the matrix and right-hand side; returns the sprs matrix, which
    /// the caller hands back through `recycle` after the solve.
    pub fn assemble(&mut self, team: &Team, inp: &PpeInput) -> CsMat<f64> {
        let n = inp.kind.len();
        self.unknown_of.clear();
        self.particle_of.clear();
        let air = inp.air_diagonal.is_some();
        for i in 0..n {
            let solved_surface = air && inp.kind[i] == ParticleKind::Fluid;
            if inp.kind[i].in_ppe() && (!inp.free_surface[i] || solved_surface) {
                self.unknown_of.push(self.particle_of.len() as u32);
                self.particle_of.push(i as u32);
            } else {
                self.unknown_of.push(NOT_UNKNOWN);
            }
        }
        let nu = self.particle_of.len();
        self.rows.resize_with(nu, Vec::new);
        self.rhs.resize(nu, 0.0);
        self.solution.resize(nu, 0.0);
        let unknown_of = &self.unknown_of;
        let particle_of = &self.particle_of;
        // Right-hand side and warm start: cheap, on the calling thread.
        for (row, (b, x0)) in self.rhs.iter_mut().zip(&mut self.solution).enumerate() {
            let i = particle_of[row] as usize;
            *b = inp.source[i];
            *x0 = inp.p_old[i];
        }
        team.for_each_mut(&mut self.rows, 256, |row, entries| {
            let i = particle_of[row] as usize;
            let w = inp
                .laplacian_correction
                .get(i)
                .copied()
                .filter(|&(wx, wy)| wx != 0.0 || wy != 0.0);
            let coefficient = |pr: &Pair| coefficient(inp, i, w, pr);
            entries.clear();
            let mut diag = 0.0;
            // Neighbours come in increasing index order (the cell search)
            // and unknown numbers grow with particle index, so the direct
            // couplings arrive sorted by column, with no sort; a dummy's
            // coupling goes to its wall particle's column, merged after.
            let mut has_dummy = false;
            for pr in &inp.pairs[i] {
                let j = pr.j as usize;
                let a = coefficient(pr);
                diag += a;
                if inp.mirror[j] as usize != j {
                    has_dummy = true;
                } else if unknown_of[j] != NOT_UNKNOWN {
                    entries.push((unknown_of[j], -a));
                }
            }
            debug_assert!(entries.windows(2).all(|w| w[0].0 < w[1].0));
            if let (Some(full), true) = (inp.air_diagonal, inp.free_surface[i]) {
                // The empty part of the support, air at p = 0: its share of
                // the full lattice's diagonal (both at rest density), with
                // the coefficient's density factor of eq. 7 for rho_j = rho0.
                // How much of a full support the neighbours fill, at rest
                // density whatever rho (summed here only: surface rows are few).
                let filled: f64 = inp.pairs[i]
                    .iter()
                    .map(|pr| -2.0 * inp.mass[pr.j as usize] * pr.lap)
                    .sum();
                let rho_sum = inp.rho[i] + inp.rho0;
                let at_rest = filled / (inp.rho0 * inp.rho0);
                diag += (full - at_rest).max(0.0) * (2.0 * inp.rho0 / rho_sum).powi(2);
            }
            let at = entries.partition_point(|e| e.0 < row as u32);
            entries.insert(at, (row as u32, diag));
            if has_dummy {
                for pr in &inp.pairs[i] {
                    let (j, m) = (pr.j as usize, inp.mirror[pr.j as usize] as usize);
                    if m == j || unknown_of[m] == NOT_UNKNOWN {
                        continue;
                    }
                    // A dummy copying p_i itself cancels its diagonal share.
                    let col = unknown_of[m];
                    let at = entries.partition_point(|e| e.0 < col);
                    if at < entries.len() && entries[at].0 == col {
                        entries[at].1 -= coefficient(pr);
                    } else {
                        entries.insert(at, (col, -coefficient(pr)));
                    }
                }
            }
        });
        // Pack the rows into CSR arrays, chunks of rows in parallel.
        self.indptr.clear();
        self.indptr.push(0);
        let mut nnz = 0;
        for r in &self.rows {
            nnz += r.len();
            self.indptr.push(nnz);
        }
        self.indices.resize(nnz, 0);
        self.data.resize(nnz, 0.0);
        self.bounds.clear();
        self.bounds
            .extend((0..=nu.div_ceil(PACK_ROWS)).map(|c| self.indptr[(c * PACK_ROWS).min(nu)]));
        let rows = &self.rows;
        team.ranges_mut2(
            &mut self.indices,
            &mut self.data,
            &self.bounds,
            |c, cols, vals| {
                let mut k = 0;
                for r in &rows[c * PACK_ROWS..((c + 1) * PACK_ROWS).min(nu)] {
                    for &(col, v) in r {
                        cols[k] = col as usize;
                        vals[k] = v;
                        k += 1;
                    }
                }
            },
        );
        let (indptr, indices, data) = (
            std::mem::take(&mut self.indptr),
            std::mem::take(&mut self.indices),
            std::mem::take(&mut self.data),
        );
        debug_assert!((0..nu).all(|i| indices[indptr[i]..indptr[i + 1]]
            .windows(2)
            .all(|w| w[0] < w[1])));
        // SAFETY: indptr is non-decreasing from 0 to nnz (built above), every
        // column is an unknown's number (< nu), and rows are sorted with no
        // duplicate (merged above): the structure sprs' checked constructor
        // would verify in another pass over the matrix.
        unsafe {
            CsMat::new_unchecked(
                sprs::CompressedStorage::CSR,
                (nu, nu),
                indptr,
                indices,
                data,
            )
        }
    }

    /// Take the matrix's buffers back for the next step's assembly.
    pub fn recycle(&mut self, a: CsMat<f64>) {
        let (indptr, indices, data) = a.into_raw_storage();
        self.indptr = indptr;
        self.indices = indices;
        self.data = data;
    }
}
