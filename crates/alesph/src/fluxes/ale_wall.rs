//! Fluid–wall fluxes of the boundary-integral method (METHOD.md §1–2; paper §2 and ref. [54]).
//!
//! Each wall element `k` closes the truncated kernel sums of particle `i` as a fluid neighbour
//! would, with `ω_j ∇W_ij` replaced by `s_k W_ik n_k` (`n_k` out of the fluid), so that a uniform
//! state stays uniform wherever `Σ_j ω_j ∇W_ij + Σ_k s_k W_ik n_k = 0`:
//!
//! - volume: `dω_i/dt += ω_i Σ_k s_k W_ik (v_k − v_i)·n_k` (Lagrangian transport, `v0 = v`);
//! - mass: no flux through an impermeable wall;
//! - momentum: `d(m_i v_i)/dt += −ω_i Σ_k 2 p*_ik n_k W_ik s_k`, with `p*` the partial (mirror)
//!   Riemann problem between the state of `i` extrapolated to the wall and its mirror image
//!   moving with the wall's normal velocity ([`WallPressure`]): by default PVRS,
//!   `p* = p_L + ρ_L c_L (v_L − v_k)·n_k` (METHOD.md §2), whose full acoustic term keeps particles
//!   off the walls in violent impacts; or the flow's own interface solver (with the
//!   low-dissipation one, the acoustic term acts on fast compressions only), which measured a
//!   closer drag on the moving square but let particles touch the wall in the impact test;
//! - no-slip viscosity: `d(m_i v_i)/dt += 2μ ω_i Σ_k s_k W_ik (v_k − v_i) d_k/(d_k² + 0.01h²)`,
//!   `d_k = |(r_k − r_i)·n_k|` the distance to the element's plane. This is the wall closure of
//!   the Morris operator of `ale_fluid`: for a linear shear flow over a wall the fluid sum leaves
//!   `−2μ ω_i ∇v·Σ_k s_k W_ik n_k`, which this term cancels, and the shear stress on the wall is
//!   then `μ ∂v/∂n` (the factor 2 compensates for the half kernel, `Σ_i ω_i W_ik ≈ ½`).
//!
//! The state of `i` is extrapolated along the normal to the wall plane,
//! `φ_L = φ_i + lim(∇φ_i·n_k d_k, ±S_φ,i)`, with the renormalised gradients of the MUSCL step
//! bounded by the particle's neighbour spread `S_φ,i` ([`crate::reconstruct::Spread`]; the
//! first-order scheme uses `φ_i`). The force on each wall group is the opposite of what its
//! elements give the fluid: pressure `Σ 2 ω_i p* W_ik s_k n_k` and the viscous part.
//!
//! With the well-balanced gravity form ([`crate::hydrostatic`]) the fluid's pressure term
//! carries `p* − p_h` at the foot of the normal on the wall plane, and the reference's own
//! resultant reaches the fluid as the body force `−ω_i ρ_h,i g` instead. A wall group then
//! feels that departure through the kernel sums plus the reference pressure on its wetted
//! elements, `Σ_k s_k p_h(r_k) n_k` (each element's midpoint value: exact for the linear part
//! on flat elements). The kernel sum of the whole `p*` would put the boundary quadrature error
//! on the hydrostatic load (2.2 % of a still tank's weight at H/Δ = 25); this way the fluid's
//! momentum balance against the wall forces closes to `Σ_i ω_i ρ_h,i g − ∮ p_h n`, the
//! particle-volume quadrature of `∫ ρ_h g`. Wetted: the element has a fluid particle within
//! the kernel support (dry walls above a free surface carry no reference load).

use super::FluxParams;
use crate::eos::Tait;
use crate::fluxes::FluxFields;
use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::WallList;
use crate::reconstruct::{Limiter, Spread};
use crate::riemann::{RiemannSolver, Side};
use crate::walls::{Slip, Walls};
use rayon::prelude::*;

/// Interface pressure of the wall's mirror Riemann problem (case key `scheme.wall_pressure`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallPressure {
    /// PVRS, full acoustic term: `p* = p_L + ρ_L c_L (v_L − v_k)·n_k` (default).
    Pvrs,
    /// The scheme's fluid–fluid interface solver on the mirror problem.
    Scheme,
    /// The extrapolated fluid pressure `p_L` alone: no impermeability term (particles cross
    /// walls in impacts; kept to measure what the acoustic term costs).
    Extrapolated,
}

/// How far the particle's state is extrapolated to a wall (case key
/// `scheme.wall_extrapolation`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum WallExtrapolation {
    /// The gradient's extrapolation bounded by the particle's neighbour spread (default;
    /// [`crate::reconstruct::Spread`]).
    Bounded,
    /// The gradient's extrapolation as it is (the paper's; a sheet one particle thick on a
    /// wall can then throw particles off, docs/validation.md).
    Unbounded,
}

/// Force of the fluid on one wall group.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WallForce<const D: usize> {
    /// Pressure part.
    pub pressure: Vector<D>,
    /// Viscous part.
    pub viscous: Vector<D>,
}

/// The wall pressure `p*` that particle `i` and the element `k` (normal `n`, velocity `v_k`,
/// at the distance `d` from the particle along `n`) exchange: the particle's state
/// extrapolated along `n` to the wall plane, `ρ_L = ρ_base + lim(∇ρ·n d, ±S_ρ)`,
/// `v_L = v_i + lim(∇v·n d, ±S_v)`, then the mirror Riemann problem of `choice`. The second
/// argument of the limiter is the particle's [`Spread`] (the largest difference to a fluid
/// neighbour) with the sign of the first: as a fluid pair's MUSCL step limits its
/// extrapolation by the pair's difference, the wall's is limited by the largest difference
/// the support holds (with `scheme.limiter = "none"` it stays unlimited). Without a spread
/// (`scheme.wall_extrapolation = "unbounded"`) the second argument is the first. `ρ_base` is the
/// particle's density (with the hydrostatic reference, the reference at the foot plus the
/// particle's departure). One function for the fluxes and for the wall-pressure probes
/// (`crate::wall_pressure`), so that what a probe reads is what the wall feels.
#[allow(clippy::too_many_arguments)]
#[inline]
pub fn wall_interface_pressure<const D: usize, R: RiemannSolver, L: Limiter>(
    riemann: &R,
    limiter: &L,
    choice: WallPressure,
    eos: &Tait,
    rho_base: f64,
    grad_rho: Vector<D>,
    v_i: Vector<D>,
    grad_vel: &Matrix<D>,
    spread: Option<&Spread<D>>,
    n: Vector<D>,
    vk: Vector<D>,
    d: f64,
) -> f64 {
    let s = grad_rho.dot(&n) * d;
    let rho_l = rho_base + limiter.limit(s, spread.map_or(s, |b| b.rho.copysign(s)));
    let mut v_l = v_i;
    for c in 0..D {
        let s = Vector(grad_vel.0[c]).dot(&n) * d;
        v_l.0[c] += limiter.limit(s, spread.map_or(s, |b| b.vel.0[c].copysign(s)));
    }
    let u = (v_l - vk).dot(&n);
    let (pl, cl) = (eos.pressure(rho_l), eos.sound_speed(rho_l));
    let left = Side {
        rho: rho_l,
        p: pl,
        u,
        c: cl,
    };
    let mirror = Side { u: -u, ..left };
    match choice {
        WallPressure::Pvrs => pl + rho_l * cl * u,
        WallPressure::Scheme => riemann.solve(&left, &mirror).p,
        WallPressure::Extrapolated => pl,
    }
}

/// Adds the fluid–wall terms to `dvol` and `dmom` and returns the force on each wall group.
/// `spread` bounds each row's extrapolation to the walls
/// ([`crate::reconstruct::neighbour_spread`]; `None`: unbounded).
#[allow(clippy::too_many_arguments)]
pub fn ale_wall_fluxes<const D: usize, K: Kernel<D>, R: RiemannSolver, L: Limiter>(
    wl: &WallList<D>,
    walls: &Walls<D>,
    kernel: &K,
    riemann: &R,
    limiter: &L,
    wall_pressure: WallPressure,
    params: &FluxParams,
    f: &FluxFields<D>,
    spread: Option<&[Spread<D>]>,
    dvol: &mut [f64],
    dmom: &mut [Vector<D>],
) -> Vec<WallForce<D>> {
    let eos = params.eos;
    let two_mu = 2.0 * params.mu;
    let eta2 = 0.01 * params.h * params.h;
    let no_slip: Vec<bool> = walls
        .groups
        .iter()
        .map(|g| g.slip == Slip::NoSlip)
        .collect();
    let per_row: Vec<Vec<(u16, WallForce<D>)>> = dvol
        .par_iter_mut()
        .zip(dmom.par_iter_mut())
        .enumerate()
        .map(|(i, (dw, dq))| {
            let mut row: Vec<(u16, WallForce<D>)> = Vec::new();
            if wl.range(i).is_empty() {
                return row;
            }
            let (rho_i, v_i, gr_i, gv_i, w_i, sp_i) = (
                f.rho[i],
                f.vel[i],
                f.grad_rho[i],
                &f.grad_vel[i],
                f.vol[i],
                spread.map(|s| &s[i]),
            );
            for p in wl.range(i) {
                let k = wl.k[p] as usize;
                let (n, vk, g) = (walls.normal[k], walls.vel[k], walls.group[k]);
                let a = w_i * walls.area[k] * kernel.w(wl.r[p]);
                // Distance to the element's plane along n (r_k − r_i = −dr).
                let d = (-wl.dr[p]).dot(&n).abs();
                // With the hydrostatic reference: the reference at the foot of the normal on the
                // wall plane (exact) plus the extrapolated departure.
                let (rho_base, p_ref) = match &f.hydrostatic {
                    None => (rho_i, 0.0),
                    Some(hs) => {
                        let a = hs.potential[i] + hs.state.potential_gradient().dot(&n) * d;
                        let foot = hs.state.density_at(a);
                        (foot + rho_i - hs.density[i], eos.pressure(foot))
                    }
                };
                let p_star = wall_interface_pressure(
                    riemann,
                    limiter,
                    wall_pressure,
                    &eos,
                    rho_base,
                    gr_i,
                    v_i,
                    gv_i,
                    sp_i,
                    n,
                    vk,
                    d,
                );
                // Well-balanced gravity: the fluid feels p* less the hydrostatic pressure at
                // the foot; the wall feels the whole p*.
                let fp = n * (2.0 * (p_star - p_ref) * a);
                let mut fv = Vector::<D>::ZERO;
                if two_mu != 0.0 && no_slip[g as usize] {
                    fv = (vk - v_i) * (two_mu * a * d / (d * d + eta2));
                }
                *dq += fv - fp;
                *dw += a * (vk - v_i).dot(&n);
                match row.iter_mut().find(|(h, _)| *h == g) {
                    Some((_, wf)) => {
                        wf.pressure += fp;
                        wf.viscous -= fv;
                    }
                    None => row.push((
                        g,
                        WallForce {
                            pressure: fp,
                            viscous: -fv,
                        },
                    )),
                }
            }
            row
        })
        .collect();
    let mut forces = vec![WallForce::<D>::default(); walls.groups.len()];
    for row in per_row {
        for (g, wf) in row {
            forces[g as usize].pressure += wf.pressure;
            forces[g as usize].viscous += wf.viscous;
        }
    }
    if let Some(hs) = &f.hydrostatic {
        let mut wetted = vec![false; walls.len()];
        for &k in &wl.k {
            wetted[k as usize] = true;
        }
        for k in (0..walls.len()).filter(|&k| wetted[k]) {
            let p = hs.state.pressure(walls.pos[k]);
            forces[walls.group[k] as usize].pressure += walls.normal[k] * (walls.area[k] * p);
        }
    }
    forces
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::reconstruct::{Minmod, Unlimited};
    use crate::riemann::Pvrs;

    /// `p*` of a particle at ρ = 1001 moving at 200 m/s along a wall below it, 0.6 mm away.
    fn p_star<L: Limiter>(
        limiter: &L,
        grad_rho: Vector<2>,
        grad_vel: Matrix<2>,
        spread: Option<&Spread<2>>,
    ) -> f64 {
        let eos = Tait::new(1000.0, 1000.0, 7.0);
        wall_interface_pressure(
            &Pvrs,
            limiter,
            WallPressure::Pvrs,
            &eos,
            1001.0,
            grad_rho,
            Vector([200.0, 0.0]),
            &grad_vel,
            spread,
            Vector([0.0, -1.0]),
            Vector::ZERO,
            0.0006,
        )
    }

    /// The wall's extrapolation is bounded by the particle's neighbour spread: a gradient far
    /// larger than any difference the support holds (the nearly singular `L_i` of a sheet one
    /// particle thick) moves `p*` no further than the spread allows, with no spread the state
    /// is the particle's own (first order), and within the spread the extrapolation is the
    /// gradient's, as before.
    #[test]
    fn the_extrapolation_to_a_wall_is_bounded_by_the_neighbour_spread() {
        let eos = Tait::new(1000.0, 1000.0, 7.0);
        // The particle's own state moves along the wall (u·n = 0): no acoustic term.
        let own = eos.pressure(1001.0);
        // What a sheet's gradient gave next to the cup: |∇v| h = 7.7e3 m/s, |∇ρ| h = 1.8e3.
        let h = 0.004;
        let wild_rho = Vector([0.0, -1.8e3 / h]);
        let wild_vel = Matrix([[0.0, 0.0], [0.0, 7.7e3 / h]]);
        let none = Spread::default();
        assert_eq!(p_star(&Minmod, wild_rho, wild_vel, Some(&none)), own);
        let spread = Spread {
            rho: 0.5,
            vel: Vector([3.0, 2.0]),
        };
        let (rho_l, u) = (1001.0 + 0.5, 2.0);
        let bounded = eos.pressure(rho_l) + rho_l * eos.sound_speed(rho_l) * u;
        let got = p_star(&Minmod, wild_rho, wild_vel, Some(&spread));
        assert!(
            (got - bounded).abs() < 1e-9 * bounded,
            "{got} against {bounded}"
        );
        // Unbounded before: 1.8e3/h · 0.6 mm = 270 kg/m³ and 1155 m/s into the wall.
        let unlimited = p_star(&Unlimited, wild_rho, wild_vel, None);
        assert!(unlimited > 100.0 * got, "{unlimited}");
        // A gentle gradient inside the spread: the plain extrapolation.
        let (g_rho, g_v) = (Vector([0.0, -100.0]), Matrix([[0.0, 0.0], [0.0, 1000.0]]));
        let (rho_l, u) = (1001.0 + 0.06, 0.6);
        let plain = eos.pressure(rho_l) + rho_l * eos.sound_speed(rho_l) * u;
        let got = p_star(&Minmod, g_rho, g_v, Some(&spread));
        assert!((got - plain).abs() < 1e-9 * plain, "{got} against {plain}");
    }
}
