//! Block-Jacobi right preconditioning of [`bicgstab`] (case key `shifting.preconditioner`).
//!
//! Why it exists: on the Pelton bucket the unpreconditioned BiCGSTAB of the paper's
//! Algorithm 1 ends every solve at its 100 iterations far from the tolerance
//! (`docs/validation.md`), and one guess was the spread of the diagonal blocks next to a free
//! surface (a particle with half its support missing against one in the bulk). Measured, it
//! halves the iterations of the 2D cup's solves but does not help the bucket's, so it is not
//! the default. With
//! `M = blockdiag(A_ii)` the solver works on `A M⁻¹ y = b` and returns `x = M⁻¹ y`: a right
//! preconditioner leaves the residual `b − A x` the one tested against the tolerance, so
//! `tol` means what it means without it. `M⁻¹` is applied to this rank's entries before the
//! product's gather, so on several ranks it needs no communication of its own.

use super::{bicgstab, BlockCsr, Error, Info, LinOp, Params};
use crate::math::Matrix;
use crate::parallel::Communicator;
use rayon::prelude::*;

/// Which preconditioner the shifting's BiCGSTAB uses (case key `shifting.preconditioner`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Preconditioner {
    /// None: the paper's Algorithm 1.
    #[default]
    None,
    /// The inverses of the matrix's `D × D` diagonal blocks, applied on the right.
    BlockJacobi,
}

/// The inverted diagonal blocks of a block matrix, one per block row.
#[derive(Clone, Debug)]
pub struct BlockJacobi<const D: usize> {
    inv: Vec<Matrix<D>>,
    /// Rows whose diagonal block was singular (or missing) and left unpreconditioned.
    pub singular: usize,
}

impl<const D: usize> BlockJacobi<D> {
    /// From the rows of `a`: row `r`'s diagonal block is the sum of its blocks in column
    /// `own(r)` (a row may hold its own column twice: the symmetry planes' folded ghosts).
    /// A singular block gives the identity: that row is left as it is.
    pub fn from_rows(a: &BlockCsr<D>, own: impl Fn(usize) -> u32 + Sync) -> Self {
        let (start, cols, blocks) = (a.row_start(), a.cols(), a.blocks());
        let inv: Vec<Option<Matrix<D>>> = (0..a.nblock_rows())
            .into_par_iter()
            .map(|r| {
                let c = own(r);
                let mut d = Matrix::<D>::ZERO;
                for k in start[r]..start[r + 1] {
                    if cols[k] == c {
                        d += blocks[k];
                    }
                }
                d.inverse()
            })
            .collect();
        let singular = inv.iter().filter(|m| m.is_none()).count();
        let inv = inv
            .into_iter()
            .map(|m| m.unwrap_or_else(Matrix::identity))
            .collect();
        Self { inv, singular }
    }

    /// `v ← M⁻¹ v` over this rank's rows.
    pub fn apply_in_place(&self, v: &mut [f64]) {
        assert_eq!(v.len(), self.inv.len() * D, "block Jacobi: wrong length");
        v.par_chunks_mut(D).zip(&self.inv).for_each(|(c, m)| {
            let mut x = crate::math::Vector::<D>::ZERO;
            x.0.copy_from_slice(c);
            c.copy_from_slice(&m.mul_vec(&x).0);
        });
    }
}

/// `A M⁻¹`: the product of `op` after `M⁻¹` on this rank's entries.
struct Right<'a, const D: usize> {
    op: &'a dyn LinOp,
    m: &'a BlockJacobi<D>,
}

impl<const D: usize> LinOp for Right<'_, D> {
    fn nrows(&self) -> usize {
        self.op.nrows()
    }
    fn ncols(&self) -> usize {
        self.op.ncols()
    }
    fn apply(&self, x: &[f64], y: &mut [f64]) {
        self.op.apply(x, y);
    }
    fn gather(&self, comm: &dyn Communicator, local: &[f64], out: &mut Vec<f64>) {
        let mut t = local.to_vec();
        self.m.apply_in_place(&mut t);
        self.op.gather(comm, &t, out);
    }
}

/// [`bicgstab`] on `A M⁻¹ y = b`, returning `x = M⁻¹ y` (also on an error: the last iterate,
/// as [`bicgstab`] leaves it). The residual reported is that of `A x = b`.
///
/// # Errors
/// Those of [`bicgstab`].
pub fn bicgstab_right<const D: usize>(
    op: &dyn LinOp,
    m: &BlockJacobi<D>,
    b: &[f64],
    x: &mut [f64],
    params: &Params,
    comm: &dyn Communicator,
) -> Result<Info, Error> {
    let solved = bicgstab(&Right { op, m }, b, x, params, comm);
    m.apply_in_place(x);
    solved
}

#[cfg(test)]
mod tests {
    use super::super::test_util::{dense_solve, random_matrix, random_vec};
    use super::*;
    use crate::parallel::SerialComm;

    /// The preconditioned solve reaches the direct solve's solution, and on a system with
    /// badly scaled rows in fewer iterations than the plain one.
    #[test]
    fn block_jacobi_solves_as_the_direct_solver_in_fewer_iterations() {
        let n = 40;
        let a0: BlockCsr<3> = random_matrix(n, 6, 1.0, 7);
        // Scale the block rows over four orders of magnitude.
        let (start, cols, mut blocks, nc) = a0.clone().into_parts();
        for r in 0..n {
            let s = 10f64.powf(4.0 * r as f64 / n as f64 - 2.0);
            for b in &mut blocks[start[r]..start[r + 1]] {
                *b = *b * s;
            }
        }
        let a = BlockCsr::from_parts(start, cols, blocks, nc).unwrap();
        let b = random_vec(3 * n, 11);
        let exact = dense_solve(&a.to_dense(), &b);
        let params = Params {
            tol: 1e-10,
            max_iter: 1000,
            ..Default::default()
        };
        let m = BlockJacobi::from_rows(&a, |r| r as u32);
        assert_eq!(m.singular, 0);
        let mut xp = vec![0.0; 3 * n];
        let ip = bicgstab_right(&a, &m, &b, &mut xp, &params, &SerialComm).unwrap();
        let mut x = vec![0.0; 3 * n];
        let i = bicgstab(&a, &b, &mut x, &params, &SerialComm);
        let err = |x: &[f64]| {
            x.iter()
                .zip(&exact)
                .map(|(a, b)| (a - b).abs())
                .fold(0.0, f64::max)
                / exact.iter().fold(0.0f64, |s, v| s.max(v.abs()))
        };
        assert!(err(&xp) < 1e-8, "preconditioned error {}", err(&xp));
        let plain = i.map(|i| i.iterations).unwrap_or(usize::MAX);
        assert!(ip.iterations < plain, "{} against {plain}", ip.iterations);
    }

    /// A singular diagonal block leaves its row unpreconditioned (identity), counted.
    #[test]
    fn a_singular_diagonal_block_is_left_alone() {
        let mut a = BlockCsr::<2>::new(2);
        a.push_row(&[(0, Matrix::ZERO), (1, Matrix::identity())])
            .unwrap();
        a.push_row(&[(0, Matrix::identity()), (1, Matrix::identity() * 4.0)])
            .unwrap();
        let m = BlockJacobi::from_rows(&a, |r| r as u32);
        assert_eq!(m.singular, 1);
        let mut v = vec![1.0, 2.0, 4.0, 8.0];
        m.apply_in_place(&mut v);
        assert_eq!(v, vec![1.0, 2.0, 1.0, 2.0]);
    }
}
