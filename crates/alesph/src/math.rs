//! Small fixed-size vectors and matrices, generic over the dimension `D` (2 or 3).
//!
//! One source serves 2D and 3D: every numerical routine is written over `Vector<D>` and
//! `Matrix<D>`, and the compiler unrolls the `D`-loops.

use std::ops::{Add, AddAssign, Index, IndexMut, Mul, MulAssign, Neg, Sub, SubAssign};

/// A point or vector in `D` dimensions.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vector<const D: usize>(pub [f64; D]);

/// A `D × D` matrix stored by rows.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Matrix<const D: usize>(pub [[f64; D]; D]);

impl<const D: usize> Vector<D> {
    /// The zero vector.
    pub const ZERO: Self = Vector([0.0; D]);

    /// A vector with every component equal to `x`.
    pub fn splat(x: f64) -> Self {
        Vector([x; D])
    }

    /// Unit vector along axis `a`.
    pub fn unit(a: usize) -> Self {
        let mut v = Self::ZERO;
        v.0[a] = 1.0;
        v
    }

    /// Euclidean dot product.
    #[inline(always)]
    pub fn dot(&self, o: &Self) -> f64 {
        let mut s = 0.0;
        for a in 0..D {
            s += self.0[a] * o.0[a];
        }
        s
    }

    /// Squared Euclidean norm.
    #[inline(always)]
    pub fn norm2(&self) -> f64 {
        self.dot(self)
    }

    /// Euclidean norm.
    #[inline(always)]
    pub fn norm(&self) -> f64 {
        self.norm2().sqrt()
    }

    /// Outer product `self ⊗ o`.
    #[inline(always)]
    pub fn outer(&self, o: &Self) -> Matrix<D> {
        let mut m = Matrix::ZERO;
        for a in 0..D {
            for b in 0..D {
                m.0[a][b] = self.0[a] * o.0[b];
            }
        }
        m
    }

    /// Largest absolute component.
    pub fn max_abs(&self) -> f64 {
        self.0.iter().fold(0.0f64, |m, x| m.max(x.abs()))
    }

    /// True when every component is finite.
    pub fn is_finite(&self) -> bool {
        self.0.iter().all(|x| x.is_finite())
    }
}

impl<const D: usize> Matrix<D> {
    /// The zero matrix.
    pub const ZERO: Self = Matrix([[0.0; D]; D]);

    /// The identity matrix.
    pub fn identity() -> Self {
        let mut m = Self::ZERO;
        for a in 0..D {
            m.0[a][a] = 1.0;
        }
        m
    }

    /// Matrix–vector product.
    #[inline(always)]
    pub fn mul_vec(&self, v: &Vector<D>) -> Vector<D> {
        let mut r = Vector::ZERO;
        for a in 0..D {
            r.0[a] = Vector(self.0[a]).dot(v);
        }
        r
    }

    /// Transposed matrix–vector product `selfᵀ v`.
    #[inline(always)]
    pub fn tmul_vec(&self, v: &Vector<D>) -> Vector<D> {
        let mut r = Vector::ZERO;
        for a in 0..D {
            for b in 0..D {
                r.0[b] += self.0[a][b] * v.0[a];
            }
        }
        r
    }

    /// Trace.
    pub fn trace(&self) -> f64 {
        (0..D).map(|a| self.0[a][a]).sum()
    }

    /// Determinant (2D and 3D).
    pub fn det(&self) -> f64 {
        let m = &self.0;
        match D {
            1 => m[0][0],
            2 => m[0][0] * m[1][1] - m[0][1] * m[1][0],
            3 => {
                m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
                    - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
                    + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
            }
            _ => unreachable!("alesph supports D = 1, 2, 3"),
        }
    }

    /// Inverse by the adjugate; `None` when the matrix is (nearly) singular.
    pub fn inverse(&self) -> Option<Self> {
        let d = self.det();
        let scale = self.0.iter().flatten().fold(0.0f64, |s, x| s.max(x.abs()));
        if d.abs() <= 1e-12 * scale.powi(D as i32) || !d.is_finite() {
            return None;
        }
        let m = &self.0;
        let mut r = Self::ZERO;
        match D {
            1 => r.0[0][0] = 1.0 / d,
            2 => {
                r.0[0][0] = m[1][1] / d;
                r.0[0][1] = -m[0][1] / d;
                r.0[1][0] = -m[1][0] / d;
                r.0[1][1] = m[0][0] / d;
            }
            3 => {
                for a in 0..3 {
                    for b in 0..3 {
                        let (a1, a2) = ((b + 1) % 3, (b + 2) % 3);
                        let (b1, b2) = ((a + 1) % 3, (a + 2) % 3);
                        r.0[a][b] = (m[a1][b1] * m[a2][b2] - m[a1][b2] * m[a2][b1]) / d;
                    }
                }
            }
            _ => unreachable!("alesph supports D = 1, 2, 3"),
        }
        Some(r)
    }
}

impl<const D: usize> Default for Vector<D> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<const D: usize> Default for Matrix<D> {
    fn default() -> Self {
        Self::ZERO
    }
}

impl<const D: usize> Index<usize> for Vector<D> {
    type Output = f64;
    #[inline(always)]
    fn index(&self, a: usize) -> &f64 {
        &self.0[a]
    }
}

impl<const D: usize> IndexMut<usize> for Vector<D> {
    #[inline(always)]
    fn index_mut(&mut self, a: usize) -> &mut f64 {
        &mut self.0[a]
    }
}

macro_rules! vec_binop {
    ($tr:ident, $f:ident, $tra:ident, $fa:ident, $op:tt) => {
        impl<const D: usize> $tr for Vector<D> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self;
                for a in 0..D {
                    r.0[a] = self.0[a] $op o.0[a];
                }
                r
            }
        }
        impl<const D: usize> $tra for Vector<D> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                for a in 0..D {
                    self.0[a] = self.0[a] $op o.0[a];
                }
            }
        }
        impl<const D: usize> $tr for Matrix<D> {
            type Output = Self;
            #[inline(always)]
            fn $f(self, o: Self) -> Self {
                let mut r = self;
                for a in 0..D {
                    for b in 0..D {
                        r.0[a][b] = self.0[a][b] $op o.0[a][b];
                    }
                }
                r
            }
        }
        impl<const D: usize> $tra for Matrix<D> {
            #[inline(always)]
            fn $fa(&mut self, o: Self) {
                for a in 0..D {
                    for b in 0..D {
                        self.0[a][b] = self.0[a][b] $op o.0[a][b];
                    }
                }
            }
        }
    };
}
vec_binop!(Add, add, AddAssign, add_assign, +);
vec_binop!(Sub, sub, SubAssign, sub_assign, -);

impl<const D: usize> Mul<f64> for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        let mut r = self;
        for a in 0..D {
            r.0[a] *= s;
        }
        r
    }
}

impl<const D: usize> Mul<Vector<D>> for f64 {
    type Output = Vector<D>;
    #[inline(always)]
    fn mul(self, v: Vector<D>) -> Vector<D> {
        v * self
    }
}

impl<const D: usize> MulAssign<f64> for Vector<D> {
    #[inline(always)]
    fn mul_assign(&mut self, s: f64) {
        for a in 0..D {
            self.0[a] *= s;
        }
    }
}

impl<const D: usize> Mul<f64> for Matrix<D> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: f64) -> Self {
        let mut r = self;
        for a in 0..D {
            for b in 0..D {
                r.0[a][b] *= s;
            }
        }
        r
    }
}

impl<const D: usize> Neg for Vector<D> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        self * -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_times_matrix_is_identity() {
        let m = Matrix([[2.0, 0.3, -0.1], [0.2, 1.5, 0.4], [-0.3, 0.1, 3.0]]);
        let inv = m.inverse().unwrap();
        for a in 0..3 {
            for b in 0..3 {
                let s: f64 = (0..3).map(|k| m.0[a][k] * inv.0[k][b]).sum();
                let want = if a == b { 1.0 } else { 0.0 };
                assert!((s - want).abs() < 1e-14, "{a}{b}: {s}");
            }
        }
        let m2 = Matrix([[2.0, 0.3], [0.2, 1.5]]);
        let i2 = m2.inverse().unwrap();
        assert!((m2.0[0][0] * i2.0[0][1] + m2.0[0][1] * i2.0[1][1]).abs() < 1e-15);
        assert!(Matrix([[1.0, 2.0], [2.0, 4.0]]).inverse().is_none());
    }

    /// The singularity test is relative: `|det| ≤ 1e-12 max|m_ij|^D` whatever the matrix's
    /// units (a kernel-moment matrix of a tiny particle is not singular for being small), and a
    /// non-finite matrix has no inverse.
    #[test]
    fn inverse_refuses_near_singular_matrices_at_any_scale() {
        for scale in [1e-8, 1.0, 1e8] {
            // det = ε: a 3D matrix one rank-one perturbation away from singular.
            let near = |eps: f64| {
                Matrix([[1.0, 0.0, 0.0], [0.0, 1.0, 1.0], [0.0, 1.0, 1.0 + eps]]) * scale
            };
            assert!(near(1e-13).inverse().is_none(), "scale {scale}: det 1e-13");
            let inv = near(1e-9).inverse().expect("det 1e-9 is invertible");
            // Its inverse is exact to the conditioning (about 1e9 times round-off).
            let m = near(1e-9);
            for a in 0..3 {
                for b in 0..3 {
                    let s: f64 = (0..3).map(|k| m.0[a][k] * inv.0[k][b]).sum();
                    let want = if a == b { 1.0 } else { 0.0 };
                    assert!((s - want).abs() < 1e-5, "scale {scale}: {a}{b}: {s}");
                }
            }
            let flat = Matrix([[1.0, 1.0], [1.0, 1.0 + 1e-13]]) * scale;
            assert!(flat.inverse().is_none(), "2D, scale {scale}");
        }
        assert!(Matrix([[f64::NAN, 0.0], [0.0, 1.0]]).inverse().is_none());
        assert!(Matrix([[f64::INFINITY, 0.0], [0.0, 1.0]])
            .inverse()
            .is_none());
    }
}
