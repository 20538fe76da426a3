//! Block compressed sparse rows with `D × D` dense blocks.
//!
//! One block row per unknown particle, one block per (particle, neighbour) pair: the natural
//! layout of the L-NIIPS matrix (paper Eq. 14), whose entries are `D × D` Hessian blocks.
//! Blocks are [`Matrix<D>`] (row-major), so block `k` of row `i` in column `c` multiplies
//! `x[c·D .. c·D + D]` into `y[i·D .. i·D + D]`.

use rayon::prelude::*;

use super::LinOp;
use crate::math::Matrix;

/// What [`BlockCsr::from_parts`] or [`BlockCsr::push_row`] found wrong with its input.
#[derive(Clone, Debug, thiserror::Error, PartialEq, Eq)]
pub enum BlockCsrError {
    /// `row_start` is empty; it needs one entry more than the number of block rows.
    #[error("row_start is empty (it needs nblock_rows + 1 entries)")]
    EmptyRowStart,
    /// `row_start[0]` is not 0.
    #[error("row_start[0] = {found}, expected 0")]
    RowStartNotZero {
        /// The value found.
        found: usize,
    },
    /// `row_start` decreases at `row`: `row_start[row + 1] < row_start[row]`.
    #[error("row_start decreases at block row {row}: {start} > {end}")]
    RowStartDecreasing {
        /// The block row.
        row: usize,
        /// `row_start[row]`.
        start: usize,
        /// `row_start[row + 1]`.
        end: usize,
    },
    /// The last entry of `row_start` differs from the number of blocks.
    #[error("row_start ends at {end} but there are {ncol} column indices")]
    RowStartEnd {
        /// Last entry of `row_start`.
        end: usize,
        /// Length of the column index array.
        ncol: usize,
    },
    /// The column index and block arrays differ in length.
    #[error("{ncol} column indices but {nblocks} blocks")]
    LengthMismatch {
        /// Length of the column index array.
        ncol: usize,
        /// Length of the block array.
        nblocks: usize,
    },
    /// A block column index is not below the number of block columns.
    #[error("block {index} has column {col}, not below nblock_cols = {nblock_cols}")]
    ColumnOutOfRange {
        /// Position of the block in the arrays (or in the row given to `push_row`).
        index: usize,
        /// Its column.
        col: u32,
        /// The number of block columns.
        nblock_cols: usize,
    },
}

/// A sparse matrix of `D × D` dense blocks in compressed sparse row form.
///
/// Block row `i` holds the blocks `blocks[row_start[i] .. row_start[i + 1]]` in block columns
/// `col[..]` of the same range. Columns within a row need not be sorted; repeated columns add.
/// The matrix has `nblock_rows · D` scalar rows and `nblock_cols · D` scalar columns; on one
/// rank both are the number of unknown particles, on several ranks a rank holds its own rows
/// and the columns index the gathered global vector.
#[derive(Clone, Debug, PartialEq)]
pub struct BlockCsr<const D: usize> {
    row_start: Vec<usize>,
    col: Vec<u32>,
    blocks: Vec<Matrix<D>>,
    nblock_cols: usize,
}

impl<const D: usize> BlockCsr<D> {
    /// An empty matrix (no block rows yet) with `nblock_cols` block columns; add rows with
    /// [`push_row`](Self::push_row).
    pub fn new(nblock_cols: usize) -> Self {
        Self::with_capacity(nblock_cols, 0, 0)
    }

    /// Like [`new`](Self::new), with room reserved for `rows` block rows and `nnz` blocks.
    pub fn with_capacity(nblock_cols: usize, rows: usize, nnz: usize) -> Self {
        let mut row_start = Vec::with_capacity(rows + 1);
        row_start.push(0);
        BlockCsr {
            row_start,
            col: Vec::with_capacity(nnz),
            blocks: Vec::with_capacity(nnz),
            nblock_cols,
        }
    }

    /// Appends one block row with the given `(block column, block)` entries.
    ///
    /// On a column not below `nblock_cols` the matrix is left unchanged and the error names
    /// the entry's position in `entries`.
    pub fn push_row(&mut self, entries: &[(u32, Matrix<D>)]) -> Result<(), BlockCsrError> {
        if let Some((index, &(col, _))) = entries
            .iter()
            .enumerate()
            .find(|(_, (c, _))| *c as usize >= self.nblock_cols)
        {
            return Err(BlockCsrError::ColumnOutOfRange {
                index,
                col,
                nblock_cols: self.nblock_cols,
            });
        }
        self.col.extend(entries.iter().map(|e| e.0));
        self.blocks.extend(entries.iter().map(|e| e.1));
        self.row_start.push(self.col.len());
        Ok(())
    }

    /// Builds the matrix from its three arrays (for threaded assembly, where the caller fills
    /// them in parallel). Checks that `row_start` starts at 0, never decreases and ends at the
    /// number of blocks, that `col` and `blocks` have equal lengths, and that every column is
    /// below `nblock_cols`; returns the first violation found, never panics.
    pub fn from_parts(
        row_start: Vec<usize>,
        col: Vec<u32>,
        blocks: Vec<Matrix<D>>,
        nblock_cols: usize,
    ) -> Result<Self, BlockCsrError> {
        let (&first, &last) = match (row_start.first(), row_start.last()) {
            (Some(f), Some(l)) => (f, l),
            _ => return Err(BlockCsrError::EmptyRowStart),
        };
        if first != 0 {
            return Err(BlockCsrError::RowStartNotZero { found: first });
        }
        if let Some(row) = row_start.windows(2).position(|w| w[1] < w[0]) {
            return Err(BlockCsrError::RowStartDecreasing {
                row,
                start: row_start[row],
                end: row_start[row + 1],
            });
        }
        if col.len() != blocks.len() {
            return Err(BlockCsrError::LengthMismatch {
                ncol: col.len(),
                nblocks: blocks.len(),
            });
        }
        if last != col.len() {
            return Err(BlockCsrError::RowStartEnd {
                end: last,
                ncol: col.len(),
            });
        }
        if let Some(index) = col.iter().position(|&c| c as usize >= nblock_cols) {
            return Err(BlockCsrError::ColumnOutOfRange {
                index,
                col: col[index],
                nblock_cols,
            });
        }
        Ok(BlockCsr {
            row_start,
            col,
            blocks,
            nblock_cols,
        })
    }

    /// The three arrays and the number of block columns (what [`Self::from_parts`] takes).
    pub fn into_parts(self) -> (Vec<usize>, Vec<u32>, Vec<Matrix<D>>, usize) {
        (self.row_start, self.col, self.blocks, self.nblock_cols)
    }

    /// Number of block rows.
    pub fn nblock_rows(&self) -> usize {
        self.row_start.len() - 1
    }

    /// Number of block columns.
    pub fn nblock_cols(&self) -> usize {
        self.nblock_cols
    }

    /// Number of stored blocks.
    pub fn nnz_blocks(&self) -> usize {
        self.blocks.len()
    }

    /// Row starts (`nblock_rows + 1` entries, from 0 to `nnz_blocks`).
    pub fn row_start(&self) -> &[usize] {
        &self.row_start
    }

    /// Block column of each stored block.
    pub fn cols(&self) -> &[u32] {
        &self.col
    }

    /// The stored blocks.
    pub fn blocks(&self) -> &[Matrix<D>] {
        &self.blocks
    }

    /// The stored blocks, to change values in place (the sparsity pattern stays fixed).
    pub fn blocks_mut(&mut self) -> &mut [Matrix<D>] {
        &mut self.blocks
    }

    /// Heap and inline bytes held by the matrix (allocated capacity, not just length).
    pub fn memory_bytes(&self) -> usize {
        std::mem::size_of::<Self>()
            + self.row_start.capacity() * std::mem::size_of::<usize>()
            + self.col.capacity() * std::mem::size_of::<u32>()
            + self.blocks.capacity() * std::mem::size_of::<Matrix<D>>()
    }

    /// The matrix as a dense row-major `nrows × ncols` array (for tests and small systems).
    pub fn to_dense(&self) -> Vec<f64> {
        let ncols = self.nblock_cols * D;
        let mut a = vec![0.0; self.nblock_rows() * D * ncols];
        for i in 0..self.nblock_rows() {
            for k in self.row_start[i]..self.row_start[i + 1] {
                let c = self.col[k] as usize;
                for r in 0..D {
                    for s in 0..D {
                        a[(i * D + r) * ncols + c * D + s] += self.blocks[k].0[r][s];
                    }
                }
            }
        }
        a
    }
}

impl<const D: usize> LinOp for BlockCsr<D> {
    fn nrows(&self) -> usize {
        self.nblock_rows() * D
    }

    fn ncols(&self) -> usize {
        self.nblock_cols * D
    }

    /// `y = A x`, threaded over block rows. Each block row is a gather
    /// `y_i = Σ_b A_ib x_b` summed in storage order by one thread, so the result is
    /// bit-identical for any number of threads.
    ///
    /// # Panics
    /// If `x.len() != ncols()` or `y.len() != nrows()`.
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        assert_eq!(
            x.len(),
            self.ncols(),
            "BlockCsr::apply: x has the wrong length"
        );
        assert_eq!(
            y.len(),
            self.nrows(),
            "BlockCsr::apply: y has the wrong length"
        );
        if D == 0 {
            return;
        }
        y.par_chunks_mut(D)
            .enumerate()
            .with_min_len(64)
            .for_each(|(i, yi)| {
                let (start, end) = (self.row_start[i], self.row_start[i + 1]);
                let mut acc = [0.0; D];
                for (blk, &c) in self.blocks[start..end].iter().zip(&self.col[start..end]) {
                    let xb = &x[c as usize * D..c as usize * D + D];
                    for r in 0..D {
                        let mut s = 0.0;
                        for q in 0..D {
                            s += blk.0[r][q] * xb[q];
                        }
                        acc[r] += s;
                    }
                }
                yi.copy_from_slice(&acc);
            });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::linalg::test_util::{dense_mul, random_matrix, random_vec};
    use crate::parallel::with_threads;

    fn apply_matches_dense<const D: usize>() {
        let m = random_matrix::<D>(37, 4, 0.0, 11 + D as u64);
        assert_eq!(m.nblock_rows(), 37);
        assert!(m.nnz_blocks() > 3 * 37 - 2);
        let x = random_vec(m.ncols(), 5);
        let mut y = vec![f64::NAN; m.nrows()];
        m.apply(&x, &mut y);
        let yd = dense_mul(&m.to_dense(), m.ncols(), &x);
        for (a, b) in y.iter().zip(&yd) {
            assert!((a - b).abs() <= 1e-13 * (1.0 + b.abs()), "{a} vs {b}");
        }
    }

    #[test]
    fn apply_matches_dense_2d() {
        apply_matches_dense::<2>();
    }

    #[test]
    fn apply_matches_dense_3d() {
        apply_matches_dense::<3>();
    }

    #[test]
    fn rectangular_apply_matches_dense() {
        // A rank's rows: 5 block rows reading a 12-block global vector.
        let mut m = BlockCsr::<3>::new(12);
        let mut rng = crate::linalg::test_util::Lcg(9);
        for i in 0..5u32 {
            let entries: Vec<_> = [i, i + 6, 11]
                .iter()
                .map(|&c| (c, crate::linalg::test_util::random_block::<3>(&mut rng)))
                .collect();
            m.push_row(&entries).unwrap();
        }
        assert_eq!((m.nrows(), m.ncols()), (15, 36));
        let x = random_vec(36, 1);
        let mut y = vec![0.0; 15];
        m.apply(&x, &mut y);
        let yd = dense_mul(&m.to_dense(), 36, &x);
        for (a, b) in y.iter().zip(&yd) {
            assert!((a - b).abs() <= 1e-13 * (1.0 + b.abs()));
        }
    }

    #[test]
    fn apply_is_bitwise_thread_independent() {
        let m = random_matrix::<3>(3000, 6, 0.0, 21);
        let x = random_vec(m.ncols(), 22);
        let run = |t| {
            with_threads(t, || {
                let mut y = vec![0.0; m.nrows()];
                m.apply(&x, &mut y);
                y
            })
        };
        let (y1, y2, y4) = (run(1), run(2), run(4));
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&y1), bits(&y2));
        assert_eq!(bits(&y1), bits(&y4));
    }

    #[test]
    fn from_parts_round_trips() {
        let m = random_matrix::<2>(20, 3, 1.0, 7);
        let back = BlockCsr::<2>::from_parts(
            m.row_start().to_vec(),
            m.cols().to_vec(),
            m.blocks().to_vec(),
            m.nblock_cols(),
        )
        .unwrap();
        assert_eq!(back.to_dense(), m.to_dense());
        assert!(m.memory_bytes() >= m.nnz_blocks() * (4 + 32));
    }

    #[test]
    fn from_parts_rejects_bad_input() {
        let b = Matrix::<2>::identity();
        let ok = |rs: Vec<usize>, c: Vec<u32>, n: usize, nc: usize| {
            BlockCsr::<2>::from_parts(rs, c, vec![b; n], nc)
        };
        assert!(ok(vec![0, 1, 3], vec![0, 1, 0], 3, 2).is_ok());
        assert!(ok(vec![0], vec![], 0, 0).is_ok());
        assert_eq!(
            ok(vec![], vec![], 0, 2).unwrap_err(),
            BlockCsrError::EmptyRowStart
        );
        assert_eq!(
            ok(vec![1, 1, 3], vec![0, 1, 0], 3, 2).unwrap_err(),
            BlockCsrError::RowStartNotZero { found: 1 }
        );
        assert_eq!(
            ok(vec![0, 2, 1, 3], vec![0, 1, 0], 3, 2).unwrap_err(),
            BlockCsrError::RowStartDecreasing {
                row: 1,
                start: 2,
                end: 1
            }
        );
        assert_eq!(
            ok(vec![0, 1, 2], vec![0, 1, 0], 3, 2).unwrap_err(),
            BlockCsrError::RowStartEnd { end: 2, ncol: 3 }
        );
        assert_eq!(
            ok(vec![0, 1, 3], vec![0, 1, 0], 2, 2).unwrap_err(),
            BlockCsrError::LengthMismatch {
                ncol: 3,
                nblocks: 2
            }
        );
        assert_eq!(
            ok(vec![0, 1, 3], vec![0, 2, 0], 3, 2).unwrap_err(),
            BlockCsrError::ColumnOutOfRange {
                index: 1,
                col: 2,
                nblock_cols: 2
            }
        );
    }

    #[test]
    fn push_row_rejects_out_of_range_column() {
        let mut m = BlockCsr::<3>::new(2);
        let b = Matrix::<3>::identity();
        m.push_row(&[(0, b), (1, b)]).unwrap();
        assert_eq!(
            m.push_row(&[(1, b), (2, b)]).unwrap_err(),
            BlockCsrError::ColumnOutOfRange {
                index: 1,
                col: 2,
                nblock_cols: 2
            }
        );
        assert_eq!((m.nblock_rows(), m.nnz_blocks()), (1, 2));
    }
}
