//! Smoothing kernels: value, gradient and Hessian, in 2D and 3D.
//!
//! Convention (METHOD.md §1): `∇W_ij` is the gradient with respect to `r_i` of
//! `W(r_i − r_j)`, `∇W_ij = W'(r) (r_i − r_j)/r`; it points from `i` towards `j` where `W' < 0`.

mod wendland;

pub use wendland::{WendlandC2, WendlandC6};

use crate::math::{Matrix, Vector};

/// A radially symmetric smoothing kernel with compact support.
pub trait Kernel<const D: usize>: Copy + Send + Sync {
    /// Smoothing length `h`.
    fn h(&self) -> f64;
    /// Support radius (`2h` for the Wendland kernels).
    fn support(&self) -> f64;
    /// Kernel value `W(r)`.
    fn w(&self, r: f64) -> f64;
    /// `W'(r)/r`, finite at `r = 0` (where it tends to `W''(0)`).
    fn dw_over_r(&self, r: f64) -> f64;
    /// Second radial derivative `W''(r)`.
    fn d2w(&self, r: f64) -> f64;

    /// Gradient of `W(r_i − r_j)` with respect to `r_i`, given `dr = r_i − r_j`.
    #[inline(always)]
    fn gradient(&self, dr: Vector<D>) -> Vector<D> {
        dr * self.dw_over_r(dr.norm())
    }

    /// Hessian `H = W'' ê⊗ê + (W'/r)(I − ê⊗ê)` with respect to `r_i`; `H(0) = W''(0) I`.
    #[inline(always)]
    fn hessian(&self, dr: Vector<D>) -> Matrix<D> {
        let r = dr.norm();
        let a = self.dw_over_r(r);
        if r < 1e-14 * self.h() {
            return Matrix::identity() * self.d2w(0.0);
        }
        let e = dr * (1.0 / r);
        let b = self.d2w(r) - a;
        Matrix::identity() * a + e.outer(&e) * b
    }
}

/// Which kernel a case uses (case key `kernel`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum KernelChoice {
    /// Wendland C6, the paper's kernel (default).
    WendlandC6,
    /// Wendland C2, cheaper and more diffusive.
    WendlandC2,
}
