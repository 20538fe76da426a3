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
    neighbour_spread, renormalised_gradients, FirstOrder, Limiter, LimiterChoice, Minmod, Spread,
    Unlimited, VanAlbada,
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
/// where `Γ < min_fraction`). See the module docs. On several ranks (collective, the same
/// `points` on every rank) each rank sums over its own particles and the sums are added.
pub fn sample<const D: usize>(
    sim: &Simulation<D>,
    points: &[(Vector<D>, usize)],
    min_fraction: f64,
) -> Result<Vec<(f64, f64)>, neighbors::Error> {
    let h = sim.params.h;
    let local = match sim.params.scheme.kernel {
        KernelChoice::WendlandC6 => with_kernel(sim, &WendlandC6::<D>::new(h), points),
        KernelChoice::WendlandC2 => with_kernel(sim, &WendlandC2::<D>::new(h), points),
    };
    // On several ranks every rank's sums, added in rank order; a rank whose search failed
    // joins with zeros and returns its error after (the caller fails every rank with it).
    let mut sums = match &local {
        Ok(s) => s.clone(),
        Err(_) => vec![0.0; 2 * points.len()],
    };
    sim.comm().all_reduce_sum(&mut sums);
    local?;
    Ok(sums
        .chunks_exact(2)
        .map(|s| {
            let (num, gamma) = (s[0], s[1]);
            if gamma >= min_fraction && gamma > 0.0 {
                (num / gamma, gamma)
            } else {
                (f64::NAN, gamma)
            }
        })
        .collect())
}

/// The wall pressure of every wall element, at its own position (for the VTK frames;
/// collective on several ranks).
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
) -> Result<Vec<f64>, neighbors::Error> {
    let s = sim.params.scheme;
    match s.riemann {
        RiemannChoice::Pvrs => with_riemann(sim, k, &Pvrs, points),
        RiemannChoice::LowDissipation => with_riemann(
            sim,
            k,
            &LowDissipationPvrs {
                eta: s.eta,
                beta_min: s.beta_min,
            },
            points,
        ),
    }
}

fn with_riemann<const D: usize, K: Kernel<D>, R: RiemannSolver>(
    sim: &Simulation<D>,
    k: &K,
    r: &R,
    points: &[(Vector<D>, usize)],
) -> Result<Vec<f64>, neighbors::Error> {
    match sim.params.scheme.limiter {
        LimiterChoice::Minmod => at_points(sim, k, r, &Minmod, points),
        LimiterChoice::VanAlbada => at_points(sim, k, r, &VanAlbada, points),
        LimiterChoice::None => at_points(sim, k, r, &Unlimited, points),
        LimiterChoice::FirstOrder => at_points(sim, k, r, &FirstOrder, points),
    }
}

/// This rank's `(Σ ω W p*, Σ ω W)` at every point, flat.
fn at_points<const D: usize, K: Kernel<D>, R: RiemannSolver, L: Limiter>(
    sim: &Simulation<D>,
    kernel: &K,
    riemann: &R,
    limiter: &L,
    points: &[(Vector<D>, usize)],
) -> Result<Vec<f64>, neighbors::Error> {
    // With symmetry planes the mirror ghosts count, two supports deep, so that the ghosts
    // within a support of a probe have whole supports for their gradients.
    let support = sim.support();
    let view = sim.sampling_view(2.0 * support);
    let (domain, walls) = (&sim.domain, &view.walls);
    let (pos, vol, rho, vel) = (&view.pos, &view.vol, &view.rho, &view.vel);
    let n = pos.len();
    let grid = CellGrid::build(domain, pos, support)?;
    // The gradients of the solver's MUSCL step (with the hydrostatic reference, of the
    // density's departure from it), with its no-slip wall velocities, and the neighbour
    // spreads that bound their extrapolation.
    let (mut grad_rho, mut grad_vel) = (vec![Vector::<D>::ZERO; n], vec![Matrix::<D>::ZERO; n]);
    let bounded = sim.params.scheme.wall_extrapolation == crate::fluxes::WallExtrapolation::Bounded;
    let mut spread = vec![Spread::<D>::default(); if bounded { n } else { 0 }];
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
            vel,
            &mut grad_rho,
            &mut grad_vel,
        );
        if bounded {
            neighbour_spread(&nl, None, &slope, vel, n, &mut spread);
        }
    }
    let eos = sim.params.eos;
    let choice = sim.params.scheme.wall_pressure;
    let summed = view.summed.as_deref();
    // (Σ ω W p*, Σ ω W) at every point, over this rank's rows.
    let sums: Vec<f64> = points
        .par_iter()
        .flat_map_iter(|&(x0, k)| {
            let (nk, vk, rk) = (walls.normal[k], walls.vel[k], walls.pos[k]);
            let (mut num, mut gamma) = (0.0, 0.0);
            grid.for_each_candidate(&domain.wrap(x0), |i| {
                if summed.is_some_and(|s| !s[i]) {
                    return;
                }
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
                    bounded.then(|| &spread[i]),
                    nk,
                    vk,
                    d,
                );
                num += w * p;
                gamma += w;
            });
            [num, gamma]
        })
        .collect();
    Ok(sums)
}

/// The wall pressure and fluid fraction `Γ` at the wall elements `elements` (indices into
/// `walls`) from the pairs of a step's own wall list `wl` over the particles at `vol`, `rho`
/// and `vel` (the last stage's): `Σ_i ω_i W_ik p*_ik / Σ_i ω_i W_ik` as in [`sample`], with
/// `p*_ik` the first-order mirror problem (the particle's own state, no extrapolation), the
/// case's `scheme.wall_pressure` choice. NaN where `Γ` is zero. What an inlet reads at the end
/// of every step (`crate::population::Inlet`): no neighbour search of its own, so it costs a
/// pass over the wall pairs. Sums run in particle order on one thread, so the result does not
/// depend on the thread count; on several ranks (collective) each rank's sums are added in
/// rank order. `more` adds the pairs of a second list whose row `j` is particle `rows[j]`
/// (on ranks with symmetry planes: the ghosts of the owned rows, which the stage's list,
/// of the owned rows only, does not hold).
#[allow(clippy::too_many_arguments)]
pub fn element_pressures_from_pairs<const D: usize>(
    sim: &Simulation<D>,
    wl: &WallList<D>,
    more: Option<(&WallList<D>, &[usize])>,
    walls: &Walls<D>,
    vol: &[f64],
    rho: &[f64],
    vel: &[Vector<D>],
    elements: &[usize],
) -> Vec<(f64, f64)> {
    let (s, h, eos) = (sim.params.scheme, sim.params.h, &sim.params.eos);
    let ld = LowDissipationPvrs {
        eta: s.eta,
        beta_min: s.beta_min,
    };
    let w = s.wall_pressure;
    let args = (wl, more, walls, vol, rho, vel, elements, sim.comm());
    match (s.kernel, s.riemann) {
        (KernelChoice::WendlandC6, RiemannChoice::Pvrs) => {
            from_pairs(&WendlandC6::<D>::new(h), &Pvrs, w, eos, args)
        }
        (KernelChoice::WendlandC6, RiemannChoice::LowDissipation) => {
            from_pairs(&WendlandC6::<D>::new(h), &ld, w, eos, args)
        }
        (KernelChoice::WendlandC2, RiemannChoice::Pvrs) => {
            from_pairs(&WendlandC2::<D>::new(h), &Pvrs, w, eos, args)
        }
        (KernelChoice::WendlandC2, RiemannChoice::LowDissipation) => {
            from_pairs(&WendlandC2::<D>::new(h), &ld, w, eos, args)
        }
    }
}

/// The pair list, walls, volumes, densities, velocities and elements of
/// [`element_pressures_from_pairs`].
type PairArgs<'a, const D: usize> = (
    &'a WallList<D>,
    Option<(&'a WallList<D>, &'a [usize])>,
    &'a Walls<D>,
    &'a [f64],
    &'a [f64],
    &'a [Vector<D>],
    &'a [usize],
    &'a dyn crate::parallel::Communicator,
);

fn from_pairs<const D: usize, K: Kernel<D>, R: RiemannSolver>(
    kernel: &K,
    riemann: &R,
    choice: crate::fluxes::WallPressure,
    eos: &crate::eos::Tait,
    (wl, more, walls, vol, rho, vel, elements, comm): PairArgs<D>,
) -> Vec<(f64, f64)> {
    let mut slot = vec![usize::MAX; walls.len()];
    for (s, &k) in elements.iter().enumerate() {
        slot[k] = s;
    }
    let (mut num, mut gamma) = (vec![0.0; elements.len()], vec![0.0; elements.len()]);
    let rows = wl.start.len().saturating_sub(1).min(vol.len());
    // (list, its row, the particle) in row order: the stage's list, then `more`'s.
    let own = (0..rows).map(|i| (wl, i, i));
    let extra = more
        .into_iter()
        .flat_map(|(l, r)| r.iter().enumerate().map(move |(j, &i)| (l, j, i)));
    for (wl, row, i) in own.chain(extra) {
        for e in wl.start[row]..wl.start[row + 1] {
            let k = wl.k[e] as usize;
            let s = slot[k];
            if s == usize::MAX {
                continue;
            }
            let w = vol[i] * kernel.w(wl.r[e]);
            if w <= 0.0 {
                continue;
            }
            let p = crate::fluxes::wall_interface_pressure(
                riemann,
                &FirstOrder,
                choice,
                eos,
                rho[i],
                Vector::ZERO,
                vel[i],
                &Matrix::ZERO,
                None,
                walls.normal[k],
                walls.vel[k],
                0.0,
            );
            num[s] += w * p;
            gamma[s] += w;
        }
    }
    // On ranks each rank summed its own particles (the rows of `wl`): the sums over all.
    if comm.size() > 1 {
        let k = num.len();
        num.extend_from_slice(&gamma);
        comm.all_reduce_sum(&mut num);
        gamma.copy_from_slice(&num[k..]);
        num.truncate(k);
    }
    num.iter()
        .zip(&gamma)
        .map(|(&a, &g)| if g > 0.0 { (a / g, g) } else { (f64::NAN, g) })
        .collect()
}
