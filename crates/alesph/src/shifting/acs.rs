//! Advection Correction Step (paper §6, Eq. 16; Rastelli et al.), fluid terms, with the signs
//! derived in METHOD.md §4 from the ALE equations with the fluid frozen and `v0 = δr/Δt*`
//! (the printed signs are not mutually consistent; the tests of METHOD.md §4 decide):
//!
//! - volume: `ω̄_i − ω_i = ω_i Σ_j (δr_j − δr_i)·∇W_ij ω_j`
//! - mass: `m̄_i − m_i = ω_i Σ_j (ρ_i δr_i + ρ_j δr_j)·∇W_ij ω_j`
//! - momentum: `m̄_i v̄_i − m_i v_i = ω_i Σ_j (ρ_i v_i (δr_i·∇W_ij) + ρ_j v_j (δr_j·∇W_ij)) ω_j`
//!
//! evaluated on the particle arrangement before the shift.
//!
//! On an irregular arrangement the mass flux carries `2 ρ_i δr_i·∇C_i` more than the volume
//! flux (METHOD.md §4), so a uniform density changes by `2ρ δr·∇C`: systematic, since L-NIIPS
//! shifts against ∇C. `AcsVolume::Consistent` gives the volume the mass flux's operator,
//! `ω̄_i − ω_i = ω_i Σ_j (δr_i + δr_j)·∇W_ij ω_j`, which equals the paper's on a regular
//! lattice (tests 1 and 2 hold for both), keeps a uniform density exactly uniform on any
//! arrangement, and conserves the total volume (it is antisymmetric). The mass and momentum terms are
//! antisymmetric in `(i, j)`, so a periodic box keeps its totals.
//!
//! Wall terms ([`AcsWalls`]; walls never move, `δr_k = 0`). Eq. 20 with METHOD.md §4's signs:
//! volume `−ω_i Σ_k (δr_i·n_k) W_ik s_k` (`+` with the consistent volume), mass
//! `+ω_i Σ_k ρ_i (δr_i·n_k) W_ik s_k`, momentum `+ω_i Σ_k ρ_i v_i (δr_i·n_k) W_ik s_k`. They are
//! the symmetric form's closure of the kernel sum, `(F_i + F_k)·n_k` with the wall's flux
//! `F_k = 0`, not the flux through the wall: a wall is impermeable and does not move, so no
//! mass crosses it, and summed over a closed domain these terms leave
//! `Σ_i m_i δr_i·Σ_k s_k W_ik n_k ≠ 0` each step. Shifting next to a wall under a pressure
//! gradient or along a curved wall is steady, so the mass drifts steadily (a closed tank
//! gained 0.18 % over ten √(H/g), a Couette flow 0.54 %; issue "still water").
//!
//! The default, [`AcsWalls::Impermeable`], carries no mass or momentum through walls (the fluid
//! fluxes are antisymmetric, so the total mass is exact to rounding) and gives the volume the
//! wall term that keeps a uniform density uniform with that mass flux: with the consistent
//! volume flux none, with the paper's `−2 ω_i Σ_k (δr_i·n_k) W_ik s_k` (the mass flux without
//! wall term exceeds the paper's volume flux by `2 ρ_i δr_i·(∇C_i − Σ_k s_k W_ik n_k)`; this
//! removes the wall part, leaving the bulk's `2ρ_i δr_i·∇C_i` of METHOD.md §4). Without any
//! wall term (`AcsWalls::None`, the paper's "without wall contribution") the density changes by
//! `2ρ δr·Σ_k s_k W_ik n_k` next to walls: the noise of the paper's Fig. 12.
//!
//! **At a free surface** ([`advection_correction_at`] with a [`Surface`]). The mass and
//! momentum fluxes are antisymmetric pair fluxes and need nothing: they move mass between
//! particles, none through the surface. The paper's volume flux is a difference-form
//! divergence; its pair terms do not cancel, and summed over the particles it changes the total
//! volume by `Σ_i Δω_i = −2 Σ_i ω_i δr_i·∇C_i`. In the bulk that is the `2ρ δr·∇C` defect of
//! METHOD.md §4, small after shifting. Within a kernel radius of a free surface `∇C_i` is the
//! truncation of the support, `h|∇C| = O(0.1–1)` along the inward normal, so any shift with a
//! component along it — and any shift of a neighbour that enters `∇C_i`'s pairs — creates volume
//! that no flux backs: the free surface bounds the fluid and the shifting does not move it (the
//! fluid is frozen, `v0 = δr/Δt*`), so the fluid's volume cannot change. (The paper's wall
//! closure, Eq. 20, completes the truncated sum with the wall elements; a free surface has no
//! elements to complete it with.) So pairs of the surface band use the antisymmetric,
//! mass-consistent volume flux `(δr_i + δr_j)·∇W_ij` of `AcsVolume::Consistent` instead: with
//! `m_ij = max(θ_i, θ_j)` (`θ` the normal-removal weight of `surface.rs`: 1 on surface and
//! second-layer particles, ramped to 0 at the kernel radius) the pair's self term carries the
//! sign `s_ij = s + (1 − s) m_ij` (`s = −1` for the paper's flux), so a pair with a surface or
//! second-layer particle exchanges volume and creates none, and the density there stays
//! uniform with the mass flux; the ramp joins the bulk's form continuously. The wall terms of a
//! particle follow its own `s_i = s + (1 − s) θ_i` (at a contact line the band's volume flux is
//! the consistent one, whose impermeable wall term is zero). `AcsVolume::Consistent` is
//! unchanged by all this (`s = 1`).

use super::surface::Surface;
use crate::kernel::Kernel;
use crate::math::Vector;
use crate::neighbors::{NeighborList, WallList};
use crate::particles::Particles;
use crate::walls::Walls;
use rayon::prelude::*;

/// The wall terms of the ACS (case key `acs.walls`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AcsWalls {
    /// No mass or momentum through walls; the volume term that keeps a uniform density uniform
    /// (default).
    Impermeable,
    /// Eq. (20) (METHOD.md §4 signs): mass, momentum and volume terms.
    Paper,
    /// None (the paper's "without wall contribution").
    None,
}

/// Which volume flux the ACS uses (case key `shifting.acs_volume`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum AcsVolume {
    /// Eq. (16): `ω_i Σ_j (δr_j − δr_i)·∇W_ij ω_j`.
    Paper,
    /// `ω_i Σ_j (δr_i + δr_j)·∇W_ij ω_j`, consistent with the mass flux.
    Consistent,
}

/// Applies the ACS for the total shifts `shift` to the particles' volumes, masses and momenta,
/// using the pre-shift neighbour list `nl` and pre-shift densities and velocities (positions are
/// not touched: the shifting has moved them already). No free surface: see
/// [`advection_correction_at`].
#[allow(clippy::too_many_arguments)]
pub fn advection_correction<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>, AcsWalls)>,
    kernel: &K,
    shift: &[Vector<D>],
    rho: &[f64],
    vel: &[Vector<D>],
    volume: AcsVolume,
    particles: &mut Particles<D>,
) {
    advection_correction_at(nl, walls, kernel, shift, rho, vel, volume, None, particles)
}

/// [`advection_correction`] with the free-surface constraint `surface` of the pre-shift
/// arrangement (module documentation: the surface band's pairs use the antisymmetric volume
/// flux); `None` is the plain ACS, bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn advection_correction_at<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>, AcsWalls)>,
    kernel: &K,
    shift: &[Vector<D>],
    rho: &[f64],
    vel: &[Vector<D>],
    volume: AcsVolume,
    surface: Option<&Surface<D>>,
    particles: &mut Particles<D>,
) {
    let sign = match volume {
        AcsVolume::Paper => -1.0,
        AcsVolume::Consistent => 1.0,
    };
    // Sign of the self term of the volume flux for a particle of weight `t`, `s + (1 − s) t`.
    let blend = |t: f64| sign + (1.0 - sign) * t;
    // Each wall element's term `δr_i·n_k W_ik s_k` enters the volume with `cv(s_i)` and the
    // mass and momentum (times ρ_i, ρ_i v_i) with `cm`; a treatment with both zero for every
    // particle skips the loop.
    let wall_terms = walls.and_then(|(wl, wall, kind)| {
        let (cv, cm): (fn(f64) -> f64, f64) = match kind {
            AcsWalls::Paper => (|s| s, 1.0),
            AcsWalls::Impermeable => (|s| s - 1.0, 0.0),
            AcsWalls::None => (|_| 0.0, 0.0),
        };
        let any = cm != 0.0 || cv(sign) != 0.0 || (surface.is_some() && cv(1.0) != 0.0);
        any.then_some((wl, wall, cv, cm))
    });
    let vol0 = particles.vol.clone();
    let p = particles;
    // Rows past the list's (a rank's halo and ghosts, which their owners correct) are kept.
    let rows = nl.len();
    // Every term of row `i` carries `δr_i` or a neighbour's `δr_j`: a row where none of them
    // moved changes nothing, and is skipped without reading its pairs' geometry. L-NIIPS
    // moves only the flagged particles (its localisation), a tenth to a quarter of them on
    // the Taylor–Green vortex, so most rows are such.
    let moved: Vec<bool> = shift.par_iter().map(|d| *d != Vector::ZERO).collect();
    p.vol[..rows]
        .par_iter_mut()
        .zip(p.mass[..rows].par_iter_mut())
        .zip(p.mom[..rows].par_iter_mut())
        .enumerate()
        .for_each(|(i, ((w, m), q))| {
            if !moved[i] && !nl.range(i).any(|p| moved[nl.j[p] as usize]) {
                return;
            }
            let (di, ri, vi) = (shift[i], rho[i], vel[i]);
            let (mut dw, mut dm, mut dq) = (0.0, 0.0, Vector::<D>::ZERO);
            let ti = surface.map_or(0.0, |s| s.theta[i]);
            for p in nl.range(i) {
                let j = nl.j[p] as usize;
                // ω_j ∇W_ij
                let (dr, r) = nl.geometry(i, p);
                let g = dr * (vol0[j] * kernel.dw_over_r(r));
                let dj = shift[j];
                let (si, sj) = (di.dot(&g), dj.dot(&g));
                let s = match surface {
                    None => sign,
                    Some(sf) => blend(ti.max(sf.theta[j])),
                };
                dw += sj + s * si;
                dm += ri * si + rho[j] * sj;
                dq += vi * (ri * si) + vel[j] * (rho[j] * sj);
            }
            if let Some((wl, wall, cv, cm)) = wall_terms {
                let cv = cv(match surface {
                    None => sign,
                    Some(_) => blend(ti),
                });
                for p in wl.range(i) {
                    let k = wl.k[p] as usize;
                    let si = di.dot(&wall.normal[k]) * (wall.area[k] * kernel.w(wl.r[p]));
                    dw += cv * si;
                    dm += cm * ri * si;
                    dq += vi * (cm * ri * si);
                }
            }
            let wi = vol0[i];
            *w += wi * dw;
            *m += wi * dm;
            *q += dq * wi;
        });
}
