//! Localisation of L-NIIPS (Ghazi et al. 2025, paper §3): the particles with
//! `h|∇C_i|` above the threshold, and their neighbours, are the unknowns of the shifting system.
//! Particles that reached the shifting limit in this time step are excluded.

use crate::math::Vector;
use crate::neighbors::NeighborList;

/// Marker of a particle that is not an unknown.
pub const NOT_FLAGGED: u32 = u32::MAX;

/// Unknown index of every particle (`NOT_FLAGGED` for fixed ones) and the flagged particles
/// in ascending order.
pub fn flag<const D: usize>(
    nl: &NeighborList<D>,
    h: f64,
    threshold: f64,
    grad_c: &[Vector<D>],
    frozen: &[bool],
) -> (Vec<u32>, Vec<u32>) {
    let n = grad_c.len();
    let mut mark = vec![false; n];
    for i in 0..n {
        if h * grad_c[i].norm() > threshold {
            mark[i] = true;
            for p in nl.range(i) {
                mark[nl.j[p] as usize] = true;
            }
        }
    }
    let mut index = vec![NOT_FLAGGED; n];
    let mut flagged = Vec::new();
    for i in 0..n {
        if mark[i] && !frozen[i] {
            index[i] = flagged.len() as u32;
            flagged.push(i as u32);
        }
    }
    (index, flagged)
}
