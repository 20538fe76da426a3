//! The halo of a rank (issue: distributed runs, the `[owned | halo]` layout): copies of the
//! particles of other ranks within a given depth of this rank's particles, after its own in
//! every particle array. Built once per decomposition; refreshed by [`Halo::fill_vectors`]
//! and its siblings whenever the owners' values change (positions after every move, `∇C`
//! before the flagging, unknown indices after it).
//!
//! Membership: every rank's bounding box of its owned particles is gathered; a rank sends the
//! particles within `depth` of another rank's box (the distance with the periodic images on
//! periodic axes) to that rank, which appends them in rank order, each rank's in its index
//! order. A box is a superset of the region that needs them, so the halo may hold particles
//! that no neighbour search reaches: they cost memory, never a result.

use super::Communicator;
use crate::domain::Domain;
use crate::math::{Matrix, Vector};
use crate::symmetry::Symmetry;

/// The exchange plan of one rank's halo.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Halo {
    owned: usize,
    /// `send[r]`: the owned particles rank `r` holds in its halo, in its order.
    send: Vec<Vec<u32>>,
    /// Halo rows received from each rank, in rank order.
    recv: Vec<usize>,
}

impl Halo {
    /// The halo of the `pos.len()` owned particles `pos`: the particles of other ranks within
    /// `depth` of their bounding box. Collective.
    pub fn build<const D: usize>(
        domain: &Domain<D>,
        pos: &[Vector<D>],
        depth: f64,
        comm: &dyn Communicator,
    ) -> Self {
        let size = comm.size();
        // Every rank's box, [lo | hi]; an empty rank's box is inverted and receives nothing.
        let mut mine = vec![f64::INFINITY; 2 * D];
        mine[D..].fill(f64::NEG_INFINITY);
        for x in pos {
            for a in 0..D {
                mine[a] = mine[a].min(x.0[a]);
                mine[D + a] = mine[D + a].max(x.0[a]);
            }
        }
        let mut boxes = Vec::new();
        comm.all_gather(&mine, &mut boxes);
        let rank = comm.rank();
        let send: Vec<Vec<u32>> = (0..size)
            .map(|r| {
                if r == rank || boxes[r * 2 * D] > boxes[r * 2 * D + D] {
                    return Vec::new();
                }
                let (lo, hi) = (
                    &boxes[r * 2 * D..r * 2 * D + D],
                    &boxes[r * 2 * D + D..(r + 1) * 2 * D],
                );
                (0..pos.len() as u32)
                    .filter(|&i| box_distance(domain, pos[i as usize], lo, hi) <= depth)
                    .collect()
            })
            .collect();
        let counts: Vec<Vec<u32>> = send.iter().map(|s| vec![s.len() as u32]).collect();
        let recv = comm
            .exchange_indices(&counts)
            .iter()
            .map(|c| c.first().copied().unwrap_or(0) as usize)
            .collect();
        Halo {
            owned: pos.len(),
            send,
            recv,
        }
    }

    /// Particles this rank owns (the first rows of every array).
    pub fn owned(&self) -> usize {
        self.owned
    }

    /// Halo rows (after the owned ones).
    pub fn len(&self) -> usize {
        self.recv.iter().sum()
    }

    /// True when the halo is empty (one rank, or no rank within reach).
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Copies the owners' `values` of the halo rows into `values[owned..owned + len()]` (any
    /// rows after them, a symmetry plane's ghosts, are left alone). Collective; `width` numbers per row, appended by `pack` and read
    /// back by `unpack`.
    fn fill<T>(
        &self,
        comm: &dyn Communicator,
        values: &mut [T],
        width: usize,
        pack: impl Fn(&T, &mut Vec<f64>),
        unpack: impl Fn(&[f64]) -> T,
    ) {
        // Rows past the halo (the ghosts of symmetry planes, after it) are left alone.
        assert!(
            values.len() >= self.owned + self.len(),
            "halo: [owned | halo] rows"
        );
        let packed: Vec<Vec<f64>> = self
            .send
            .iter()
            .map(|rows| {
                let mut out = Vec::with_capacity(rows.len() * width);
                for &i in rows {
                    pack(&values[i as usize], &mut out);
                }
                out
            })
            .collect();
        let mut row = self.owned;
        for (r, got) in comm.exchange(&packed).iter().enumerate() {
            assert_eq!(got.len(), self.recv[r] * width, "halo: rows from rank {r}");
            for chunk in got.chunks_exact(width) {
                values[row] = unpack(chunk);
                row += 1;
            }
        }
    }

    /// Halo rows of a vector field (positions, `∇C`, shifts) from their owners.
    pub fn fill_vectors<const D: usize>(&self, comm: &dyn Communicator, v: &mut [Vector<D>]) {
        self.fill(
            comm,
            v,
            D,
            |x, out| out.extend_from_slice(&x.0),
            |c| {
                let mut x = Vector::ZERO;
                x.0.copy_from_slice(c);
                x
            },
        );
    }

    /// Halo rows of a matrix field (velocity gradients, kernel corrections) from their
    /// owners.
    pub fn fill_matrices<const D: usize>(&self, comm: &dyn Communicator, v: &mut [Matrix<D>]) {
        self.fill(
            comm,
            v,
            D * D,
            |m, out| m.0.iter().for_each(|r| out.extend_from_slice(r)),
            |c| {
                let mut m = Matrix::ZERO;
                for (r, row) in m.0.iter_mut().zip(c.chunks_exact(D)) {
                    r.copy_from_slice(row);
                }
                m
            },
        );
    }

    /// Halo rows of a scalar field (volumes) from their owners.
    pub fn fill_scalars(&self, comm: &dyn Communicator, v: &mut [f64]) {
        self.fill(comm, v, 1, |&x, out| out.push(x), |c| c[0]);
    }

    /// Halo rows of an index field (global unknown indices; `u32` is exact in an `f64`).
    pub fn fill_indices(&self, comm: &dyn Communicator, v: &mut [u32]) {
        self.fill(comm, v, 1, |&x, out| out.push(x as f64), |c| c[0] as u32);
    }

    /// The halo as the copied rows of a free-surface detection over `[owned | halo]`.
    pub fn copies<'a, const D: usize>(&'a self, comm: &'a dyn Communicator) -> Copies<'a, D> {
        Copies {
            halo: self,
            comm,
            ghosts: None,
        }
    }
}

/// A rank's halo rows as [`crate::free_surface::Copies`], filled from their owners, and the
/// mirror ghosts of symmetry planes after them, filled from their sources (owned or halo).
pub struct Copies<'a, const D: usize> {
    halo: &'a Halo,
    comm: &'a dyn Communicator,
    ghosts: Option<&'a Symmetry<D>>,
}

impl<'a, const D: usize> Copies<'a, D> {
    /// The same copies followed by `ghosts` (`[owned | halo | ghost]`), if any.
    pub fn with_ghosts(mut self, ghosts: Option<&'a Symmetry<D>>) -> Self {
        self.ghosts = ghosts;
        self
    }
}

impl<const D: usize> crate::free_surface::Copies<D> for Copies<'_, D> {
    fn owned(&self) -> usize {
        self.halo.owned
    }

    fn scalars(&self, v: &mut [f64]) {
        self.halo.fill_scalars(self.comm, v);
        if let Some(g) = self.ghosts {
            g.fill_copies(v);
        }
    }

    fn vectors(&self, v: &mut [Vector<D>]) {
        self.halo.fill_vectors(self.comm, v);
        if let Some(g) = self.ghosts {
            g.fill_vectors(v);
        }
    }
}

/// Distance from `x` to the box `[lo, hi]`, through the periodic images on periodic axes.
fn box_distance<const D: usize>(domain: &Domain<D>, x: Vector<D>, lo: &[f64], hi: &[f64]) -> f64 {
    let len = domain.lengths();
    let mut d2 = 0.0;
    for a in 0..D {
        let gap = |p: f64| (lo[a] - p).max(p - hi[a]).max(0.0);
        let mut g = gap(x.0[a]);
        if domain.periodic[a] {
            g = g.min(gap(x.0[a] - len.0[a])).min(gap(x.0[a] + len.0[a]));
        }
        d2 += g * g;
    }
    d2.sqrt()
}
