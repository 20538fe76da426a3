//! Point values from scattered particle data by kernel-weighted quadratic moving least
//! squares (Lancaster & Šalkauskas 1981): exact for quadratic fields, so the value at a
//! smooth extremum is not biased by the kernel's second moment as a Shepard average is.

use crate::domain::Domain;
use crate::kernel::Kernel;
use crate::math::Vector;

/// The quadratic MLS fit of `values` at `x0`, or `None` when fewer neighbours than
/// unknowns lie within the kernel support.
pub fn mls_quadratic<const D: usize, K: Kernel<D>>(
    domain: &Domain<D>,
    kernel: &K,
    pos: &[Vector<D>],
    values: &[f64],
    x0: Vector<D>,
) -> Option<f64> {
    let nb = 1 + D + D * (D + 1) / 2;
    let mut a = vec![0.0; nb * nb];
    let mut b = vec![0.0; nb];
    let mut basis = vec![0.0; nb];
    let scale = 1.0 / kernel.h();
    let mut count = 0;
    for (x, &v) in pos.iter().zip(values) {
        let dr = domain.min_image(*x - x0);
        let w = kernel.w(dr.norm());
        if w <= 0.0 {
            continue;
        }
        count += 1;
        let y = dr * scale;
        basis[0] = 1.0;
        let mut k = 1;
        for c in 0..D {
            basis[k] = y.0[c];
            k += 1;
        }
        for c in 0..D {
            for d in c..D {
                basis[k] = y.0[c] * y.0[d];
                k += 1;
            }
        }
        for r in 0..nb {
            b[r] += w * basis[r] * v;
            for c in 0..nb {
                a[r * nb + c] += w * basis[r] * basis[c];
            }
        }
    }
    if count < nb {
        return None;
    }
    solve_dense(&mut a, &mut b, nb).map(|x| x[0])
}

/// Gaussian elimination with partial pivoting.
fn solve_dense(a: &mut [f64], b: &mut [f64], n: usize) -> Option<Vec<f64>> {
    for col in 0..n {
        let piv =
            (col..n).max_by(|&i, &j| a[i * n + col].abs().total_cmp(&a[j * n + col].abs()))?;
        if a[piv * n + col].abs() < 1e-300 {
            return None;
        }
        if piv != col {
            for c in 0..n {
                a.swap(piv * n + c, col * n + c);
            }
            b.swap(piv, col);
        }
        for r in col + 1..n {
            let f = a[r * n + col] / a[col * n + col];
            for c in col..n {
                a[r * n + c] -= f * a[col * n + c];
            }
            b[r] -= f * b[col];
        }
    }
    let mut x = vec![0.0; n];
    for r in (0..n).rev() {
        let s: f64 = (r + 1..n).map(|c| a[r * n + c] * x[c]).sum();
        x[r] = (b[r] - s) / a[r * n + r];
    }
    Some(x)
}
