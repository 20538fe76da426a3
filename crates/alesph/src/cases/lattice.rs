//! Regular Cartesian particle lattices.

use crate::domain::Domain;
use crate::math::Vector;

/// The box cannot hold a whole number of particles per axis at the requested spacing.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("axis {axis}: length {length} is not a whole multiple of dx = {dx} (nearest count {count}); choose dx = length/n")]
pub struct LatticeError {
    /// The axis.
    pub axis: usize,
    /// Length of the box along it.
    pub length: f64,
    /// Requested spacing.
    pub dx: f64,
    /// Nearest particle count.
    pub count: usize,
}

/// Cell-centred lattice of spacing `dx` filling `domain`: positions and the volume per particle.
pub fn lattice<const D: usize>(
    domain: &Domain<D>,
    dx: f64,
) -> Result<(Vec<Vector<D>>, f64), LatticeError> {
    let len = domain.lengths();
    let mut n = [0usize; D];
    for a in 0..D {
        let c = (len.0[a] / dx).round();
        if c < 1.0 || ((len.0[a] / dx) - c).abs() > 1e-6 * c.max(1.0) {
            return Err(LatticeError {
                axis: a,
                length: len.0[a],
                dx,
                count: c as usize,
            });
        }
        n[a] = c as usize;
    }
    let total: usize = n.iter().product();
    let mut pos = Vec::with_capacity(total);
    let mut idx = [0usize; D];
    for _ in 0..total {
        let mut x = Vector::ZERO;
        for a in 0..D {
            x.0[a] = domain.lo.0[a] + (idx[a] as f64 + 0.5) * len.0[a] / n[a] as f64;
        }
        pos.push(x);
        for a in 0..D {
            idx[a] += 1;
            if idx[a] < n[a] {
                break;
            }
            idx[a] = 0;
        }
    }
    let vol = (0..D).map(|a| len.0[a] / n[a] as f64).product();
    Ok((pos, vol))
}
