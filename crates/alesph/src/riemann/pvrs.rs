//! Primitive-variable Riemann solver (PVRS): Toro, *Riemann Solvers and Numerical Methods
//! for Fluid Dynamics*, 3rd ed., §9.3, Eq. (9.20) with the linearised density jumps of (9.22);
//! and its low-dissipation variant after Zhang, Hu & Adams, J. Comput. Phys. 335 (2017) 605.

use super::{RiemannSolver, Side, Star};

/// Toro's PVRS with arithmetic-mean linearisation state `ρ̄ = (ρ_L+ρ_R)/2`, `c̄ = (c_L+c_R)/2`:
/// `p* = ½(p_L+p_R) + ½ρ̄c̄(u_L−u_R)`, `u* = ½(u_L+u_R) + (p_L−p_R)/(2ρ̄c̄)`.
#[derive(Clone, Copy, Debug, Default)]
pub struct Pvrs;

impl RiemannSolver for Pvrs {
    #[inline(always)]
    fn solve(&self, l: &Side, r: &Side) -> Star {
        star(l, r, 1.0)
    }
}

/// PVRS whose acoustic (dissipative) pressure term `½ρ̄c̄(u_L−u_R)` is multiplied by
/// `β = min(η max(u_L − u_R, 0)/c̄, 1)`: it acts only in compression and vanishes for smooth
/// low-Mach flow, which removes most of the Godunov flux's low-Mach over-dissipation
/// (METHOD.md §2b). Zhang, Hu & Adams (2017) use `η = 3`.
///
/// `beta_min > 0` keeps a floor under `β` (e.g. the reference Mach number `U/c0`, the crude
/// low-Mach scaling of METHOD.md §2b), so that expansions keep some acoustic damping.
#[derive(Clone, Copy, Debug)]
pub struct LowDissipationPvrs {
    /// Limiter slope `η`.
    pub eta: f64,
    /// Lower bound of `β`.
    pub beta_min: f64,
}

impl Default for LowDissipationPvrs {
    fn default() -> Self {
        Self {
            eta: 3.0,
            beta_min: 0.0,
        }
    }
}

impl RiemannSolver for LowDissipationPvrs {
    #[inline(always)]
    fn solve(&self, l: &Side, r: &Side) -> Star {
        // 1/c̄ = ρ̄/(ρ̄c̄): one division per pair, shared with `star`.
        let rho = 0.5 * (l.rho + r.rho);
        let z = rho * 0.5 * (l.c + r.c);
        let inv_z = 1.0 / z;
        let beta = (self.eta * (l.u - r.u).max(0.0) * rho * inv_z).clamp(self.beta_min, 1.0);
        star_with(l, r, beta, rho, z, inv_z)
    }
}

#[inline(always)]
fn star(l: &Side, r: &Side, beta: f64) -> Star {
    let rho = 0.5 * (l.rho + r.rho);
    let z = rho * 0.5 * (l.c + r.c);
    star_with(l, r, beta, rho, z, 1.0 / z)
}

/// The star state given `ρ̄`, `z = ρ̄c̄` and `1/z`; `ρ̄/c̄ = ρ̄²/z`.
#[inline(always)]
fn star_with(l: &Side, r: &Side, beta: f64, rho: f64, z: f64, inv_z: f64) -> Star {
    let p = 0.5 * (l.p + r.p) + 0.5 * beta * z * (l.u - r.u);
    let u = 0.5 * (l.u + r.u) + 0.5 * (l.p - r.p) * inv_z;
    let rho_over_c = rho * rho * inv_z;
    Star {
        p,
        u,
        rho_l: l.rho + (l.u - u) * rho_over_c,
        rho_r: r.rho + (u - r.u) * rho_over_c,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn side(rho: f64, p: f64, u: f64, c: f64) -> Side {
        Side { rho, p, u, c }
    }

    #[test]
    fn equal_states_give_the_state_back() {
        for s in [side(1.0, 0.3, 0.0, 10.0), side(1000.0, 2.0e4, 1.7, 150.0)] {
            for st in [
                Pvrs.solve(&s, &s),
                LowDissipationPvrs::default().solve(&s, &s),
            ] {
                assert_eq!(st.p, s.p);
                assert_eq!(st.u, s.u);
                assert_eq!(st.rho_l, s.rho);
                assert_eq!(st.rho_r, s.rho);
            }
        }
    }

    #[test]
    fn acoustic_pair_by_hand() {
        // ρ = 1, c = 10 on both sides (Z = 10), p_L = 1, p_R = 0, u_L = 0.2, u_R = −0.1:
        // p* = 0.5 + 0.5·10·0.3 = 2.0, u* = 0.05 + 1/(2·10) = 0.1,
        // ρ*_L = 1 + (0.2 − 0.1)·1/10 = 1.01, ρ*_R = 1 + (0.1 + 0.1)/10 = 1.02.
        let l = side(1.0, 1.0, 0.2, 10.0);
        let r = side(1.0, 0.0, -0.1, 10.0);
        let st = Pvrs.solve(&l, &r);
        assert!((st.p - 2.0).abs() < 1e-14);
        assert!((st.u - 0.1).abs() < 1e-14);
        assert!((st.rho_l - 1.01).abs() < 1e-14);
        assert!((st.rho_r - 1.02).abs() < 1e-14);
        // Low dissipation: β = min(3·0.3/10, 1) = 0.09, p* = 0.5 + 0.09·1.5 = 0.635.
        let ld = LowDissipationPvrs::default().solve(&l, &r);
        assert!((ld.p - 0.635).abs() < 1e-14);
        assert!((ld.u - 0.1).abs() < 1e-14);
        // In expansion (u_L < u_R) the acoustic term vanishes.
        let ex = LowDissipationPvrs::default().solve(&r, &l);
        assert!((ex.p - 0.5).abs() < 1e-14);
    }

    #[test]
    fn swapping_sides_mirrors_the_solution() {
        let l = side(1.01, 0.7, 0.13, 10.2);
        let r = side(0.99, -0.4, -0.05, 9.9);
        let a = Pvrs.solve(&l, &r);
        let mirror = |s: Side| Side { u: -s.u, ..s };
        let b = Pvrs.solve(&mirror(r), &mirror(l));
        assert!((a.p - b.p).abs() < 1e-15);
        assert!((a.u + b.u).abs() < 1e-15);
        assert!((a.rho_l - b.rho_r).abs() < 1e-15);
    }
}
