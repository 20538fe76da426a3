//! The wall's own pressure: the interface pressure `p*` of the boundary-integral wall terms
//! (the mirror Riemann problem between a particle and the wall, `fluxes::ale_wall`),
//! kernel-averaged onto a point of the wall — the paper's "noise-free wall pressure" of the
//! plate (§7.3, Fig. 18–19) and of the 3D plate (§8.1, Fig. 21).
//!
//! At a wall point `x₀` carried by element `k` (normal `n_k` out of the fluid, velocity `v_k`)
//!
//! `p_w(x₀) = Σ_i ω_i W(x₀ − x_i) p*_ik / Σ_i ω_i W(x₀ − x_i)`,
//!
//! over the particles within the kernel support of `x₀`, with `p*_ik` exactly what particle
//! `i` would exchange with element `k` in the momentum equation
//! ([`crate::fluxes::wall_interface_pressure`]: the particle's density and velocity
//! extrapolated along `n_k` to the wall plane with the case's limiter and the renormalised
//! gradients, then the case's `scheme.wall_pressure` solver). With the PVRS default,
//! `p* = p_L + ρ_L c_L (v_L − v_k)·n_k`: the extrapolated pressure plus the acoustic term of the
//! normal velocity left at the wall. That term is what holds the fluid off the wall, so this
//! is the pressure the plate force integrates (`Σ_k s_k n_k · 2Σ_i ω_i W_ik p*_ik`), not an
//! estimate of it from the fluid side as the Shepard and MLS probes are.
//!
//! Normalisation: the plate force uses the half-support factor 2 (`Σ_i ω_i W_ik ≈ ½` on a
//! flat wall); the probe divides by the actual `Γ = Σ_i ω_i W`, so it stays a weighted mean
//! of the `p*` there where the sheet over the wall is thinner than the support (`Γ < ½`,
//! the far field of the jets) or near a free-surface edge. Where `Γ` is below the probe's
//! `min_fraction` the point is dry (NaN).
//!
//! Near a free surface the extrapolated state is that of the particles, without a surface
//! condition, so far out on a thin sheet (one or two particles thick) `p*` carries the
//! particles' own pressure noise; on the jets' plates `|x| ≤ 2H` the sheet is ≥ 5Δ thick at
//! H/Δ = 10.
//!
//! Like the other diagnostics, the pairs and gradients come from a cell list built here, so
//! sampling does not change the run; the sums run in the grid's order on one thread per
//! point, so the result does not depend on the thread count.

use crate::kernel::{Kernel, KernelChoice, WendlandC2, WendlandC6};
use crate::math::{Matrix, Vector};
use crate::neighbors::{self, CellGrid, NeighborList, WallList};
use crate::reconstruct::{
    renormalised_gradients, FirstOrder, Limiter, LimiterChoice, Minmod, Unlimited, VanAlbada,
};
use crate::riemann::{LowDissipationPvrs, Pvrs, RiemannChoice, RiemannSolver};
use crate::solver::Simulation;
use crate::walls::{Slip, Walls};
use rayon::prelude::*;

/// The wall element a point belongs to: the nearest element within `within` (e.g. the kernel
/// support), `None` when no element is that close.
pub fn nearest_element<const D: usize>(
    walls: &Walls<D>,
    at: Vector<D>,
    within: f64,
) -> Option<usize> {
    let mut best: Option<(usize, f64)> = None;
    for (k, x) in walls.pos.iter().enumerate() {
        let r = (*x - at).norm();
        if r <= within && best.is_none_or(|(_, b)| r < b) {
            best = Some((k, r));
        }
    }
    best.map(|(k, _)| k)
}

/// The wall pressure and the fluid fraction `Γ` at each `(point, element)` of `points` (NaN
/// where `Γ < min_fraction`). See the module docs.
pub fn sample<const D: usize>(
    sim: &Simulation<D>,
    points: &[(Vector<D>, usize)],
    min_fraction: f64,
) -> Result<Vec<(f64, f64)>, neighbors::Error> {
    let h = sim.params.h;
    match sim.params.scheme.kernel {
        KernelChoice::WendlandC6 => {
            with_kernel(sim, &WendlandC6::<D>::new(h), points, min_fraction)
        }
        KernelChoice::WendlandC2 => {
            with_kernel(sim, &WendlandC2::<D>::new(h), points, min_fraction)
        }
    }
}

/// The wall pressure of every wall element, at its own position (for the VTK frames).
pub fn element_pressures<const D: usize>(
    sim: &Simulation<D>,
    min_fraction: f64,
) -> Result<Vec<f64>, neighbors::Error> {
    let points: Vec<(Vector<D>, usize)> = sim.walls.pos.iter().copied().zip(0..).collect();
    Ok(sample(sim, &points, min_fraction)?
        .into_iter()
        .map(|(p, _)| p)
        .collect())
}

fn with_kernel<const D: usize, K: Kernel<D>>(
    sim: &Simulation<D>,
    k: &K,
    points: &[(Vector<D>, usize)],
    min_fraction: f64,
) -> Result<Vec<(f64, f64)>, neighbors::Error> {
    let s = sim.params.scheme;
    match s.riemann {
        RiemannChoice::Pvrs => with_riemann(sim, k, &Pvrs, points, min_fraction),
        RiemannChoice::LowDissipation => with_riemann(
            sim,
            k,
            &LowDissipationPvrs {
                eta: s.eta,
                beta_min: s.beta_min,
            },
            points,
            min_fraction,
        ),
    }
}

fn with_riemann<const D: usize, K: Kernel<D>, R: RiemannSolver>(
    sim: &Simulation<D>,
    k: &K,
    r: &R,
    points: &[(Vector<D>, usize)],
    min_fraction: f64,
) -> Result<Vec<(f64, f64)>, neighbors::Error> {
    match sim.params.scheme.limiter {
        LimiterChoice::Minmod => at_points(sim, k, r, &Minmod, points, min_fraction),
        LimiterChoice::VanAlbada => at_points(sim, k, r, &VanAlbada, points, min_fraction),
        LimiterChoice::None => at_points(sim, k, r, &Unlimited, points, min_fraction),
        LimiterChoice::FirstOrder => at_points(sim, k, r, &FirstOrder, points, min_fraction),
    }
}

fn at_points<const D: usize, K: Kernel<D>, R: RiemannSolver, L: Limiter>(
    sim: &Simulation<D>,
    kernel: &K,
    riemann: &R,
    limiter: &L,
    points: &[(Vector<D>, usize)],
    min_fraction: f64,
) -> Result<Vec<(f64, f64)>, neighbors::Error> {
    let (domain, walls) = (&sim.domain, &sim.walls);
    let pos = &sim.particles.pos;
    let vol = &sim.particles.vol;
    let (rho, vel, _) = sim.primitives();
    let n = pos.len();
    let support = sim.support();
    let grid = CellGrid::build(domain, pos, support)?;
    // The gradients of the solver's MUSCL step (with the hydrostatic reference, of the
    // density's departure from it), with its no-slip wall velocities.
    let (mut grad_rho, mut grad_vel) = (vec![Vector::<D>::ZERO; n], vec![Matrix::<D>::ZERO; n]);
    let hs = sim.hydrostatic.as_ref();
    let rho_h: Vec<f64> = match hs {
        Some(hs) => pos
            .iter()
            .map(|x| hs.density_at(hs.potential(*x)))
            .collect(),
        None => Vec::new(),
    };
    if sim.params.scheme.limiter != LimiterChoice::FirstOrder {
        let nl = NeighborList::build(&grid, domain, pos, support);
        let wl = WallList::build(domain, pos, &walls.pos, support)?;
        let prescribed: Vec<bool> = walls
            .groups
            .iter()
            .map(|g| g.slip == Slip::NoSlip && sim.params.nu > 0.0)
            .collect();
        let no_slip = (!wl.is_empty() && prescribed.iter().any(|&b| b)).then_some((
            &wl,
            walls,
            &prescribed[..],
        ));
        let slope: Vec<f64> = match hs {
            Some(_) => rho.iter().zip(&rho_h).map(|(r, h)| r - h).collect(),
            None => rho.clone(),
        };
        renormalised_gradients(
            &nl,
            no_slip,
            kernel,
            vol,
            &slope,
            &vel,
            &mut grad_rho,
            &mut grad_vel,
        );
    }
    let eos = sim.params.eos;
    let choice = sim.params.scheme.wall_pressure;
    Ok(points
        .par_iter()
        .map(|&(x0, k)| {
            let (nk, vk, rk) = (walls.normal[k], walls.vel[k], walls.pos[k]);
            let (mut num, mut gamma) = (0.0, 0.0);
            grid.for_each_candidate(&domain.wrap(x0), |i| {
                let w = vol[i] * kernel.w(domain.min_image(pos[i] - x0).norm());
                if w <= 0.0 {
                    return;
                }
                // Distance to the element's plane along its normal, as in the wall terms.
                let d = domain.min_image(rk - pos[i]).dot(&nk).abs();
                let base = match hs {
                    None => rho[i],
                    Some(hs) => {
                        let a = hs.potential(pos[i]) + hs.potential_gradient().dot(&nk) * d;
                        hs.density_at(a) + rho[i] - rho_h[i]
                    }
                };
                let p = crate::fluxes::wall_interface_pressure(
                    riemann,
                    limiter,
                    choice,
                    &eos,
                    base,
                    grad_rho[i],
                    vel[i],
                    &grad_vel[i],
                    nk,
                    vk,
                    d,
                );
                num += w * p;
                gamma += w;
            });
            if gamma >= min_fraction && gamma > 0.0 {
                (num / gamma, gamma)
            } else {
                (f64::NAN, gamma)
            }
        })
        .collect())
}
