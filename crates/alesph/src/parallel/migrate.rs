//! Migration (issue: distributed runs): particles whose position now lies in another rank's
//! part move there with their id and every field, so that each rank's particles stay a
//! compact region and its halo small.

use super::{Communicator, Partition};
use crate::particles::Particles;

/// Sends every particle that `part` gives to another rank to that rank and appends the
/// particles the other ranks send, in rank order, each rank's in its storage order
/// (collective). Returns how many left this rank.
pub fn migrate<const D: usize>(
    particles: &mut Particles<D>,
    part: &Partition<D>,
    comm: &dyn Communicator,
) -> usize {
    let rank = comm.rank() as u32;
    let dest: Vec<u32> = particles
        .pos
        .iter()
        .zip(&particles.id)
        .map(|(x, &i)| part.part(x, i))
        .collect();
    // One row per particle: id, position, volume, mass, momentum (ids are exact in an f64).
    // These are the arrays of `Particles`: a test checks each id's fields arrive.
    let mut send = vec![Vec::new(); comm.size()];
    for (i, &r) in dest.iter().enumerate() {
        if r != rank {
            let row = &mut send[r as usize];
            row.push(particles.id[i] as f64);
            row.extend(particles.pos[i].0);
            row.push(particles.vol[i]);
            row.push(particles.mass[i]);
            row.extend(particles.mom[i].0);
        }
    }
    let got = comm.exchange(&send);
    let keep: Vec<bool> = dest.iter().map(|&r| r == rank).collect();
    let left = particles.retain(&keep);
    let width = 3 + 2 * D;
    let mut arrived = Particles::<D>::default();
    for c in got.iter().flat_map(|g| g.chunks_exact(width)) {
        let vec = |k: usize| {
            let mut v = crate::math::Vector::ZERO;
            v.0.copy_from_slice(&c[k..k + D]);
            v
        };
        arrived.id.push(c[0] as u32);
        arrived.pos.push(vec(1));
        arrived.vol.push(c[1 + D]);
        arrived.mass.push(c[2 + D]);
        arrived.mom.push(vec(3 + D));
    }
    particles.adopt(&arrived);
    left
}
