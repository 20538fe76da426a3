//! Wendland kernels (Wendland 1995; normalisations as in Dehnen & Aly 2012), support `2h`.
//!
//! C6 is the paper's kernel (§2): `W = σ (1 − q/2)^8 (1 + 4q + 6.25q² + 4q³)`, `q = r/h`,
//! `σ_2D = 39/(14π h²)`, `σ_3D = 1365/(512π h³)`.

use super::Kernel;
use std::f64::consts::PI;

/// Wendland C6 kernel in `D` dimensions.
#[derive(Clone, Copy, Debug)]
pub struct WendlandC6<const D: usize> {
    h: f64,
    inv_h: f64,
    sigma: f64,
}

impl<const D: usize> WendlandC6<D> {
    /// `(q, s, −(11/4)σ s⁶/h²)` inside the support (`q = r/h`, `s = 1 − q/2`), the factors
    /// the derivatives share; `None` outside.
    #[inline(always)]
    fn derivative_terms(&self, r: f64) -> Option<(f64, f64, f64)> {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return None;
        }
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        let s6 = s2 * s2 * s2;
        Some((q, s, -2.75 * self.sigma * self.inv_h * self.inv_h * s6))
    }

    /// Kernel with smoothing length `h`.
    pub fn new(h: f64) -> Self {
        let sigma = match D {
            2 => 39.0 / (14.0 * PI * h * h),
            3 => 1365.0 / (512.0 * PI * h * h * h),
            _ => panic!("Wendland C6 is defined here for D = 2 and 3"),
        };
        Self {
            h,
            inv_h: 1.0 / h,
            sigma,
        }
    }
}

impl<const D: usize> Kernel<D> for WendlandC6<D> {
    fn h(&self) -> f64 {
        self.h
    }
    fn support(&self) -> f64 {
        2.0 * self.h
    }
    #[inline(always)]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        let s4 = s2 * s2;
        self.sigma * s4 * s4 * (1.0 + q * (4.0 + q * (6.25 + 4.0 * q)))
    }
    /// `f'(q) = −(11/4) q s⁷ (2 + 7q + 8q²)`, `s = 1 − q/2`, so `W'/r` has no `1/r`.
    #[inline(always)]
    fn dw_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        let s4 = s2 * s2;
        -2.75 * self.sigma * self.inv_h * self.inv_h * s4 * s2 * s * (2.0 + q * (7.0 + 8.0 * q))
    }
    /// `f''(q) = −(11/4) s⁶ (2 + 6q − 7.5q² − 40q³)`.
    #[inline(always)]
    fn d2w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        -2.75
            * self.sigma
            * self.inv_h
            * self.inv_h
            * s2
            * s2
            * s2
            * (2.0 + q * (6.0 + q * (-7.5 - 40.0 * q)))
    }
    /// `W'' − W'/r = −(11/4)σ/h² · (−12) q² s⁶ (1 + 3q)`: divided by `r² = q²h²`, no
    /// division is left (and no cancellation near `r = 0`).
    #[inline(always)]
    fn hessian_coefficients(&self, r: f64) -> (f64, f64) {
        let Some((q, s, c)) = self.derivative_terms(r) else {
            return (0.0, 0.0);
        };
        (
            c * s * (2.0 + q * (7.0 + 8.0 * q)),
            -12.0 * c * self.inv_h * self.inv_h * (1.0 + 3.0 * q),
        )
    }
    #[inline(always)]
    fn dw_over_r_and_d2w(&self, r: f64) -> (f64, f64) {
        let Some((q, s, c)) = self.derivative_terms(r) else {
            return (0.0, 0.0);
        };
        (
            c * s * (2.0 + q * (7.0 + 8.0 * q)),
            c * (2.0 + q * (6.0 + q * (-7.5 - 40.0 * q))),
        )
    }
}

/// Wendland C2 kernel in `D` dimensions: `W = σ (1 − q/2)^4 (1 + 2q)`,
/// `σ_2D = 7/(4π h²)`, `σ_3D = 21/(16π h³)`.
#[derive(Clone, Copy, Debug)]
pub struct WendlandC2<const D: usize> {
    h: f64,
    inv_h: f64,
    sigma: f64,
}

impl<const D: usize> WendlandC2<D> {
    /// Kernel with smoothing length `h`.
    pub fn new(h: f64) -> Self {
        let sigma = match D {
            2 => 7.0 / (4.0 * PI * h * h),
            3 => 21.0 / (16.0 * PI * h * h * h),
            _ => panic!("Wendland C2 is defined here for D = 2 and 3"),
        };
        Self {
            h,
            inv_h: 1.0 / h,
            sigma,
        }
    }
}

impl<const D: usize> Kernel<D> for WendlandC2<D> {
    fn h(&self) -> f64 {
        self.h
    }
    fn support(&self) -> f64 {
        2.0 * self.h
    }
    #[inline(always)]
    fn w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        let s2 = s * s;
        self.sigma * s2 * s2 * (1.0 + 2.0 * q)
    }
    /// `f'(q) = −5 q s³`.
    #[inline(always)]
    fn dw_over_r(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        -5.0 * self.sigma * self.inv_h * self.inv_h * s * s * s
    }
    /// `f''(q) = −5 s² (1 − 2q)`.
    #[inline(always)]
    fn d2w(&self, r: f64) -> f64 {
        let q = r * self.inv_h;
        if q >= 2.0 {
            return 0.0;
        }
        let s = 1.0 - 0.5 * q;
        -5.0 * self.sigma * self.inv_h * self.inv_h * s * s * (1.0 - 2.0 * q)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Vector;

    /// Radial quadrature of `∫ W dV` with Gauss–Legendre on [0, 2h] (the integrand is a
    /// polynomial in r, so 20 points are exact to rounding).
    fn integral<const D: usize, K: Kernel<D>>(k: &K) -> f64 {
        let (x, w) = gauss_legendre(20);
        let b = k.support();
        let mut s = 0.0;
        for (xi, wi) in x.iter().zip(&w) {
            let r = 0.5 * b * (xi + 1.0);
            let shell = if D == 2 {
                2.0 * PI * r
            } else {
                4.0 * PI * r * r
            };
            s += 0.5 * b * wi * k.w(r) * shell;
        }
        s
    }

    fn gauss_legendre(n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut x = vec![0.0; n];
        let mut w = vec![0.0; n];
        for i in 0..n {
            let mut z = (PI * (i as f64 + 0.75) / (n as f64 + 0.5)).cos();
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, z);
                for k in 2..=n {
                    let p2 = ((2 * k - 1) as f64 * z * p1 - (k - 1) as f64 * p0) / k as f64;
                    p0 = p1;
                    p1 = p2;
                }
                let dp = n as f64 * (z * p1 - p0) / (z * z - 1.0);
                let dz = p1 / dp;
                z -= dz;
                if dz.abs() < 1e-16 {
                    let (mut q0, mut q1) = (1.0, z);
                    for k in 2..=n {
                        let q2 = ((2 * k - 1) as f64 * z * q1 - (k - 1) as f64 * q0) / k as f64;
                        q0 = q1;
                        q1 = q2;
                    }
                    let dq = n as f64 * (z * q1 - q0) / (z * z - 1.0);
                    x[i] = z;
                    w[i] = 2.0 / ((1.0 - z * z) * dq * dq);
                    break;
                }
            }
        }
        (x, w)
    }

    #[test]
    fn kernels_integrate_to_one() {
        for h in [0.02, 1.0, 3.7] {
            assert!((integral::<2, _>(&WendlandC6::<2>::new(h)) - 1.0).abs() < 1e-8);
            assert!((integral::<3, _>(&WendlandC6::<3>::new(h)) - 1.0).abs() < 1e-8);
            assert!((integral::<2, _>(&WendlandC2::<2>::new(h)) - 1.0).abs() < 1e-8);
            assert!((integral::<3, _>(&WendlandC2::<3>::new(h)) - 1.0).abs() < 1e-8);
        }
    }

    fn check_derivatives<const D: usize, K: Kernel<D>>(k: &K) {
        let h = k.h();
        let eps = 1e-5 * h;
        // Gradient and Hessian against central differences at points spread over the support.
        for n in 1..40 {
            let mut dr = Vector::<D>::ZERO;
            for a in 0..D {
                dr.0[a] = h * (0.9 * ((n * (a + 3)) as f64 * 0.37).sin());
            }
            if dr.norm() > 1.95 * h || dr.norm() < 0.05 * h {
                continue;
            }
            let g = k.gradient(dr);
            let hs = k.hessian(dr);
            for a in 0..D {
                let e = Vector::<D>::unit(a) * eps;
                let fd = (k.w((dr + e).norm()) - k.w((dr - e).norm())) / (2.0 * eps);
                let scale = k.dw_over_r(0.0).abs() * h;
                assert!(
                    (g.0[a] - fd).abs() < 1e-6 * scale,
                    "grad {a}: {} vs {fd}",
                    g.0[a]
                );
                let gp = k.gradient(dr + e);
                let gm = k.gradient(dr - e);
                for b in 0..D {
                    let fd2 = (gp.0[b] - gm.0[b]) / (2.0 * eps);
                    let scale2 = k.d2w(0.0).abs();
                    assert!(
                        (hs.0[a][b] - fd2).abs() < 1e-6 * scale2,
                        "hess {a}{b}: {} vs {fd2}",
                        hs.0[a][b]
                    );
                }
            }
        }
        // The coefficients `a I + b dr⊗dr` of the matrix-free product give the Hessian.
        for n in 0..200 {
            let r = 2.0 * h * n as f64 / 200.0 + 1e-3 * h;
            let mut dr = Vector::<D>::ZERO;
            dr.0[0] = r * 0.6;
            dr.0[D - 1] += r * 0.8;
            let (a, b) = k.hessian_coefficients(dr.norm());
            let hs = k.hessian(dr);
            let scale = k.d2w(0.0).abs();
            for p in 0..D {
                for q in 0..D {
                    let m = b * dr.0[p] * dr.0[q] + if p == q { a } else { 0.0 };
                    assert!(
                        (m - hs.0[p][q]).abs() < 1e-12 * scale,
                        "r/h {}: {m} vs {}",
                        r / h,
                        hs.0[p][q]
                    );
                }
            }
        }
        let a0 = k.hessian_coefficients(0.0).0;
        assert!((a0 - k.d2w(0.0)).abs() <= 1e-14 * k.d2w(0.0).abs());
        assert_eq!(k.hessian_coefficients(2.0 * h), (0.0, 0.0));
        // W'/r tends to W''(0) at the origin; the Hessian there is W''(0) I.
        assert!((k.dw_over_r(1e-9 * h) - k.d2w(0.0)).abs() < 1e-6 * k.d2w(0.0).abs());
        // Zero outside the support.
        for r in [2.0 * h, 2.0001 * h, 3.0 * h, 100.0 * h] {
            assert_eq!(k.w(r), 0.0);
            assert_eq!(k.dw_over_r(r), 0.0);
            assert_eq!(k.d2w(r), 0.0);
        }
        assert!(k.w(1.999 * h) > 0.0);
    }

    #[test]
    fn derivatives_match_central_differences() {
        check_derivatives::<2, _>(&WendlandC6::<2>::new(0.04));
        check_derivatives::<3, _>(&WendlandC6::<3>::new(0.04));
        check_derivatives::<2, _>(&WendlandC2::<2>::new(1.3));
        check_derivatives::<3, _>(&WendlandC2::<3>::new(1.3));
    }
}
