//! The spread of the reconstructed fields over a particle's support: the largest
//! `|φ_j − φ_i|` over its fluid neighbours, for the density (or its departure from the
//! hydrostatic reference) and each velocity component.
//!
//! Why: the MUSCL step of a fluid pair limits the gradient's extrapolation by the pair's own
//! difference (`½ Limiter::limit(∇φ_i·r_ji, φ_j − φ_i)`), so a wrong gradient costs
//! nothing there. The extrapolation to a wall (`fluxes::wall_interface_pressure`) has no
//! second value on the wall's side; without a bound, the renormalised gradient of a particle
//! whose neighbours lie almost on a line (a sheet one particle thick running along a wall:
//! `L_i` nearly singular across it) extrapolated velocities of 10³ m/s and densities of
//! 0.3 ρ0 over less than Δ, and the wall's acoustic term `ρ_L c_L u_L` then threw the
//! particle off at 30 times the jet's speed (docs/validation.md, "The wall extrapolation of a
//! sheet one particle thick"). The spread bounds it as the largest difference the support
//! holds: a linear field is still extrapolated exactly wherever a neighbour lies at least as
//! far from the particle, along the field's gradient, as the wall, and a sheet with no
//! neighbour across it falls back to its own state (first order) in that direction.

use crate::math::Vector;
use crate::neighbors::{NeighborList, WallList};
use rayon::prelude::*;

/// Largest `|φ_j − φ_i|` over a particle's fluid neighbours.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Spread<const D: usize> {
    /// Of the density (the field the MUSCL slope is taken of).
    pub rho: f64,
    /// Of each velocity component.
    pub vel: Vector<D>,
}

/// The spread of the first `rows` rows of `nl` into `out` (resized); with `walled`, only of
/// the rows that have a wall pair there (the others, which no wall extrapolation reads, are
/// left at zero).
pub fn neighbour_spread<const D: usize>(
    nl: &NeighborList<D>,
    walled: Option<&WallList<D>>,
    rho: &[f64],
    vel: &[Vector<D>],
    rows: usize,
    out: &mut Vec<Spread<D>>,
) {
    out.clear();
    out.resize(rows, Spread::default());
    out.par_iter_mut().enumerate().for_each(|(i, s)| {
        if walled.is_some_and(|wl| wl.is_empty() || wl.range(i).is_empty()) {
            return;
        }
        for p in nl.range(i) {
            let j = nl.j[p] as usize;
            s.rho = s.rho.max((rho[j] - rho[i]).abs());
            for c in 0..D {
                s.vel.0[c] = s.vel.0[c].max((vel[j].0[c] - vel[i].0[c]).abs());
            }
        }
    });
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::domain::Domain;
    use crate::linalg::test_util::Lcg;
    use crate::neighbors::CellGrid;

    /// Against a direct scan over every pair within the radius, on a random cloud next to a
    /// wall element; rows without a wall pair stay zero.
    #[test]
    fn spread_is_the_largest_neighbour_difference() {
        let domain = Domain::<2> {
            lo: Vector([0.0, 0.0]),
            hi: Vector([1.0, 1.0]),
            periodic: [false, false],
        };
        let mut rng = Lcg(7);
        let mut rnd = || 0.5 * (rng.next() + 1.0);
        let pos: Vec<Vector<2>> = (0..300).map(|_| Vector([rnd(), rnd()])).collect();
        let rho: Vec<f64> = (0..300).map(|_| 1000.0 + 10.0 * rnd()).collect();
        let vel: Vec<Vector<2>> = (0..300).map(|_| Vector([rnd(), -3.0 * rnd()])).collect();
        let radius = 0.12;
        let grid = CellGrid::build(&domain, &pos, radius).unwrap();
        let nl = NeighborList::build(&grid, &domain, &pos, radius);
        let wall = [Vector([0.5, 0.0])];
        let wl = WallList::build(&domain, &pos, &wall, radius).unwrap();
        let mut out = Vec::new();
        neighbour_spread(&nl, Some(&wl), &rho, &vel, pos.len(), &mut out);
        let mut every = Vec::new();
        neighbour_spread(&nl, None, &rho, &vel, pos.len(), &mut every);
        let mut walled = 0;
        for i in 0..pos.len() {
            let near_wall = (pos[i] - wall[0]).norm() < radius;
            let mut want = Spread::<2>::default();
            if near_wall {
                walled += 1;
                for j in (0..pos.len()).filter(|&j| j != i) {
                    if (pos[j] - pos[i]).norm() < radius {
                        want.rho = want.rho.max((rho[j] - rho[i]).abs());
                        for c in 0..2 {
                            want.vel.0[c] = want.vel.0[c].max((vel[j].0[c] - vel[i].0[c]).abs());
                        }
                    }
                }
            }
            assert_eq!(out[i], want, "particle {i}");
            if near_wall {
                assert_eq!(every[i], want, "particle {i}, every row");
            } else {
                assert!(every[i].rho > 0.0 || nl.range(i).is_empty(), "particle {i}");
            }
        }
        assert!(walled > 5, "{walled} particles near the wall");
    }
}
