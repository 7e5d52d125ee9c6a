//! Particle data as a structure of arrays, kept sorted by neighbour cell.
//!
//! Every array is declared once, in `particle_arrays!`: `push`, `permute`
//! and `retain` are generated from that list, so an array missing from one
//! of them cannot compile.

use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[repr(u8)]
pub enum ParticleKind {
    /// Water; moves.
    #[default]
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

/// Declares `Particles` and `PermuteScratch` from one list of arrays; each
/// array starts at its type's default when a particle is pushed.
macro_rules! particle_arrays {
    ($( $(#[$doc:meta])* $name:ident : $ty:ty ),* $(,)?) => {
        /// All particles, structure of arrays. Index order changes with every
        /// cell sort; `id` is the stable identity.
        #[derive(Clone, Debug, Default)]
        pub struct Particles {
            $( $(#[$doc])* pub $name: Vec<$ty>, )*
        }

        /// Reusable buffers of `Particles::permute`, one per array, so that
        /// the step loop does not allocate.
        #[derive(Default)]
        pub struct PermuteScratch {
            inverse: Vec<u32>,
            $( $name: Vec<$ty>, )*
        }

        impl Particles {
            fn push_defaults(&mut self) {
                $( self.$name.push(<$ty>::default()); )*
            }
            fn permute_all(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
                $( apply(&mut self.$name, order, &mut scratch.$name); )*
            }
            fn retain_all(&mut self, drop: &[bool]) {
                $( keep(&mut self.$name, drop); )*
            }
        }
    };
}

particle_arrays! {
    id: u32,
    kind: ParticleKind,
    x: f64,
    y: f64,
    vx: f64,
    vy: f64,
    mass: f64,
    rho: f64,
    p: f64,
    /// For a dummy: index of the wall (or gate) particle on its wall normal.
    /// For every other particle: its own index.
    mirror: u32,
    free_surface: bool,
    /// Position and velocity at the start of the current step (t^n).
    x_prev: f64,
    y_prev: f64,
    vx_prev: f64,
    vy_prev: f64,
}

fn apply<T: Copy>(v: &mut [T], order: &[u32], old: &mut Vec<T>) {
    old.clear();
    old.extend_from_slice(v);
    for (new, &o) in order.iter().enumerate() {
        v[new] = old[o as usize];
    }
}

fn keep<T>(v: &mut Vec<T>, drop: &[bool]) {
    let mut i = 0;
    v.retain(|_| {
        let keep = !drop[i];
        i += 1;
        keep
    });
}

impl Particles {
    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }
    pub fn push(&mut self, kind: ParticleKind, x: f64, y: f64, mirror: u32) {
        let i = self.len();
        self.push_defaults();
        self.id[i] = i as u32;
        self.kind[i] = kind;
        self.x[i] = x;
        self.y[i] = y;
        self.x_prev[i] = x;
        self.y_prev[i] = y;
        self.mirror[i] = mirror;
    }
    pub fn count(&self, kind: ParticleKind) -> usize {
        self.kind.iter().filter(|k| **k == kind).count()
    }

    /// Reorder every array by `order` (new index -> old index), remapping the
    /// mirror links. An identity order (no particle changed cell rank, the
    /// common case between two steps) costs one scan.
    pub fn permute(&mut self, order: &[u32], scratch: &mut PermuteScratch) {
        let n = self.len();
        if order
            .iter()
            .enumerate()
            .all(|(new, &old)| new == old as usize)
        {
            return;
        }
        scratch.inverse.resize(n, 0);
        for (new, &old) in order.iter().enumerate() {
            scratch.inverse[old as usize] = new as u32;
        }
        self.permute_all(order, scratch);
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
        self.retain_all(drop);
        for m in self.mirror.iter_mut() {
            let nm = new_index[*m as usize];
            assert!(nm != u32::MAX, "a kept dummy lost its wall particle");
            *m = nm;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn permute_and_retain_move_every_array_together() {
        let mut ps = Particles::default();
        for i in 0..6 {
            let kind = if i % 3 == 2 {
                ParticleKind::Dummy
            } else {
                ParticleKind::Wall
            };
            // Dummies 2 and 5 mirror particles 1 and 4.
            let mirror = if kind == ParticleKind::Dummy {
                i - 1
            } else {
                i
            };
            ps.push(kind, i as f64, 10.0 + i as f64, mirror);
            ps.p[i as usize] = 100.0 + i as f64;
        }
        let order = [5u32, 4, 3, 2, 1, 0];
        ps.permute(&order, &mut PermuteScratch::default());
        for n in 0..6 {
            let old = order[n] as f64;
            assert_eq!(ps.x[n], old);
            assert_eq!(ps.y[n], 10.0 + old);
            assert_eq!(ps.x_prev[n], old);
            assert_eq!(ps.p[n], 100.0 + old);
            assert_eq!(ps.id[n], order[n]);
            let m = ps.mirror[n] as usize;
            if ps.kind[n] == ParticleKind::Dummy {
                assert_eq!(ps.id[m] + 1, ps.id[n]);
            } else {
                assert_eq!(m, n);
            }
        }
        // Drop the wall particle of id 3 (now at index 2): ids 0,1,2,4,5 stay.
        let drop: Vec<bool> = ps.id.iter().map(|&id| id == 3).collect();
        ps.retain(&drop);
        assert_eq!(ps.len(), 5);
        assert_eq!(ps.id, vec![5, 4, 2, 1, 0]);
        assert_eq!(ps.p, vec![105.0, 104.0, 102.0, 101.0, 100.0]);
        for n in 0..5 {
            if ps.kind[n] == ParticleKind::Dummy {
                assert_eq!(ps.id[ps.mirror[n] as usize] + 1, ps.id[n]);
            }
        }
    }
}
