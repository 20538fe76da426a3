//! The hydrostatic state of the Tait fluid under gravity: the reference that the well-balanced
//! gravity form subtracts from the pressure (`scheme.gravity = "well_balanced"`), and the initial
//! state of a tank at rest (`initial.hydrostatic = true`).
//!
//! Hydrostatic balance `∇p = ρ g` with the Tait law of Eq. (2), `dp/dρ = c0² (ρ/ρ0)^(γ−1)`,
//! integrates in closed form:
//!
//! `(ρ/ρ0)^(γ−1) = (ρ_a/ρ0)^(γ−1) + (γ−1) g·(r − r_a)/c0²` (γ > 1), `ρ = ρ_a exp(g·(r − r_a)/c0²)` (γ = 1),
//!
//! with `ρ_a` the density at the anchor point `r_a` (the top of the fluid, where the pressure
//! is the case's `initial.pressure`).
//!
//! Why a reference (well-balanced schemes, e.g. Botta, Klein, Langenberg & Lützenkirchen,
//! J. Comput. Phys. 196 (2004) 539): next to a boundary-integral wall the SPH pressure gradient
//! is the kernel-weighted one, `Σ_j ω_j (p_j − p_i)∇W_ij + Σ_k s_k (p_k − p_i) W_ik n_k ≈ Γ_i ∇p`
//! with `Γ_i = Σ_j ω_j W_ij < 1` (0.74 on the first layer of a lattice at h = 2Δ, 0.97 on the
//! second; the wall treatment is Marongiu et al. 2007, ref. [54]; Ferrand et al. 2013 divide by
//! `Γ_i`), while gravity acts in full. Along a vertical wall the first layers are then pushed
//! down by `(1 − Γ_i) m_i g`, which no pressure field can balance without a horizontal
//! gradient: the still tank never settles. Writing `−∇p + ρg = −∇(p − p_h) + (ρ − ρ_h) g` with
//! the exact hydrostatic `p_h`, the discrete gradient acts only on the departure from
//! equilibrium; with the MUSCL states built on the exact reference at each interface
//! (`fluxes::ale_fluid`, `fluxes::ale_wall`) a tank at rest is a discrete equilibrium, to
//! round-off.

use crate::eos::Tait;
use crate::math::Vector;

/// Hydrostatic density and pressure of a Tait fluid under a uniform gravity field.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Hydrostatic<const D: usize> {
    /// Equation of state.
    pub eos: Tait,
    /// Gravity (for the flux reference: only its components along non-periodic axes, since a
    /// pressure that rises along a periodic axis cannot be periodic).
    pub g: Vector<D>,
    /// Anchor point `r_a`.
    pub anchor: Vector<D>,
    /// Density at the anchor `ρ_a`.
    pub rho_anchor: f64,
}

impl<const D: usize> Hydrostatic<D> {
    /// The hydrostatic state whose pressure at `anchor` is `p_anchor`.
    pub fn new(eos: Tait, g: Vector<D>, anchor: Vector<D>, p_anchor: f64) -> Self {
        Self {
            eos,
            g,
            anchor,
            rho_anchor: eos.density(p_anchor),
        }
    }

    /// The variable that is linear in position, `a = (ρ/ρ0)^(γ−1)` (γ > 1) or `ln(ρ/ρ_a)`
    /// (γ = 1), at `x`: the hydrostatic state at a pair's midpoint or at a wall is then exactly
    /// the one at the mean (or the extrapolated) `a`.
    pub fn potential(&self, x: Vector<D>) -> f64 {
        let e = &self.eos;
        let phi = self.g.dot(&(x - self.anchor)) / (e.c0 * e.c0);
        if e.gamma == 1.0 {
            phi
        } else {
            (self.rho_anchor / e.rho0).powf(e.gamma - 1.0) + (e.gamma - 1.0) * phi
        }
    }

    /// The gradient of [`Self::potential`] (uniform).
    pub fn potential_gradient(&self) -> Vector<D> {
        let e = &self.eos;
        self.g * ((e.gamma - 1.0).max(1.0) / (e.c0 * e.c0))
    }

    /// Density at potential `a`.
    #[inline(always)]
    pub fn density_at(&self, a: f64) -> f64 {
        let e = &self.eos;
        if e.gamma == 1.0 {
            return self.rho_anchor * a.exp();
        }
        // Above the anchor far enough the closed form would need negative densities (a
        // cavitating column); clamp at zero, where the Tait pressure is −B.
        let a = a.max(0.0);
        if e.gamma == 7.0 {
            // Water: a^(1/6) without the general power.
            e.rho0 * a.sqrt().cbrt()
        } else {
            e.rho0 * a.powf(1.0 / (e.gamma - 1.0))
        }
    }

    /// Density at `x`.
    pub fn density(&self, x: Vector<D>) -> f64 {
        self.density_at(self.potential(x))
    }

    /// Pressure at `x`.
    pub fn pressure(&self, x: Vector<D>) -> f64 {
        self.eos.pressure(self.density(x))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// `∇p = ρ g` along the column, by central differences, and the anchor pressure; the
    /// state at the mean potential is the state at the midpoint.
    #[test]
    fn balances_gravity() {
        for gamma in [7.0, 1.0, 2.5] {
            let eos = Tait::new(1000.0, 30.0, gamma);
            let g = Vector([0.0, -9.81]);
            let h = Hydrostatic::new(eos, g, Vector([0.0, 1.0]), 50.0);
            assert!((h.pressure(Vector([0.3, 1.0])) - 50.0).abs() < 1e-9);
            for y in [0.0, 0.4, 0.9] {
                let e = 1e-4;
                let dp = (h.pressure(Vector([0.0, y + e])) - h.pressure(Vector([0.0, y - e])))
                    / (2.0 * e);
                let want = h.density(Vector([0.0, y])) * g.0[1];
                assert!(
                    (dp / want - 1.0).abs() < 1e-7,
                    "γ = {gamma}, y = {y}: {dp} against {want}"
                );
                let (a, b) = (Vector([0.1, y]), Vector([0.2, y + 0.05]));
                let mid = h.density_at(0.5 * (h.potential(a) + h.potential(b)));
                assert!((mid - h.density((a + b) * 0.5)).abs() < 1e-12 * mid);
                let foot = h.potential(a) + h.potential_gradient().dot(&(b - a));
                assert!((foot - h.potential(b)).abs() < 1e-12);
            }
        }
    }
}
