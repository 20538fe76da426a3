//! The product with the shifting matrix of paper Eq. (14) without storing it: each product
//! recomputes the coupling blocks `hΔ ω_j H_ij` from the neighbour list's `dr` and `r`, and
//! only the diagonal blocks are kept (one per unknown).
//!
//! Why: the stored matrix holds a `D × D` block and a column index for every pair of flagged
//! particles, 76 bytes a pair in 3D, about 2.5 times the neighbour list it is built from. A
//! product reads a pair's 36 bytes of list instead of its 76 bytes of block, and recomputes
//! the Wendland Hessian (a few dozen flops); at 250 pairs a particle that is the difference
//! between the paper's 10⁶-particle cube fitting in this machine's memory or not.
//!
//! The diagonal blocks come from the assembly's arithmetic ([`RowTerms`]); a coupling block is
//! applied as `H x = a x + b (dr·x) dr` with the kernel's closed-form coefficients
//! ([`Kernel::hessian_coefficients`]: no division), in the stored product's order (diagonal
//! first, then the neighbours in list order). The product is the stored matrix's to rounding
//! (about 1e-16 of its largest entry) and bit-identical for any number of threads. Forming the
//! block as the assembly does instead would give the stored product bit for bit, at twice the
//! cost of the product (measured: 0.33 against 0.17 s per product on the 50³ cube, 2 threads).
//! On ranks the columns are global unknowns and the product exchanges only the halo
//! ([`HaloPlan`], as [`HaloCsr`](crate::linalg::HaloCsr)).

use super::jacobian::{MatrixChoice, RowTerms};
use super::localisation::NOT_FLAGGED;
use crate::kernel::Kernel;
use crate::linalg::{HaloError, HaloPlan, LinOp};
use crate::math::{Matrix, Vector};
use crate::neighbors::{NeighborList, WallList};
use crate::parallel::Communicator;
use crate::symmetry::Symmetry;
use crate::walls::Walls;
use rayon::prelude::*;
use std::sync::Mutex;

/// Which product the BiCGSTAB of the shifting uses (case key `shifting.product`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Product {
    /// Assemble the matrix once per Newton iteration, then multiply by it.
    #[default]
    Stored,
    /// Recompute the blocks in every product ([`MatrixFree`]); the same iterates to rounding.
    MatrixFree,
}

/// The arrays a [`MatrixFree`] keeps, handed back for the next Newton iteration's operator.
pub type FreeArrays<const D: usize> = (Vec<Matrix<D>>, Vec<u32>);

/// The scaled shifting operator over the flagged particles of one Newton iteration.
pub struct MatrixFree<'a, const D: usize, K> {
    nl: &'a NeighborList<D>,
    terms: RowTerms<'a, D, K>,
    flagged: &'a [u32],
    /// Scaled diagonal block of each flagged row.
    diag: Vec<Matrix<D>>,
    /// For every row of the list's index space, where the product reads its unknown in `x`
    /// (the global unknown on one rank, its `[owned | halo]` slot on ranks; a ghost's is its
    /// source's), or [`NOT_FLAGGED`].
    slot: Vec<u32>,
    /// Block columns of `x`.
    ncols: usize,
    /// Block entries of the operator (diagonal and coupling blocks), as the stored matrix
    /// would hold them.
    blocks: usize,
    plan: Option<HaloPlan>,
    /// What a product reads of each neighbour row, gathered once per product (reused).
    columns: Mutex<Vec<Column<D>>>,
}

/// A neighbour row's data in one product: its unknown of `x` (a ghost's reflected from its
/// source's), its volume times the scale, whether it is flagged, and its position where the
/// list is lean. One gather of 64 bytes (in 3D, one cache line) a pair instead of four from
/// four arrays: at the paper's 10⁶-particle cube 9.5 instead of 13.5 s of BiCGSTAB an
/// iteration, with the same bits.
#[derive(Clone, Copy)]
struct Column<const D: usize> {
    x: [f64; D],
    at: Vector<D>,
    w: f64,
    flagged: bool,
}

impl<const D: usize> Default for Column<D> {
    fn default() -> Self {
        Self {
            x: [0.0; D],
            at: Vector::ZERO,
            w: 0.0,
            flagged: false,
        }
    }
}

impl<'a, const D: usize, K: Kernel<D>> MatrixFree<'a, D, K> {
    /// The operator of [`super::assemble_with_ghosts`] with the same arguments, on one rank:
    /// its unknowns are the `flagged` rows, numbered by `index`.
    #[allow(clippy::too_many_arguments)]
    pub fn new(
        nl: &'a NeighborList<D>,
        walls: Option<(&'a WallList<D>, &'a Walls<D>)>,
        kernel: &'a K,
        vol: &'a [f64],
        index: &'a [u32],
        flagged: &'a [u32],
        choice: MatrixChoice,
        dx: f64,
        ghosts: Option<&'a Symmetry<D>>,
        reuse: FreeArrays<D>,
    ) -> Self {
        let terms = RowTerms::new(walls, kernel, vol, index, choice, dx, ghosts);
        let (mut diag, mut slot) = reuse;
        let rows: Vec<(Matrix<D>, usize)> = flagged
            .par_iter()
            .map(|&i| {
                let mut coupled = 0;
                let d = terms.row(nl, i as usize, |_, _, _, _| coupled += 1);
                (d, coupled)
            })
            .collect();
        diag.clear();
        diag.extend(rows.iter().map(|r| r.0));
        let blocks = flagged.len() + rows.iter().map(|r| r.1).sum::<usize>();
        slot.clear();
        slot.extend((0..index.len()).map(|j| terms.column(j).0));
        Self {
            nl,
            terms,
            flagged,
            diag,
            slot,
            ncols: flagged.len(),
            blocks,
            plan: None,
            columns: Mutex::new(Vec::new()),
        }
    }

    /// [`Self::new`] on one rank of a distributed call: `index` holds global unknowns (rank
    /// `r`'s after those of ranks `0..r`, `unknowns` in all), and the product reads `x` as
    /// `[owned | halo]`, the halo exchanged before every product. Collective.
    ///
    /// # Errors
    /// [`HaloError::Partition`] when the ranks' unknowns do not add up to `unknowns`.
    #[allow(clippy::too_many_arguments)]
    pub fn on_ranks(
        nl: &'a NeighborList<D>,
        walls: Option<(&'a WallList<D>, &'a Walls<D>)>,
        kernel: &'a K,
        vol: &'a [f64],
        index: &'a [u32],
        flagged: &'a [u32],
        choice: MatrixChoice,
        dx: f64,
        ghosts: Option<&'a Symmetry<D>>,
        unknowns: usize,
        comm: &dyn Communicator,
        reuse: FreeArrays<D>,
    ) -> Result<Self, HaloError> {
        let mut op = Self::new(
            nl, walls, kernel, vol, index, flagged, choice, dx, ghosts, reuse,
        );
        // The columns the flagged rows read (their own unknowns among them).
        let read = flagged.iter().flat_map(|&i| {
            let (nl, slot) = (op.nl, &op.slot);
            std::iter::once(slot[i as usize]).chain(
                nl.range(i as usize)
                    .map(move |p| slot[nl.j[p] as usize])
                    .filter(|&c| c != NOT_FLAGGED),
            )
        });
        let plan = HaloPlan::new(flagged.len(), unknowns, read, comm)?;
        op.slot.par_iter_mut().for_each(|c| {
            if *c != NOT_FLAGGED {
                // Rows no flagged row reads are never looked up.
                *c = plan.try_slot(*c).unwrap_or(NOT_FLAGGED);
            }
        });
        op.ncols = plan.owned() + plan.halo_len();
        op.plan = Some(plan);
        Ok(op)
    }

    /// The arrays back, for the next iteration's operator.
    pub fn into_arrays(self) -> FreeArrays<D> {
        (self.diag, self.slot)
    }

    /// Block entries the stored matrix would hold.
    pub fn nnz_blocks(&self) -> usize {
        self.blocks
    }

    /// Heap bytes held (the diagonal blocks, the column slots, a product's columns).
    pub fn memory_bytes(&self) -> usize {
        let columns = self.columns.lock().map_or(0, |c| c.capacity());
        self.diag.capacity() * std::mem::size_of::<Matrix<D>>()
            + self.slot.capacity() * 4
            + columns * std::mem::size_of::<Column<D>>()
    }
}

impl<const D: usize, K: Kernel<D>> LinOp for MatrixFree<'_, D, K> {
    fn nrows(&self) -> usize {
        self.flagged.len() * D
    }

    fn ncols(&self) -> usize {
        self.ncols * D
    }

    /// `y = A x`, threaded over block rows, each summed by one thread in the stored matrix's
    /// order: bit-identical for any number of threads.
    ///
    /// # Panics
    /// If `x.len() != ncols()` or `y.len() != nrows()`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(
            x.len(),
            self.ncols(),
            "MatrixFree::apply: x has the wrong length"
        );
        assert_eq!(
            y.len(),
            self.nrows(),
            "MatrixFree::apply: y has the wrong length"
        );
        let nl = self.nl;
        let (vol, kernel, scale) = (self.terms.vol(), self.terms.kernel(), self.terms.scale());
        let measured = nl.measured_at();
        let mut guard = self.columns.lock().unwrap_or_else(|e| e.into_inner());
        let columns = &mut *guard;
        columns.resize(self.slot.len(), Column::default());
        columns.par_iter_mut().enumerate().for_each(|(j, col)| {
            let c = self.slot[j];
            col.flagged = c != NOT_FLAGGED;
            col.w = vol[j] * scale;
            if let Some((_, at)) = measured {
                col.at = at[j];
            }
            if !col.flagged {
                return;
            }
            col.x
                .copy_from_slice(&x[c as usize * D..c as usize * D + D]);
            if let Some(r) = self.terms.column(j).1 {
                // A ghost's shift is its source's reflected.
                let xj = col.x;
                for (a, v) in col.x.iter_mut().enumerate() {
                    *v = (0..D).map(|b| r.0[a][b] * xj[b]).sum();
                }
            }
        });
        let columns = &*columns;
        y.par_chunks_mut(D)
            .zip(self.flagged.par_iter().zip(&self.diag))
            .with_min_len(64)
            .for_each(|(yi, (&i, diag))| {
                let i = i as usize;
                let mut acc = [0.0; D];
                let xi = &x[self.slot[i] as usize * D..self.slot[i] as usize * D + D];
                for (r, acc) in acc.iter_mut().enumerate() {
                    let mut s = 0.0;
                    for q in 0..D {
                        s += diag.0[r][q] * xi[q];
                    }
                    *acc += s;
                }
                for p in nl.range(i) {
                    let col = &columns[nl.j[p] as usize];
                    if !col.flagged {
                        continue;
                    }
                    // hΔ ω_j H_ij x_j with H = a I + b dr⊗dr, never formed; a lean list's `dr`
                    // measured as `NeighborList::geometry` does.
                    let dr = match measured {
                        Some((domain, at)) => domain.min_image(at[i] - col.at),
                        None => nl.dr[p],
                    };
                    let (a, b) = kernel.hessian_coefficients(nl.r[p]);
                    let (dr, xj) = (&dr.0, &col.x);
                    let t = b * (0..D).map(|k| dr[k] * xj[k]).sum::<f64>();
                    for k in 0..D {
                        acc[k] += col.w * (a * xj[k] + t * dr[k]);
                    }
                }
                yi.copy_from_slice(&acc);
            });
    }

    fn gather(&self, comm: &dyn Communicator, local: &[f64], out: &mut Vec<f64>) {
        match &self.plan {
            Some(plan) => plan.gather::<D>(comm, local, out),
            None => comm.all_gather(local, out),
        }
    }
}
