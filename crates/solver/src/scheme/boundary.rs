//! Walls (paper Fig. 3): dummies copy their wall particle's pressure
//! (homogeneous Neumann), and, beyond the paper (`numerics.wall_reflection`),
//! a fluid particle that the position update carried behind a tank wall
//! face is mirrored back.

use crate::particles::{ParticleKind, Particles};

/// A dummy's pressure is its wall particle's.
pub fn copy_pressure_to_dummies(ps: &mut Particles) {
    for i in 0..ps.len() {
        if ps.kind[i] == ParticleKind::Dummy {
            ps.p[i] = ps.p[ps.mirror[i] as usize];
        }
    }
}

/// Negative pressures set to zero (dummies copy their wall particle's after).
pub fn clamp_negative_pressure(ps: &mut Particles) {
    for p in ps.p.iter_mut() {
        *p = p.max(0.0);
    }
}

/// A fluid particle carried behind a tank wall face, below the wall top, is
/// mirrored back through the face and loses its velocity into the wall.
/// Pressure alone does not always stop a fast, free-surface (p = 0) tip at a
/// wall; every reflection is counted in the summary. Returns the depth.
pub fn reflect_off_tank(ps: &mut Particles, i: usize, length: f64, top: f64) -> Option<f64> {
    let mut depth = None;
    if ps.y[i] < top {
        if ps.x[i] < 0.0 {
            depth = Some(-ps.x[i]);
            ps.x[i] = -ps.x[i];
            ps.vx[i] = ps.vx[i].max(0.0);
        } else if ps.x[i] > length {
            depth = Some(ps.x[i] - length);
            ps.x[i] = 2.0 * length - ps.x[i];
            ps.vx[i] = ps.vx[i].min(0.0);
        }
    }
    if ps.y[i] < 0.0 && ps.x[i] > 0.0 && ps.x[i] < length {
        depth = Some(depth.unwrap_or(0.0).max(-ps.y[i]));
        ps.y[i] = -ps.y[i];
        ps.vy[i] = ps.vy[i].max(0.0);
    }
    depth
}

/// A shift (dx, dy) from (x, y) with every component that would carry the
/// particle closer than `gap` to a tank wall face (below the wall top)
/// removed: shifting never moves a particle into or through a wall.
pub fn shift_inside_tank(
    x: f64,
    y: f64,
    (dx, dy): (f64, f64),
    length: f64,
    top: f64,
    gap: f64,
) -> (f64, f64) {
    let (mut dx, mut dy) = (dx, dy);
    if y + dy < top && ((dx < 0.0 && x + dx < gap) || (dx > 0.0 && x + dx > length - gap)) {
        dx = 0.0;
    }
    if dy < 0.0 && y + dy < gap {
        dy = 0.0;
    }
    (dx, dy)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_shift_never_crosses_a_wall_face() {
        let (l, top, gap) = (1.0, 0.5, 0.01);
        // Towards the left wall from 0.012: blocked; away from it: kept.
        assert_eq!(
            shift_inside_tank(0.012, 0.2, (-0.005, 0.001), l, top, gap),
            (0.0, 0.001)
        );
        assert_eq!(
            shift_inside_tank(0.012, 0.2, (0.005, 0.0), l, top, gap),
            (0.005, 0.0)
        );
        assert_eq!(
            shift_inside_tank(0.995, 0.2, (0.004, 0.0), l, top, gap).0,
            0.0
        );
        assert_eq!(
            shift_inside_tank(0.5, 0.013, (0.0, -0.004), l, top, gap).1,
            0.0
        );
        // Above the wall top nothing stops a sideways shift.
        assert_eq!(
            shift_inside_tank(0.012, 0.6, (-0.005, 0.0), l, top, gap).0,
            -0.005
        );
        // In the bulk the shift is untouched.
        assert_eq!(
            shift_inside_tank(0.5, 0.2, (0.003, -0.002), l, top, gap),
            (0.003, -0.002)
        );
    }
}
