//! Fluid–wall pairs: for every fluid particle, the wall elements within the kernel support,
//! found through a cell grid over the elements (rebuilt whenever particles or walls move; wall
//! elements are few compared with particles).

use super::{CellGrid, Error};
use crate::domain::Domain;
use crate::math::Vector;
use rayon::prelude::*;

/// Wall elements near each fluid particle, in compressed-row form: row `i` is
/// `start[i]..start[i + 1]`, with the element `k`, the minimum-image separation
/// `dr = r_i − r_k` and its length.
#[derive(Clone, Debug, Default)]
pub struct WallList<const D: usize> {
    /// Row starts, one more than particles.
    pub start: Vec<usize>,
    /// Element index of each pair.
    pub k: Vec<u32>,
    /// `r_i − r_k`.
    pub dr: Vec<Vector<D>>,
    /// `|r_i − r_k|`.
    pub r: Vec<f64>,
}

/// One block's rows: pair counts, elements, separations, distances.
type Block<const D: usize> = (Vec<usize>, Vec<u32>, Vec<Vector<D>>, Vec<f64>);

/// Rows per parallel block (fixed, so the list does not depend on the thread count).
const BLOCK: usize = 4096;

impl<const D: usize> WallList<D> {
    /// Pairs of the particles at `pos` with the elements at `walls` within `support`.
    pub fn build(
        domain: &Domain<D>,
        pos: &[Vector<D>],
        walls: &[Vector<D>],
        support: f64,
    ) -> Result<Self, Error> {
        let n = pos.len();
        if walls.is_empty() {
            return Ok(Self {
                start: vec![0; n + 1],
                ..Self::default()
            });
        }
        let grid = CellGrid::build(domain, walls, support)?;
        let r2max = support * support;
        let blocks: Vec<Block<D>> = (0..n.div_ceil(BLOCK))
            .into_par_iter()
            .map(|b| {
                let rows = b * BLOCK..((b + 1) * BLOCK).min(n);
                let (mut len, mut ks, mut drs, mut rs) =
                    (Vec::new(), Vec::new(), Vec::new(), Vec::new());
                for i in rows {
                    let x = pos[i];
                    let before = ks.len();
                    grid.for_each_candidate(&x, |k| {
                        let dr = domain.min_image(x - walls[k]);
                        let r2 = dr.norm2();
                        if r2 < r2max {
                            ks.push(k as u32);
                            drs.push(dr);
                            rs.push(r2.sqrt());
                        }
                    });
                    len.push(ks.len() - before);
                }
                (len, ks, drs, rs)
            })
            .collect();
        let mut out = Self {
            start: Vec::with_capacity(n + 1),
            ..Self::default()
        };
        out.start.push(0);
        for (len, ks, drs, rs) in blocks {
            for l in len {
                out.start.push(out.start.last().unwrap() + l);
            }
            out.k.extend(ks);
            out.dr.extend(drs);
            out.r.extend(rs);
        }
        Ok(out)
    }

    /// The pairs of particle `i`.
    #[inline]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.start[i]..self.start[i + 1]
    }

    /// Number of fluid–wall pairs.
    pub fn pairs(&self) -> usize {
        self.k.len()
    }

    /// Heap bytes held.
    pub fn memory_bytes(&self) -> usize {
        self.start.capacity() * 8
            + self.k.capacity() * 4
            + self.dr.capacity() * std::mem::size_of::<Vector<D>>()
            + self.r.capacity() * 8
    }

    /// True when no particle is near a wall.
    pub fn is_empty(&self) -> bool {
        self.k.is_empty()
    }
}
