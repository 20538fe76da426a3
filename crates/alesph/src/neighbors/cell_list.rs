//! Cell-list neighbour search (Hockney & Eastwood): bins of edge ≥ the support radius, so
//! that the neighbours of a particle lie in its own and the `3^D − 1` adjacent bins.

use super::Error;
use crate::domain::Domain;
use crate::math::Vector;
use rayon::prelude::*;

/// A uniform grid of bins over the domain (periodic axes) or the particles' bounding box.
#[derive(Clone, Debug)]
pub struct CellGrid<const D: usize> {
    origin: Vector<D>,
    inv_size: Vector<D>,
    dims: [usize; D],
    periodic: [bool; D],
    /// `cell_start[c]..cell_start[c + 1]` indexes `sorted` for the members of cell `c`.
    cell_start: Vec<u32>,
    /// Particle indices ordered by cell (stable within a cell).
    sorted: Vec<u32>,
}

impl<const D: usize> CellGrid<D> {
    /// Bins `pos` into cells of edge at least `radius`.
    pub fn build(domain: &Domain<D>, pos: &[Vector<D>], radius: f64) -> Result<Self, Error> {
        let mut lo = domain.lo;
        let mut hi = domain.hi;
        for (i, p) in pos.iter().enumerate() {
            if !p.is_finite() {
                return Err(Error::NonFinitePosition { index: i });
            }
        }
        for a in 0..D {
            if !domain.periodic[a] {
                let (mn, mx) = pos
                    .iter()
                    .fold((f64::INFINITY, f64::NEG_INFINITY), |(m, n), p| {
                        (m.min(p.0[a]), n.max(p.0[a]))
                    });
                lo.0[a] = if mn.is_finite() { mn } else { 0.0 };
                hi.0[a] = if mx.is_finite() { mx } else { 0.0 } + 1e-9 * radius.max(1e-300);
            }
        }
        let mut dims = [1usize; D];
        let mut inv_size = Vector::ZERO;
        for a in 0..D {
            let len = hi.0[a] - lo.0[a];
            let n = (len / radius).floor().max(1.0) as usize;
            if domain.periodic[a] && n < 3 {
                return Err(Error::PeriodicAxisTooShort {
                    axis: a,
                    length: len,
                    support: radius,
                });
            }
            dims[a] = n.min(1 << 20);
            inv_size.0[a] = dims[a] as f64 / len.max(1e-300);
        }
        let ncell: usize = dims.iter().product();
        let cells: Vec<u32> = pos
            .par_iter()
            .map(|p| Self::flat(&Self::coords_of(lo, inv_size, dims, p), dims) as u32)
            .collect();
        let mut cell_start = vec![0u32; ncell + 1];
        for &c in &cells {
            cell_start[c as usize + 1] += 1;
        }
        for c in 0..ncell {
            cell_start[c + 1] += cell_start[c];
        }
        let mut fill = cell_start.clone();
        let mut sorted = vec![0u32; pos.len()];
        for (i, &c) in cells.iter().enumerate() {
            sorted[fill[c as usize] as usize] = i as u32;
            fill[c as usize] += 1;
        }
        Ok(Self {
            origin: lo,
            inv_size,
            dims,
            periodic: domain.periodic,
            cell_start,
            sorted,
        })
    }

    #[inline(always)]
    fn coords_of(lo: Vector<D>, inv: Vector<D>, dims: [usize; D], p: &Vector<D>) -> [usize; D] {
        let mut c = [0usize; D];
        for a in 0..D {
            let x = ((p.0[a] - lo.0[a]) * inv.0[a]).floor();
            c[a] = (x.max(0.0) as usize).min(dims[a] - 1);
        }
        c
    }

    #[inline(always)]
    fn flat(c: &[usize; D], dims: [usize; D]) -> usize {
        let mut f = 0;
        for a in (0..D).rev() {
            f = f * dims[a] + c[a];
        }
        f
    }

    /// Particle indices in cell order: applying this permutation to the particle arrays
    /// puts neighbours close in memory.
    pub fn cell_order(&self) -> &[u32] {
        &self.sorted
    }

    /// Calls `f(j)` for every particle in the bins adjacent to (and including) the bin of `p`.
    #[inline]
    pub fn for_each_candidate(&self, p: &Vector<D>, mut f: impl FnMut(usize)) {
        let c = Self::coords_of(self.origin, self.inv_size, self.dims, p);
        let n3 = 3usize.pow(D as u32);
        'cells: for k in 0..n3 {
            let mut idx = [0usize; D];
            let mut kk = k;
            for a in 0..D {
                let off = (kk % 3) as isize - 1;
                kk /= 3;
                let n = self.dims[a] as isize;
                let mut x = c[a] as isize + off;
                if self.periodic[a] {
                    x = x.rem_euclid(n);
                } else if x < 0 || x >= n {
                    continue 'cells;
                }
                // Offsets give distinct bins: periodic axes have at least 3 of them.
                idx[a] = x as usize;
            }
            let f0 = Self::flat(&idx, self.dims);
            for &j in &self.sorted[self.cell_start[f0] as usize..self.cell_start[f0 + 1] as usize] {
                f(j as usize);
            }
        }
    }
}

/// Neighbours of every particle within a radius, in compressed-row form, with the
/// minimum-image separation `dr = r_i − r_j` and its length for each ordered pair.
///
/// Row `i` owns the slots `start[i]..start[i + 1]`; its pairs are the first `len[i]` of them.
/// A list built with a skin (a Verlet list) serves as the candidates of later, tighter lists
/// with the same rows ([`NeighborList::refine`]), so the cells are binned only when particles
/// have moved by more than half the skin.
#[derive(Clone, Debug, Default)]
pub struct NeighborList<const D: usize> {
    /// `start[i]..start[i] + len[i]` indexes the pairs of particle `i`.
    pub start: Vec<usize>,
    /// Number of pairs of each particle.
    pub len: Vec<u32>,
    /// Neighbour index `j` of each pair.
    pub j: Vec<u32>,
    /// `r_i − r_j` (minimum image) of each pair.
    pub dr: Vec<Vector<D>>,
    /// `|r_i − r_j|` of each pair.
    pub r: Vec<f64>,
    /// For a lean list ([`Self::refine_lean`]: `dr` empty), the positions and box its pairs
    /// were measured in, so that [`Self::geometry`] measures a pair's `dr` again instead of
    /// storing it.
    measured: Option<(Domain<D>, Vec<Vector<D>>)>,
    /// The binning this list's pairs come from ([`Self::binning`]).
    binning: u64,
}

/// Stamps of binnings: each binning of Verlet candidates takes the next one.
static BINNINGS: std::sync::atomic::AtomicU64 = std::sync::atomic::AtomicU64::new(1);

const CHUNK: usize = 512;

/// One chunk's pairs while building: counts per row, j, dr, r.
type ChunkPairs<const D: usize> = (Vec<u32>, Vec<u32>, Vec<Vector<D>>, Vec<f64>);

impl<const D: usize> NeighborList<D> {
    /// Every ordered pair `(i, j)`, `j ≠ i`, with `|r_i − r_j| < radius`, found through `grid`.
    /// Neighbours of a particle come in cell order, so the result does not depend on the
    /// number of threads.
    pub fn build(grid: &CellGrid<D>, domain: &Domain<D>, pos: &[Vector<D>], radius: f64) -> Self {
        Self::build_rows(grid, domain, pos, pos.len(), radius)
    }

    /// [`Self::build`] for the first `rows` particles only, their neighbours among all of
    /// `pos` (a rank's owned rows, whose neighbours include its halo).
    pub fn build_rows(
        grid: &CellGrid<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: usize,
        radius: f64,
    ) -> Self {
        let mut nl = Self::default();
        nl.build_rows_into(grid, domain, pos, rows, radius);
        nl
    }

    /// [`Self::build_rows`] into this list's arrays, keeping their capacity: a Verlet list
    /// rebinned often (the shifting's iterations, a fast flow) then reuses its memory instead
    /// of paying the kernel's clearing of fresh pages on every rebuild.
    pub fn build_rows_into(
        &mut self,
        grid: &CellGrid<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: usize,
        radius: f64,
    ) {
        self.fill(grid, domain, pos, rows, radius, true);
    }

    /// [`Self::build_rows_into`] without `dr` and `r` (left empty): the candidates of a
    /// Verlet list, which [`Self::refine`] reads only for their `j`, since it measures every
    /// pair again at the current positions. In 3D that is 4 bytes a candidate instead of 36,
    /// about 11 kB a particle.
    pub fn build_indices_into(
        &mut self,
        grid: &CellGrid<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: usize,
        radius: f64,
    ) {
        self.fill(grid, domain, pos, rows, radius, false);
    }

    fn fill(
        &mut self,
        grid: &CellGrid<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        rows: usize,
        radius: f64,
        geometry: bool,
    ) {
        let r2max = radius * radius;
        let parts: Vec<ChunkPairs<D>> = pos[..rows]
            .par_chunks(CHUNK)
            .enumerate()
            .map(|(ci, chunk)| {
                let mut count = Vec::with_capacity(chunk.len());
                let mut js = Vec::new();
                let mut drs = Vec::new();
                let mut rs = Vec::new();
                for (k, pi) in chunk.iter().enumerate() {
                    let i = ci * CHUNK + k;
                    let before = js.len();
                    grid.for_each_candidate(pi, |j| {
                        if j != i {
                            let dr = domain.min_image(*pi - pos[j]);
                            let d2 = dr.norm2();
                            if d2 < r2max {
                                js.push(j as u32);
                                if geometry {
                                    drs.push(dr);
                                    rs.push(d2.sqrt());
                                }
                            }
                        }
                    });
                    count.push((js.len() - before) as u32);
                }
                (count, js, drs, rs)
            })
            .collect();
        let total: usize = parts.iter().map(|p| p.1.len()).sum();
        let stored = if geometry { total } else { 0 };
        let nl = self;
        nl.start.clear();
        nl.start.reserve(rows + 1);
        nl.len.clear();
        nl.len.reserve(rows);
        nl.j.clear();
        nl.j.reserve(total);
        nl.dr.clear();
        nl.dr.reserve(stored);
        nl.r.clear();
        nl.r.reserve(stored);
        if !geometry {
            nl.dr.shrink_to_fit();
            nl.r.shrink_to_fit();
        }
        // Candidates hold `j` alone and are never measured through [`Self::geometry`].
        nl.measured = None;
        nl.binning = 0;
        nl.start.push(0);
        for (count, js, drs, rs) in parts {
            for c in count {
                let last = *nl.start.last().unwrap();
                nl.start.push(last + c as usize);
                nl.len.push(c);
            }
            nl.j.extend_from_slice(&js);
            nl.dr.extend_from_slice(&drs);
            nl.r.extend_from_slice(&rs);
        }
    }

    /// Marks this list as the candidates of a new binning (a fresh stamp, never 0), which the
    /// lists refined from it carry ([`Self::binning`]).
    pub fn stamp_binning(&mut self) {
        self.binning = BINNINGS.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
    }

    /// The binning of the candidates this list was refined from, 0 for a list built
    /// directly. Two lists refined from the same binning hold each row's pairs in the same
    /// order (the candidates'), so a row whose particles did not move between them holds the
    /// same pairs with the same geometry: what L-NIIPS relies on to keep such rows' ∇C. Lists
    /// of different binnings, or built directly, may order a row differently.
    pub fn binning(&self) -> u64 {
        self.binning
    }

    /// Refills `self` with the pairs of `candidates` that lie within `radius` at the current
    /// positions, keeping the candidates' rows (threaded, no allocation once sized).
    pub fn refine(
        &mut self,
        candidates: &NeighborList<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
    ) {
        let n = candidates.len();
        let slots = candidates.j.len();
        self.start.clone_from(&candidates.start);
        self.len.resize(n, 0);
        self.j.resize(slots, 0);
        self.dr.resize(slots, Vector::ZERO);
        self.r.resize(slots, 0.0);
        self.measured = None;
        self.binning = candidates.binning;
        let r2max = radius * radius;
        // Split the pair arrays at the chunk boundaries so that each chunk owns its slots.
        let mut js: Vec<&mut [u32]> = Vec::new();
        let mut drs: Vec<&mut [Vector<D>]> = Vec::new();
        let mut rs: Vec<&mut [f64]> = Vec::new();
        let (mut rj, mut rdr, mut rr) = (&mut self.j[..], &mut self.dr[..], &mut self.r[..]);
        for c0 in (0..n).step_by(CHUNK) {
            let c1 = (c0 + CHUNK).min(n);
            let m = candidates.start[c1] - candidates.start[c0];
            let (a, b) = std::mem::take(&mut rj).split_at_mut(m);
            js.push(a);
            rj = b;
            let (a, b) = std::mem::take(&mut rdr).split_at_mut(m);
            drs.push(a);
            rdr = b;
            let (a, b) = std::mem::take(&mut rr).split_at_mut(m);
            rs.push(a);
            rr = b;
        }
        self.len
            .par_chunks_mut(CHUNK)
            .zip(
                js.into_par_iter()
                    .zip(drs.into_par_iter().zip(rs.into_par_iter())),
            )
            .enumerate()
            .for_each(|(ci, (lens, (js, (drs, rs))))| {
                let base = candidates.start[ci * CHUNK];
                for (k, l) in lens.iter_mut().enumerate() {
                    let i = ci * CHUNK + k;
                    let pi = pos[i];
                    let row = candidates.start[i] - base;
                    let mut w = row;
                    let row_end = row + candidates.len[i] as usize;
                    for p in candidates.range(i) {
                        let j = candidates.j[p];
                        let dr = domain.min_image(pi - pos[j as usize]);
                        let d2 = dr.norm2();
                        // Branch-free compaction: write every candidate, advance past the
                        // ones inside the radius (the slot after the last is overwritten).
                        let k = w.min(row_end - 1);
                        js[k] = j;
                        drs[k] = dr;
                        rs[k] = d2.sqrt();
                        w += (d2 < r2max) as usize;
                    }
                    *l = (w - row) as u32;
                }
            });
    }

    /// [`Self::refine`] into arrays sized by the pairs found instead of the candidates' slots
    /// (two passes: count, then fill): the same rows with the same pairs in the same order, in
    /// about 250 slots a particle instead of 357 in 3D, for a caller short of memory. The
    /// second pass measures every candidate again and branches on each: on the Taylor–Green
    /// vortex's shifting it cost about twice [`Self::refine`], so the solver refines in
    /// the slots where it keeps `dr` and uses the lean list ([`Self::refine_lean`], the
    /// same two passes) where memory matters most, the shift without ACS.
    pub fn refine_compact(
        &mut self,
        candidates: &NeighborList<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
    ) {
        self.compact(candidates, domain, pos, radius, true);
    }

    /// [`Self::refine_compact`] keeping each pair's `j` and `r` and a copy of `pos`, not `dr`:
    /// [`Self::geometry`] measures `dr` again with the refinement's arithmetic, hence the same
    /// bits. 12 bytes a pair instead of 36 in 3D: the one list of a shift without ACS, about
    /// 6 kB a particle less at 250 pairs. Measuring `r` again too (4 bytes a pair) made the
    /// walled cube's matrix-free product 25 % slower than this (its square root in every
    /// product); this one is 35 % slower than the stored `dr`. Only the shifting reads such a
    /// list; the flow's passes need one that stores its geometry ([`Self::stores_geometry`]).
    pub fn refine_lean(
        &mut self,
        candidates: &NeighborList<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
    ) {
        self.compact(candidates, domain, pos, radius, false);
    }

    fn compact(
        &mut self,
        candidates: &NeighborList<D>,
        domain: &Domain<D>,
        pos: &[Vector<D>],
        radius: f64,
        store_dr: bool,
    ) {
        let n = candidates.len();
        self.binning = candidates.binning;
        let r2max = radius * radius;
        let inside = |i: usize, p: usize| -> (bool, Vector<D>, f64) {
            let j = candidates.j[p] as usize;
            let dr = domain.min_image(pos[i] - pos[j]);
            let d2 = dr.norm2();
            (d2 < r2max, dr, d2)
        };
        self.len.resize(n, 0);
        self.len
            .par_chunks_mut(CHUNK)
            .enumerate()
            .for_each(|(ci, lens)| {
                for (k, l) in lens.iter_mut().enumerate() {
                    let i = ci * CHUNK + k;
                    *l = candidates.range(i).filter(|&p| inside(i, p).0).count() as u32;
                }
            });
        self.start.clear();
        self.start.reserve_exact(n + 1);
        self.start.push(0);
        for &l in &self.len {
            let last = *self.start.last().unwrap();
            self.start.push(last + l as usize);
        }
        let total = self.start[n];
        resize_exact(&mut self.j, total, 0);
        let stored = if store_dr { total } else { 0 };
        resize_exact(&mut self.dr, stored, Vector::ZERO);
        resize_exact(&mut self.r, total, 0.0);
        if !store_dr {
            self.dr.shrink_to_fit();
        }
        self.measure_at(store_dr, domain, pos);
        let mut parts: Vec<(&mut [u32], &mut [Vector<D>], &mut [f64])> = Vec::new();
        let (mut rj, mut rdr, mut rr) = (&mut self.j[..], &mut self.dr[..], &mut self.r[..]);
        for c0 in (0..n).step_by(CHUNK) {
            let c1 = (c0 + CHUNK).min(n);
            let m = self.start[c1] - self.start[c0];
            let (a, b) = std::mem::take(&mut rj).split_at_mut(m);
            rj = b;
            let g = if store_dr { m } else { 0 };
            let (c, d) = std::mem::take(&mut rdr).split_at_mut(g);
            rdr = d;
            let (e, f) = std::mem::take(&mut rr).split_at_mut(m);
            rr = f;
            parts.push((a, c, e));
        }
        parts
            .into_par_iter()
            .enumerate()
            .for_each(|(ci, (js, drs, rs))| {
                let mut w = 0;
                for i in ci * CHUNK..((ci + 1) * CHUNK).min(n) {
                    for p in candidates.range(i) {
                        let (keep, dr, d2) = inside(i, p);
                        if keep {
                            js[w] = candidates.j[p];
                            if store_dr {
                                drs[w] = dr;
                            }
                            rs[w] = d2.sqrt();
                            w += 1;
                        }
                    }
                }
                debug_assert_eq!(w, js.len());
            });
    }

    /// Records where a lean list was measured (`!store_dr`), or that the list stores its
    /// geometry.
    fn measure_at(&mut self, store_dr: bool, domain: &Domain<D>, pos: &[Vector<D>]) {
        self.measured = match (store_dr, self.measured.take()) {
            (true, _) => None,
            (false, Some((_, mut at))) => {
                at.clear();
                at.extend_from_slice(pos);
                Some((*domain, at))
            }
            (false, None) => Some((*domain, pos.to_vec())),
        };
    }

    /// `(r_i − r_j, |r_i − r_j|)` of pair `p`, a pair of row `i`: stored, or measured again
    /// at the positions of a lean list ([`Self::refine_lean`]).
    #[inline(always)]
    pub fn geometry(&self, i: usize, p: usize) -> (Vector<D>, f64) {
        match &self.measured {
            None => (self.dr[p], self.r[p]),
            Some((domain, at)) => {
                let dr = domain.min_image(at[i] - at[self.j[p] as usize]);
                (dr, self.r[p])
            }
        }
    }

    /// The box and positions a lean list was measured at ([`Self::refine_lean`]), `None` for
    /// a list that stores its geometry: a reader that gathers a neighbour's data anyway (the
    /// matrix-free product) takes the position with it and measures `dr` as
    /// [`Self::geometry`] does.
    pub fn measured_at(&self) -> Option<(&Domain<D>, &[Vector<D>])> {
        self.measured.as_ref().map(|(d, a)| (d, &a[..]))
    }

    /// False for a lean list ([`Self::refine_lean`]; and for Verlet candidates, which hold
    /// `j` alone): the flow's passes read `dr` and `r` directly.
    pub fn stores_geometry(&self) -> bool {
        self.dr.len() == self.j.len()
    }

    /// Number of particles.
    pub fn len(&self) -> usize {
        self.len.len()
    }

    /// True when the list holds no particle.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// Number of ordered pairs.
    pub fn pairs(&self) -> usize {
        self.len.iter().map(|&l| l as usize).sum()
    }

    /// Heap bytes held (capacities, so buffers kept for reuse count).
    pub fn memory_bytes(&self) -> usize {
        self.start.capacity() * 8
            + self.len.capacity() * 4
            + self.j.capacity() * 4
            + self.dr.capacity() * std::mem::size_of::<Vector<D>>()
            + self.r.capacity() * 8
            + self.measured.as_ref().map_or(0, |(_, at)| {
                at.capacity() * std::mem::size_of::<Vector<D>>()
            })
    }

    /// Pair index range of particle `i`.
    #[inline(always)]
    pub fn range(&self, i: usize) -> std::ops::Range<usize> {
        self.start[i]..self.start[i] + self.len[i] as usize
    }
}

/// Sets `v` to `n` elements, writing only the new ones: a list that grows takes exactly the
/// room it needs (not double), and one that keeps its size writes nothing before it is filled.
fn resize_exact<T: Clone>(v: &mut Vec<T>, n: usize, value: T) {
    if n > v.capacity() {
        v.reserve_exact(n - v.len());
    }
    v.resize(n, value);
}
