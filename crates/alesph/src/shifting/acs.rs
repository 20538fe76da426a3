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
//! Wall terms (Eq. 20 with METHOD.md §4's signs; walls never move, `δr_k = 0`):
//! volume `−ω_i Σ_k (δr_i·n_k) W_ik s_k` (`+` with the consistent volume), mass
//! `+ω_i Σ_k ρ_i (δr_i·n_k) W_ik s_k`, momentum `+ω_i Σ_k ρ_i v_i (δr_i·n_k) W_ik s_k`. They are
//! not conservative (the paper's mass error in the moving square comes from them); `walls =
//! None` drops them, the paper's "without wall contribution" variant.

use crate::kernel::Kernel;
use crate::math::Vector;
use crate::neighbors::{NeighborList, WallList};
use crate::particles::Particles;
use crate::walls::Walls;
use rayon::prelude::*;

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
/// not touched: the shifting has moved them already).
#[allow(clippy::too_many_arguments)]
pub fn advection_correction<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    shift: &[Vector<D>],
    rho: &[f64],
    vel: &[Vector<D>],
    volume: AcsVolume,
    particles: &mut Particles<D>,
) {
    let sign = match volume {
        AcsVolume::Paper => -1.0,
        AcsVolume::Consistent => 1.0,
    };
    let vol0 = particles.vol.clone();
    let p = particles;
    p.vol
        .par_iter_mut()
        .zip(p.mass.par_iter_mut())
        .zip(p.mom.par_iter_mut())
        .enumerate()
        .for_each(|(i, ((w, m), q))| {
            let (di, ri, vi) = (shift[i], rho[i], vel[i]);
            let (mut dw, mut dm, mut dq) = (0.0, 0.0, Vector::<D>::ZERO);
            for p in nl.range(i) {
                let j = nl.j[p] as usize;
                // ω_j ∇W_ij
                let g = nl.dr[p] * (vol0[j] * kernel.dw_over_r(nl.r[p]));
                let dj = shift[j];
                let (si, sj) = (di.dot(&g), dj.dot(&g));
                dw += sj + sign * si;
                dm += ri * si + rho[j] * sj;
                dq += vi * (ri * si) + vel[j] * (rho[j] * sj);
            }
            if let Some((wl, wall)) = walls {
                for p in wl.range(i) {
                    let k = wl.k[p] as usize;
                    let si = di.dot(&wall.normal[k]) * (wall.area[k] * kernel.w(wl.r[p]));
                    dw += sign * si;
                    dm += ri * si;
                    dq += vi * (ri * si);
                }
            }
            let wi = vol0[i];
            *w += wi * dw;
            *m += wi * dm;
            *q += dq * wi;
        });
}
