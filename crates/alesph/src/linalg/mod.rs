//! Sparse linear algebra for the L-NIIPS shifting system (paper Eq. 14).
//!
//! - [`BlockCsr`]: block compressed sparse rows with `D × D` dense blocks, one block row per
//!   unknown particle; its product is threaded with rayon and bit-identical for any thread count.
//! - [`bicgstab`]: the parallel BiCGSTAB of the paper's Algorithm 1 (van der Vorst 1992), with
//!   the misprint of its line 8 corrected to `β = (ρ/ρ_old)(α/ω)` and a relative tolerance.
//!
//! - [`BlockJacobi`] and [`bicgstab_right`]: the inverted diagonal blocks as a right
//!   preconditioner (`shifting.preconditioner = "block_jacobi"`).
//! - [`HaloCsr`]: a row-distributed block matrix whose product exchanges only the halo, the
//!   entries of other ranks its rows read (the default distributed product).
//!
//! They talk to other ranks only through [`Communicator`]: every dot product is an
//! `all_reduce_sum`, and before every product [`LinOp::gather`] builds the vector the
//! product reads: the whole vector by `all_gather` (Algorithm 1's `AllGather`, the default of
//! the trait and the reference) or the local part and its halo ([`HaloCsr`]). On one rank
//! ([`SerialComm`](crate::parallel::SerialComm)) both are the identity.

mod bicgstab;
mod block_csr;
mod halo;
mod jacobi;

pub use bicgstab::{bicgstab, Error, Info, Params};
pub use block_csr::{BlockCsr, BlockCsrError};
pub use halo::{Error as HaloError, HaloCsr, HaloPlan};
pub use jacobi::{bicgstab_right, BlockJacobi, Preconditioner};

use crate::parallel::Communicator;

/// A square linear operator on this rank's rows.
pub trait LinOp: Sync {
    /// Number of local rows (scalar unknowns).
    fn nrows(&self) -> usize;
    /// Length of the global vector the product reads (== nrows on one rank).
    fn ncols(&self) -> usize;
    /// y = A x, where x is the vector built by [`gather`](Self::gather) and y has nrows entries.
    fn apply(&self, x: &[f64], y: &mut [f64]);
    /// Builds from this rank's `local` entries the vector [`apply`](Self::apply) reads
    /// (`ncols()` entries); collective. The default gathers every rank's entries in rank order
    /// (Algorithm 1's `AllGather`).
    fn gather(&self, comm: &dyn Communicator, local: &[f64], out: &mut Vec<f64>) {
        comm.all_gather(local, out);
    }
}

/// Helpers shared by the tests of this module: a tiny deterministic generator, random
/// diagonally dominant block matrices and a dense direct solver.
#[cfg(test)]
pub(crate) mod test_util {
    use super::BlockCsr;
    use crate::math::Matrix;

    /// A 64-bit linear congruential generator (Knuth's MMIX constants).
    pub struct Lcg(pub u64);

    impl Lcg {
        /// Uniform in [-1, 1).
        pub fn next(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64 * 2.0 - 1.0
        }
        /// Uniform integer in 0..n.
        pub fn below(&mut self, n: usize) -> usize {
            (((self.next() + 1.0) * 0.5 * n as f64) as usize).min(n - 1)
        }
    }

    /// A random block.
    pub fn random_block<const D: usize>(rng: &mut Lcg) -> Matrix<D> {
        let mut m = Matrix::<D>::ZERO;
        for a in 0..D {
            for b in 0..D {
                m.0[a][b] = rng.next();
            }
        }
        m
    }

    /// A random non-symmetric block matrix of `nb` block rows: neighbours `i ± 1` plus
    /// `extra` random columns per row. With `dominance > 0` the diagonal block gets
    /// `dominance × (row sum of |entries| + 1)` added on its diagonal (strict diagonal
    /// dominance for `dominance ≥ 1`); `dominance = 0` leaves the matrix as drawn.
    pub fn random_matrix<const D: usize>(
        nb: usize,
        extra: usize,
        dominance: f64,
        seed: u64,
    ) -> BlockCsr<D> {
        let mut rng = Lcg(seed);
        let mut m = BlockCsr::<D>::new(nb);
        for i in 0..nb {
            let mut cols = vec![i];
            if i > 0 {
                cols.push(i - 1);
            }
            if i + 1 < nb {
                cols.push(i + 1);
            }
            for _ in 0..extra {
                let c = rng.below(nb);
                if !cols.contains(&c) {
                    cols.push(c);
                }
            }
            let mut entries: Vec<(u32, Matrix<D>)> = cols
                .iter()
                .map(|&c| (c as u32, random_block::<D>(&mut rng)))
                .collect();
            if dominance > 0.0 {
                for a in 0..D {
                    let sum: f64 = entries
                        .iter()
                        .map(|(_, b)| b.0[a].iter().map(|x| x.abs()).sum::<f64>())
                        .sum();
                    entries[0].1 .0[a][a] += dominance * (sum + 1.0);
                }
            }
            m.push_row(&entries).unwrap();
        }
        m
    }

    /// A random vector of length n.
    pub fn random_vec(n: usize, seed: u64) -> Vec<f64> {
        let mut rng = Lcg(seed);
        (0..n).map(|_| rng.next()).collect()
    }

    /// Dense product of a row-major n × m matrix.
    pub fn dense_mul(a: &[f64], m: usize, x: &[f64]) -> Vec<f64> {
        a.chunks(m)
            .map(|row| row.iter().zip(x).map(|(a, x)| a * x).sum())
            .collect()
    }

    /// Solves the dense row-major n × n system by Gaussian elimination with partial pivoting.
    pub fn dense_solve(a: &[f64], b: &[f64]) -> Vec<f64> {
        let n = b.len();
        assert_eq!(a.len(), n * n);
        let mut a = a.to_vec();
        let mut b = b.to_vec();
        for k in 0..n {
            let p = (k..n)
                .max_by(|&i, &j| a[i * n + k].abs().total_cmp(&a[j * n + k].abs()))
                .unwrap();
            assert!(a[p * n + k] != 0.0, "singular test matrix");
            if p != k {
                for j in 0..n {
                    a.swap(k * n + j, p * n + j);
                }
                b.swap(k, p);
            }
            for i in k + 1..n {
                let f = a[i * n + k] / a[k * n + k];
                if f != 0.0 {
                    for j in k..n {
                        a[i * n + j] -= f * a[k * n + j];
                    }
                    b[i] -= f * b[k];
                }
            }
        }
        let mut x = vec![0.0; n];
        for k in (0..n).rev() {
            let s: f64 = (k + 1..n).map(|j| a[k * n + j] * x[j]).sum();
            x[k] = (b[k] - s) / a[k * n + k];
        }
        x
    }

    /// Euclidean norm.
    pub fn norm(x: &[f64]) -> f64 {
        x.iter().map(|v| v * v).sum::<f64>().sqrt()
    }

    #[test]
    fn dense_solve_solves() {
        let a = random_matrix::<2>(10, 2, 1.0, 3).to_dense();
        let x0 = random_vec(20, 4);
        let b = dense_mul(&a, 20, &x0);
        let x = dense_solve(&a, &b);
        let err: Vec<f64> = x.iter().zip(&x0).map(|(a, b)| a - b).collect();
        assert!(norm(&err) < 1e-12 * norm(&x0));
    }
}
