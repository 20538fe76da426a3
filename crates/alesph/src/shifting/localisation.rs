//! Localisation of L-NIIPS (Ghazi et al. 2025, paper §3): the particles with
//! `h|∇C_i|` above the threshold, and their neighbours, are the unknowns of the shifting system.
//! Particles that reached the shifting limit in this time step are excluded.

use crate::math::Vector;
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Marker of a particle that is not an unknown.
pub const NOT_FLAGGED: u32 = u32::MAX;

/// Unknown index of every particle (`NOT_FLAGGED` for fixed ones) and the flagged particles
/// in ascending order. Threaded: a particle is flagged when it or one of its neighbours is
/// above the threshold (neighbour lists are symmetric), so each particle decides alone.
pub fn flag<const D: usize>(
    nl: &NeighborList<D>,
    h: f64,
    threshold: f64,
    grad_c: &[Vector<D>],
    frozen: &[bool],
) -> (Vec<u32>, Vec<u32>) {
    let above: Vec<bool> = grad_c
        .par_iter()
        .map(|g| h * g.norm() > threshold)
        .collect();
    let mark: Vec<bool> = (0..grad_c.len())
        .into_par_iter()
        .map(|i| {
            // Rows without a list (a rank's halo and ghosts) are frozen: never unknowns.
            i < nl.len() && !frozen[i] && (above[i] || nl.range(i).any(|p| above[nl.j[p] as usize]))
        })
        .collect();
    let mut index = vec![NOT_FLAGGED; grad_c.len()];
    let mut flagged = Vec::new();
    for (i, &m) in mark.iter().enumerate() {
        if m {
            index[i] = flagged.len() as u32;
            flagged.push(i as u32);
        }
    }
    (index, flagged)
}
