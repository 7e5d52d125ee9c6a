//! Particle data as a structure of arrays, kept sorted by neighbour cell.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum ParticleKind {
    /// Water; moves.
    Fluid = 0,
    /// The row of wall particles whose pressure the PPE solves (Fig. 3).
    Wall = 1,
    /// Rows behind the wall; pressure copied from their wall particle.
    Dummy = 2,
    /// Gate plate particles: solved in the PPE like walls, but they move.
    Gate = 3,
}

impl ParticleKind {
    pub fn name(self) -> &'static str {
        match self {
            ParticleKind::Fluid => "fluid",
            ParticleKind::Wall => "wall",
            ParticleKind::Dummy => "dummy",
            ParticleKind::Gate => "gate",
        }
    }
    /// Whether this particle's pressure is an unknown of the PPE.
    #[inline(always)]
    pub fn in_ppe(self) -> bool {
        !matches!(self, ParticleKind::Dummy)
    }
}

/// All particles, structure of arrays. Index order changes every step (cell
/// sort); `id` is the stable identity.
#[derive(Clone, Debug, Default)]
pub struct Particles {
    pub id: Vec<u32>,
    pub kind: Vec<ParticleKind>,
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub mass: Vec<f64>,
    pub rho: Vec<f64>,
    pub p: Vec<f64>,
    /// For a dummy: index of the wall (or gate) particle on its wall normal.
    /// For every other particle: its own index.
    pub mirror: Vec<u32>,
    pub free_surface: Vec<bool>,
    /// Position and velocity at the start of the current step (t^n).
    pub x_prev: Vec<f64>,
    pub y_prev: Vec<f64>,
    pub vx_prev: Vec<f64>,
    pub vy_prev: Vec<f64>,
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn push(&mut self, kind: ParticleKind, x: f64, y: f64, mirror: u32) {
        self.id.push(self.x.len() as u32);
        self.kind.push(kind);
        self.x.push(x);
        self.y.push(y);
        self.vx.push(0.0);
        self.vy.push(0.0);
        self.mass.push(0.0);
        self.rho.push(0.0);
        self.p.push(0.0);
        self.mirror.push(mirror);
        self.free_surface.push(false);
        self.x_prev.push(x);
        self.y_prev.push(y);
        self.vx_prev.push(0.0);
        self.vy_prev.push(0.0);
    }
    pub fn count(&self, kind: ParticleKind) -> usize {
        self.kind.iter().filter(|k| **k == kind).count()
    }

    /// Reorder every array by `order` (new index -> old index), remapping the
    /// mirror links. The scratch buffers keep their capacity between calls,
    /// so the step loop does not allocate; an identity order (no particle
    /// changed cell rank, the common case between two steps) costs one scan.
    pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
        let n = self.len();
        if order
            .iter()
            .enumerate()
            .all(|(new, &old)| new == old as usize)
        {
            return;
        }
        let inverse = &mut scratch.inverse;
        inverse.resize(n, 0);
        for (new, &old) in order.iter().enumerate() {
            inverse[old as usize] = new as u32;
        }
        fn apply<T: Copy>(v: &mut [T], order: &[u32], old: &mut Vec<T>) {
            old.clear();
            old.extend_from_slice(v);
            for (new, &o) in order.iter().enumerate() {
                v[new] = old[o as usize];
            }
        }
        let scratch_f = &mut scratch.f64s;
        let mut applyf = |v: &mut Vec<f64>| apply(v, order, scratch_f);
        applyf(&mut self.x);
        applyf(&mut self.y);
        applyf(&mut self.vx);
        applyf(&mut self.vy);
        applyf(&mut self.mass);
        applyf(&mut self.rho);
        applyf(&mut self.p);
        applyf(&mut self.x_prev);
        applyf(&mut self.y_prev);
        applyf(&mut self.vx_prev);
        applyf(&mut self.vy_prev);
        apply(&mut self.id, order, &mut scratch.u32s);
        apply(&mut self.kind, order, &mut scratch.kinds);
        apply(&mut self.free_surface, order, &mut scratch.bools);
        apply(&mut self.mirror, order, &mut scratch.u32s);
        for m in self.mirror.iter_mut() {
            *m = scratch.inverse[*m as usize];
        }
    }

    /// Remove the particles for which `drop` is true (mirrors remapped; a
    /// dummy whose wall particle is dropped must be dropped too).
    pub fn retain(&mut self, drop: &[bool]) {
        let n = self.len();
        let mut new_index = vec![u32::MAX; n];
        let mut k = 0u32;
        for i in 0..n {
            if !drop[i] {
                new_index[i] = k;
                k += 1;
            }
        }
        macro_rules! keep {
            ($v:expr) => {{
                let mut i = 0;
                $v.retain(|_| {
                    let keep = !drop[i];
                    i += 1;
                    keep
                });
            }};
        }
        keep!(self.id);
        keep!(self.kind);
        keep!(self.x);
        keep!(self.y);
        keep!(self.vx);
        keep!(self.vy);
        keep!(self.mass);
        keep!(self.rho);
        keep!(self.p);
        keep!(self.mirror);
        keep!(self.free_surface);
        keep!(self.x_prev);
        keep!(self.y_prev);
        keep!(self.vx_prev);
        keep!(self.vy_prev);
        for m in self.mirror.iter_mut() {
            let nm = new_index[*m as usize];
            assert!(nm != u32::MAX, "a kept dummy lost its wall particle");
            *m = nm;
        }
    }
}

/// Reusable buffers of `Particles::permute`.
#[derive(Default)]
pub struct PermuteScratch {
    inverse: Vec<u32>,
    f64s: Vec<f64>,
    u32s: Vec<u32>,
    kinds: Vec<ParticleKind>,
    bools: Vec<bool>,
}
