//! A row-distributed block matrix whose product exchanges only the entries its rows read
//! (the halo), like PETSc's MPIAIJ: the default product of the distributed BiCGSTAB, where
//! Algorithm 1 as printed gathers the whole vector on every rank before every product
//! ([`BlockCsr`] with global columns, kept as the reference).
//!
//! Set-up, once per matrix: the row partition from every rank's row count; the columns a
//! rank's rows read outside its own rows, sorted, become its halo, after its own rows in the
//! local vector `[owned | halo]`; each owner is told which of its rows to send. Product: every
//! rank sends those rows of its vector, receives its halo in rank order, and multiplies.

use super::{BlockCsr, BlockCsrError, LinOp};
use crate::parallel::Communicator;
use rayon::prelude::*;

/// What [`HaloCsr::new`] found wrong with its input.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum Error {
    /// The ranks' row counts do not add up to the matrix's number of block columns.
    #[error("the ranks hold {rows} block rows in all but the matrix has {cols} block columns")]
    Partition {
        /// Block rows over all ranks.
        rows: usize,
        /// Block columns of this rank's matrix.
        cols: usize,
    },
    /// The remapped matrix was inconsistent (a bug, reported rather than hidden).
    #[error(transparent)]
    Matrix(#[from] BlockCsrError),
}

/// Who sends which rows before every product of a row-distributed operator: the halo
/// exchange shared by [`HaloCsr`] and the shifting's matrix-free product.
#[derive(Clone, Debug, PartialEq)]
pub struct HaloPlan {
    owned: usize,
    /// `send[r]`: the owned block rows rank `r` reads, in the order it expects them.
    send: Vec<Vec<u32>>,
    /// Halo blocks received from each rank, in rank order.
    recv: Vec<usize>,
    /// The global rows of the halo, sorted (their order in `[owned | halo]`).
    halo: Vec<u32>,
    /// This rank's global rows.
    lo: usize,
}

impl HaloPlan {
    /// The plan of this rank's `rows` block rows of a square operator of global block columns
    /// (rank `r` owns the consecutive rows after those of ranks `0..r`) whose rows read the
    /// global block columns `columns` (any order, repeats allowed). `ncols` is the operator's
    /// number of block columns. Collective: every rank calls it at the same point.
    ///
    /// # Errors
    /// [`Error::Partition`] when the ranks' rows do not add up to `ncols` (every rank reports
    /// it, since every rank sees the same counts).
    pub fn new(
        rows: usize,
        ncols: usize,
        columns: impl Iterator<Item = u32>,
        comm: &dyn Communicator,
    ) -> Result<Self, Error> {
        let counts = comm.all_gather_count(rows);
        let total: usize = counts.iter().sum();
        if total != ncols {
            return Err(Error::Partition {
                rows: total,
                cols: ncols,
            });
        }
        let mut starts = Vec::with_capacity(counts.len() + 1);
        starts.push(0usize);
        for c in &counts {
            starts.push(starts.last().unwrap() + c);
        }
        let (lo, hi) = (starts[comm.rank()], starts[comm.rank() + 1]);
        let mut halo: Vec<u32> = columns
            .filter(|&c| !(lo..hi).contains(&(c as usize)))
            .collect();
        halo.sort_unstable();
        halo.dedup();
        // Sorted global columns are grouped by owner, in rank order: the order of receipt.
        let mut want = vec![Vec::new(); counts.len()];
        for &c in &halo {
            let owner = starts.partition_point(|&s| s <= c as usize) - 1;
            want[owner].push(c - starts[owner] as u32);
        }
        let recv = want.iter().map(Vec::len).collect();
        let send = comm.exchange_indices(&want);
        Ok(Self {
            owned: hi - lo,
            send,
            recv,
            halo,
            lo,
        })
    }

    /// This rank's block rows.
    pub fn owned(&self) -> usize {
        self.owned
    }

    /// Halo blocks this rank receives before every product.
    pub fn halo_len(&self) -> usize {
        self.recv.iter().sum()
    }

    /// The slot of global block column `c` in `[owned | halo]`.
    ///
    /// # Panics
    /// If `c` is neither owned nor among the columns the plan was built from.
    pub fn slot(&self, c: u32) -> u32 {
        self.try_slot(c).expect("a column the plan was built from")
    }

    /// [`Self::slot`], or `None` for a column neither owned nor read.
    pub fn try_slot(&self, c: u32) -> Option<u32> {
        let c = c as usize;
        if (self.lo..self.lo + self.owned).contains(&c) {
            Some((c - self.lo) as u32)
        } else {
            self.halo
                .binary_search(&(c as u32))
                .ok()
                .map(|k| (self.owned + k) as u32)
        }
    }

    /// `[local | halo]` of `D`-blocks: the owned entries, then the rows of other ranks this
    /// rank reads, received in rank order.
    pub fn gather<const D: usize>(
        &self,
        comm: &dyn Communicator,
        local: &[f64],
        out: &mut Vec<f64>,
    ) {
        let packed: Vec<Vec<f64>> = self
            .send
            .iter()
            .map(|rows| {
                rows.iter()
                    .flat_map(|&b| &local[b as usize * D..b as usize * D + D])
                    .copied()
                    .collect()
            })
            .collect();
        let received = comm.exchange(&packed);
        out.clear();
        out.extend_from_slice(local);
        for (r, values) in received.iter().enumerate() {
            debug_assert_eq!(values.len(), self.recv[r] * D);
            out.extend_from_slice(values);
        }
    }
}

/// This rank's block rows with columns renumbered to `[owned | halo]`, and the exchange plan.
#[derive(Clone, Debug, PartialEq)]
pub struct HaloCsr<const D: usize> {
    local: BlockCsr<D>,
    plan: HaloPlan,
}

impl<const D: usize> HaloCsr<D> {
    /// The local rows back (with their columns renumbered as the product reads them), for
    /// their arrays to be reused.
    pub fn into_local(self) -> BlockCsr<D> {
        self.local
    }

    /// From this rank's block rows of a square matrix whose block columns are global (rank
    /// `r` owns the consecutive rows after those of ranks `0..r`). Collective: every rank calls
    /// it at the same point.
    ///
    /// # Errors
    /// [`Error::Partition`] when the ranks' rows do not add up to the number of columns (every
    /// rank reports it, since every rank sees the same counts).
    pub fn new(rows: BlockCsr<D>, comm: &dyn Communicator) -> Result<Self, Error> {
        let plan = HaloPlan::new(
            rows.nblock_rows(),
            rows.nblock_cols(),
            rows.cols().iter().copied(),
            comm,
        )?;
        // The blocks move over as they are (no copy of the matrix); the columns are renumbered.
        let (row_start, mut cols, blocks, _) = rows.into_parts();
        cols.par_iter_mut().for_each(|c| *c = plan.slot(*c));
        let local = BlockCsr::from_parts(row_start, cols, blocks, plan.owned + plan.halo_len())?;
        Ok(HaloCsr { local, plan })
    }

    /// Halo blocks this rank receives before every product.
    pub fn halo_len(&self) -> usize {
        self.plan.halo_len()
    }

    /// The local matrix over `[owned | halo]`.
    pub fn local(&self) -> &BlockCsr<D> {
        &self.local
    }
}

impl<const D: usize> LinOp for HaloCsr<D> {
    fn nrows(&self) -> usize {
        self.plan.owned * D
    }

    fn ncols(&self) -> usize {
        self.local.ncols()
    }

    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.local.apply(x, y);
    }

    /// `[local | halo]` ([`HaloPlan::gather`]).
    fn gather(&self, comm: &dyn Communicator, local: &[f64], out: &mut Vec<f64>) {
        self.plan.gather::<D>(comm, local, out);
    }
}
