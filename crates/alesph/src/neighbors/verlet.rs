//! Verlet candidate lists (Verlet 1967): pairs binned within `radius > support` and kept until
//! some particle has moved by half the skin `radius − support`, so that every pair within the
//! support at the current positions is among the candidates.

use super::{CellGrid, Error, NeighborList};
use crate::domain::Domain;
use crate::math::Vector;
use rayon::prelude::*;

/// Candidate pairs (their indices: `dr` and `r` are measured again by every refinement) and
/// the positions they were binned at.
#[derive(Clone, Debug, Default)]
pub struct VerletList<const D: usize> {
    candidates: NeighborList<D>,
    binned_at: Vec<Vector<D>>,
    radius: f64,
    /// Rows of the candidates, when only the first ones have rows ([`Self::rebuild_rows`]).
    rows: Option<usize>,
}

impl<const D: usize> VerletList<D> {
    /// Largest displacement since binning (infinite before the first binning).
    pub fn drift(&self, domain: &Domain<D>, pos: &[Vector<D>]) -> f64 {
        if self.binned_at.len() != pos.len() {
            return f64::INFINITY;
        }
        pos.par_iter()
            .zip(self.binned_at.par_iter())
            .map(|(x, x0)| domain.min_image(*x - *x0).norm2())
            .reduce(|| 0.0, f64::max)
            .sqrt()
    }

    /// True when the candidates may miss a pair within `support` (or the radius changed).
    pub fn stale(&self, domain: &Domain<D>, pos: &[Vector<D>], radius: f64, support: f64) -> bool {
        self.radius != radius || self.drift(domain, pos) > 0.5 * (radius - support)
    }

    /// Bins the candidates within `radius` at `pos`.
    pub fn rebuild(
        &mut self,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
    ) -> Result<(), Error> {
        self.bin(domain, pos, None, radius)
    }

    /// [`Self::rebuild`] with rows for the first `rows` particles only (a rank's owned ones;
    /// their candidates are among all of `pos`), kept at later rebinnings.
    pub fn rebuild_rows(
        &mut self,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: usize,
        radius: f64,
    ) -> Result<(), Error> {
        self.bin(domain, pos, Some(rows), radius)
    }

    fn bin(
        &mut self,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: Option<usize>,
        radius: f64,
    ) -> Result<(), Error> {
        let grid = CellGrid::build(domain, pos, radius)?;
        let n = rows.unwrap_or(pos.len()).min(pos.len());
        // `refine` reads the candidates' indices only.
        self.candidates
            .build_indices_into(&grid, domain, pos, n, radius);
        self.candidates.stamp_binning();
        self.binned_at.clear();
        self.binned_at.extend_from_slice(pos);
        self.radius = radius;
        self.rows = rows;
        Ok(())
    }

    /// The positions of the last binning and its radius: what decides when the next
    /// rebinning happens (checkpoints store it).
    pub fn binned_state(&self) -> (&[Vector<D>], f64) {
        (&self.binned_at, self.radius)
    }

    /// Restores a list binned at `binned_at` with `radius` (from [`Self::binned_state`]):
    /// rebuilding from the same positions gives the same candidates in the same order.
    /// No positions means never binned.
    pub fn restore(
        &mut self,
        domain: &Domain<D>,
        binned_at: &[Vector<D>],
        radius: f64,
    ) -> Result<(), Error> {
        if binned_at.is_empty() {
            *self = Self::default();
            self.radius = radius;
            return Ok(());
        }
        self.rebuild(domain, binned_at, radius)
    }

    /// Heap bytes held by the candidate list and the binning positions.
    pub fn memory_bytes(&self) -> usize {
        self.candidates.memory_bytes()
            + self.binned_at.capacity() * std::mem::size_of::<Vector<D>>()
    }

    /// Fills `out` with the pairs within `support` at `pos`, rebinning first when stale.
    pub fn pairs(
        &mut self,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
        support: f64,
        out: &mut NeighborList<D>,
    ) -> Result<(), Error> {
        self.pairs_as(Refine::Slots, domain, pos, radius, support, out)
    }

    /// [`Self::pairs`] refined the way `how` says (the shifting's lean list).
    pub fn pairs_as(
        &mut self,
        how: Refine,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
        support: f64,
        out: &mut NeighborList<D>,
    ) -> Result<(), Error> {
        if self.stale(domain, pos, radius, support) {
            self.bin(domain, pos, self.rows, radius)?;
        }
        let c = &self.candidates;
        match how {
            Refine::Slots => out.refine(c, domain, pos, support),
            Refine::Lean => out.refine_lean(c, domain, pos, support),
        }
        Ok(())
    }
}

/// How [`VerletList::pairs_as`] refines its candidates.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Refine {
    /// [`NeighborList::refine`]: in the candidates' slots, one pass.
    Slots,
    /// [`NeighborList::refine_lean`]: arrays of the pairs' size, two passes, without `dr`.
    Lean,
}
