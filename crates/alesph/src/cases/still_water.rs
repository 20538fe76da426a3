//! Metrics of water at rest under gravity in a closed tank: the pressure difference across the
//! column against the weight of the fluid, and the interior pressure gradient against `ρ̄ g`.
//!
//! In a closed tank full of fluid whose side walls are parallel to gravity, the pressure
//! difference between bottom and top is the weight of the column per unit area,
//! `p_b − p_t = ρ̄ |g| H` with `ρ̄ = M/V` the mean density, whatever the equation of state
//! (∫ ∂p/∂s ds = |g| ∫ ρ ds): it holds for the equilibrium reached from any start, at rest or
//! from `p = 0`, where `p_t` itself depends on the start.

use crate::domain::Domain;
use crate::math::Vector;

/// Still-water metrics of one state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StillWater {
    /// Pressure at the bottom of the column through the tank's centre (quadratic
    /// least-squares fit of the particle pressures in depth, evaluated at the bottom face).
    pub bottom_pressure: f64,
    /// `((p_b − p_t)/(ρ̄ |g| H) − 1)·100`, with `p_t` the same fit at the top face.
    pub bottom_pressure_error_pct: f64,
    /// `(∂p/∂s / (ρ̄ |g|) − 1)·100`, `s` the depth along `g`, from a linear least-squares fit over
    /// the interior particles (farther than `margin` from every face of the box).
    pub interior_dpdy_error_pct: f64,
}

/// Least-squares fit of `p ≈ Σ_k c_k s^k`, `k < n` (n ≤ 3), by the normal equations.
fn poly_fit(s: &[f64], p: &[f64], n: usize) -> Option<[f64; 3]> {
    let mut a = [[0.0; 4]; 3];
    for (&x, &y) in s.iter().zip(p) {
        let b = [1.0, x, x * x];
        for r in 0..n {
            for c in 0..n {
                a[r][c] += b[r] * b[c];
            }
            a[r][3] += b[r] * y;
        }
    }
    // Gauss–Jordan with partial pivoting on the n × n system.
    for c in 0..n {
        let piv = (c..n).max_by(|&i, &j| a[i][c].abs().total_cmp(&a[j][c].abs()))?;
        if a[piv][c].abs() < 1e-300 {
            return None;
        }
        a.swap(c, piv);
        for r in 0..n {
            if r != c {
                let f = a[r][c] / a[c][c];
                for k in c..4 {
                    a[r][k] -= f * a[c][k];
                }
            }
        }
    }
    let mut out = [0.0; 3];
    for r in 0..n {
        out[r] = a[r][3] / a[r][r];
    }
    Some(out)
}

/// The metrics of particles at `pos` with pressures `p` in the tank `domain` (the box faces
/// are the walls), total mass `mass` and volume `volume`, under gravity `g` (non-zero).
pub fn still_water<const D: usize>(
    domain: &Domain<D>,
    pos: &[Vector<D>],
    p: &[f64],
    mass: f64,
    volume: f64,
    g: Vector<D>,
    margin: f64,
) -> StillWater {
    let gn = g.norm();
    let down = g * (1.0 / gn);
    let centre = (domain.lo + domain.hi) * 0.5;
    // Depth of the box faces along `down` through the centre: the extreme corners.
    let (mut s_top, mut s_bottom) = (f64::INFINITY, f64::NEG_INFINITY);
    for corner in 0..(1usize << D) {
        let mut x = Vector::<D>::ZERO;
        for a in 0..D {
            x.0[a] = if corner >> a & 1 == 1 {
                domain.hi.0[a]
            } else {
                domain.lo.0[a]
            };
        }
        let s = down.dot(&(x - centre));
        s_top = s_top.min(s);
        s_bottom = s_bottom.max(s);
    }
    let s: Vec<f64> = pos.iter().map(|x| down.dot(&(*x - centre))).collect();
    let rho_mean = mass / volume;
    let weight = rho_mean * gn * (s_bottom - s_top);
    let nan = f64::NAN;
    let (bottom, diff) = match poly_fit(&s, p, 3) {
        Some(c) => {
            let at = |x: f64| c[0] + c[1] * x + c[2] * x * x;
            (at(s_bottom), at(s_bottom) - at(s_top))
        }
        None => (nan, nan),
    };
    let interior: Vec<usize> = (0..pos.len())
        .filter(|&i| {
            (0..D).all(|a| {
                pos[i].0[a] - domain.lo.0[a] > margin && domain.hi.0[a] - pos[i].0[a] > margin
            })
        })
        .collect();
    let si: Vec<f64> = interior.iter().map(|&i| s[i]).collect();
    let pi: Vec<f64> = interior.iter().map(|&i| p[i]).collect();
    let slope = poly_fit(&si, &pi, 2).map_or(nan, |c| c[1]);
    StillWater {
        bottom_pressure: bottom,
        bottom_pressure_error_pct: (diff / weight - 1.0) * 100.0,
        interior_dpdy_error_pct: (slope / (rho_mean * gn) - 1.0) * 100.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A linear hydrostatic field on a lattice reads back with no error, in 2D and with
    /// gravity along −z in 3D.
    #[test]
    fn exact_for_a_linear_column() {
        let d = Domain {
            lo: Vector([0.0, 0.0]),
            hi: Vector([2.0, 1.0]),
            periodic: [false; 2],
        };
        let mut pos = Vec::new();
        for i in 0..40 {
            for j in 0..20 {
                pos.push(Vector([(i as f64 + 0.5) * 0.05, (j as f64 + 0.5) * 0.05]));
            }
        }
        let (rho, g) = (1000.0, 9.81);
        let p: Vec<f64> = pos.iter().map(|x| 7.0 + rho * g * (1.0 - x.0[1])).collect();
        let m = still_water(&d, &pos, &p, rho * 2.0, 2.0, Vector([0.0, -g]), 0.2);
        assert!((m.bottom_pressure - (7.0 + rho * g)).abs() < 1e-9);
        assert!(m.bottom_pressure_error_pct.abs() < 1e-10);
        assert!(m.interior_dpdy_error_pct.abs() < 1e-10);
        let d3 = Domain {
            lo: Vector([0.0; 3]),
            hi: Vector([1.0, 1.0, 0.5]),
            periodic: [false; 3],
        };
        let pos3: Vec<Vector<3>> = (0..1000)
            .map(|k| {
                let (i, j, l) = (k % 10, k / 10 % 10, k / 100);
                Vector([
                    0.05 + 0.1 * i as f64,
                    0.05 + 0.1 * j as f64,
                    0.025 + 0.05 * l as f64,
                ])
            })
            .collect();
        let p3: Vec<f64> = pos3.iter().map(|x| 2.0 * (0.5 - x.0[2])).collect();
        let m3 = still_water(&d3, &pos3, &p3, 0.5, 0.5, Vector([0.0, 0.0, -2.0]), 0.1);
        assert!(m3.bottom_pressure_error_pct.abs() < 1e-10, "{m3:?}");
        assert!(m3.interior_dpdy_error_pct.abs() < 1e-10, "{m3:?}");
    }
}
