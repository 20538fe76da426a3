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

    /// `(W'/r, W'')` together (kernels may share the work).
    #[inline(always)]
    fn dw_over_r_and_d2w(&self, r: f64) -> (f64, f64) {
        (self.dw_over_r(r), self.d2w(r))
    }

    /// `(a, b)` of the Hessian `H = a I + b dr⊗dr` at `|dr| = r`: `a = W'/r`,
    /// `b = (W'' − W'/r)/r²` (`b = 0` at `r = 0`, where `H = W''(0) I`). The matrix-free
    /// product of the shifting applies `H x = a x + b (dr·x) dr` without forming `H`; kernels
    /// with a closed form of `b` skip the division.
    #[inline(always)]
    fn hessian_coefficients(&self, r: f64) -> (f64, f64) {
        if r < 1e-14 * self.h() {
            return (self.d2w(0.0), 0.0);
        }
        let (a, d2) = self.dw_over_r_and_d2w(r);
        (a, (d2 - a) / (r * r))
    }

    /// Gradient of `W(r_i − r_j)` with respect to `r_i`, given `dr = r_i − r_j`.
    #[inline(always)]
    fn gradient(&self, dr: Vector<D>) -> Vector<D> {
        dr * self.dw_over_r(dr.norm())
    }

    /// Hessian `H = W'' ê⊗ê + (W'/r)(I − ê⊗ê)` with respect to `r_i`; `H(0) = W''(0) I`.
    #[inline(always)]
    fn hessian(&self, dr: Vector<D>) -> Matrix<D> {
        self.hessian_r(dr, dr.norm())
    }

    /// [`Kernel::hessian`] with `r = |dr|` already known.
    #[inline(always)]
    fn hessian_r(&self, dr: Vector<D>, r: f64) -> Matrix<D> {
        if r < 1e-14 * self.h() {
            return Matrix::identity() * self.d2w(0.0);
        }
        let (a, d2) = self.dw_over_r_and_d2w(r);
        // H = (W'/r) I + (W'' − W'/r) dr⊗dr / r²
        let b = (d2 - a) / (r * r);
        let mut m = dr.outer(&dr) * b;
        for k in 0..D {
            m.0[k][k] += a;
        }
        m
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
