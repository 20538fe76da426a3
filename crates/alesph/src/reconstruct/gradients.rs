//! Renormalised particle gradients (Randles & Libersky 1996; Vila 1999):
//! `∇φ_i = L_i⁻¹ Σ_j ω_j (φ_j − φ_i) ∇W_ij`, `L_i = Σ_j ω_j ∇W_ij ⊗ (r_j − r_i)`,
//! exact for linear fields on any particle distribution.
//!
//! Near walls (boundary-integral method) an element adds `s_k W_ik n_k` in place of
//! `ω_j ∇W_ij`, with the field's wall value `φ_k`. Where `φ_k` is not prescribed (the density,
//! and the velocity at a free-slip wall) the consistent choice is the extrapolation
//! `φ_k = φ_i + ∇φ_i·(r_k − r_i)`; the wall parts of the sum and of `L_i` then cancel exactly
//! and the gradient is the fluid-only renormalised one, still exact for linear fields. Only a
//! no-slip wall prescribes a value, its velocity `v_k`, which enters the velocity gradient.

use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::{NeighborList, WallList};
use crate::walls::Walls;
use rayon::prelude::*;

/// Gradients of the density and of the velocity (row `a` of the matrix is `∇v_a`).
///
/// Where `L_i` is singular (a particle with too few neighbours) the gradient falls back to
/// the plain SPH sum, i.e. `L_i = I`. `no_slip` gives the fluid–wall pairs and, per wall
/// group, whether its velocity is prescribed (no-slip and viscous).
#[allow(clippy::too_many_arguments)]
pub fn renormalised_gradients<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    no_slip: Option<(&WallList<D>, &Walls<D>, &[bool])>,
    kernel: &K,
    vol: &[f64],
    rho: &[f64],
    vel: &[Vector<D>],
    grad_rho: &mut [Vector<D>],
    grad_vel: &mut [Matrix<D>],
) {
    renormalised_gradients_and_matrices(
        nl, no_slip, kernel, vol, rho, vel, grad_rho, grad_vel, None, None,
    );
}

/// [`renormalised_gradients`], also writing `L_i⁻¹` into `l_inv` when given: the kernel-gradient
/// correction of `Scheme::correction`. The correction is the identity where `L_i` is singular and
/// where a wall cuts the support (`walls`, the fluid–wall pairs): there the fluid sum is
/// completed by the boundary integral, which balances the plain `Σ_j ω_j ∇W_ij` (a uniform
/// pressure exerts no force), and `L_i⁻¹` of the truncated support would scale the fluid half
/// of that balance only. Measured: a closed box at a uniform pressure of 2 ρU² changed its
/// volume by 1.7 % in tU/L = 0.3 with `L_i⁻¹` there, 0.0015 % with the identity
/// (docs/validation.md, "Defaults").
#[allow(clippy::too_many_arguments)]
pub fn renormalised_gradients_and_matrices<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    no_slip: Option<(&WallList<D>, &Walls<D>, &[bool])>,
    kernel: &K,
    vol: &[f64],
    rho: &[f64],
    vel: &[Vector<D>],
    grad_rho: &mut [Vector<D>],
    grad_vel: &mut [Matrix<D>],
    l_inv: Option<&mut [Matrix<D>]>,
    walls: Option<&WallList<D>>,
) {
    let at = |i: usize| {
        let (gr, gv, li) = gradients_at(i, nl, no_slip, kernel, vol, rho, vel);
        let cut = walls.is_some_and(|wl| !wl.range(i).is_empty());
        (gr, gv, if cut { Matrix::identity() } else { li })
    };
    let rows = grad_rho
        .par_iter_mut()
        .zip(grad_vel.par_iter_mut())
        .enumerate();
    match l_inv {
        Some(m) => rows
            .zip(m.par_iter_mut())
            .for_each(|((i, (gr, gv)), li)| (*gr, *gv, *li) = at(i)),
        None => rows.for_each(|(i, (gr, gv))| {
            let (r, v, _) = at(i);
            *gr = r;
            *gv = v;
        }),
    }
}

/// `(∇ρ_i, ∇v_i, L_i⁻¹)` of particle `i`.
#[allow(clippy::too_many_arguments)]
fn gradients_at<const D: usize, K: Kernel<D>>(
    i: usize,
    nl: &NeighborList<D>,
    no_slip: Option<(&WallList<D>, &Walls<D>, &[bool])>,
    kernel: &K,
    vol: &[f64],
    rho: &[f64],
    vel: &[Vector<D>],
) -> (Vector<D>, Matrix<D>, Matrix<D>) {
    let mut l = Matrix::<D>::ZERO;
    let mut sr = Vector::<D>::ZERO;
    let mut sv = Matrix::<D>::ZERO;
    for p in nl.range(i) {
        let j = nl.j[p] as usize;
        let dr = nl.dr[p];
        // ω_j ∇W_ij = ω_j (W'/r) dr
        let g = dr * (vol[j] * kernel.dw_over_r(nl.r[p]));
        // L += g ⊗ (r_j − r_i) = −g ⊗ dr
        for a in 0..D {
            for b in 0..D {
                l.0[a][b] -= g.0[a] * dr.0[b];
            }
        }
        sr += g * (rho[j] - rho[i]);
        let dv = vel[j] - vel[i];
        for a in 0..D {
            for b in 0..D {
                sv.0[a][b] += dv.0[a] * g.0[b];
            }
        }
    }
    let linv = l.inverse().unwrap_or_else(Matrix::identity);
    // ∇φ = L⁻¹ s; for the velocity, row a: ∇v_a = L⁻¹ (sv row a).
    let gr = linv.mul_vec(&sr);
    let mut lv_inv = linv;
    if let Some((wl, walls, prescribed)) = no_slip {
        let mut lw = l;
        let mut any = false;
        for p in wl.range(i) {
            let k = wl.k[p] as usize;
            if !prescribed[walls.group[k] as usize] {
                continue;
            }
            any = true;
            let g = walls.normal[k] * (walls.area[k] * kernel.w(wl.r[p]));
            let dr = wl.dr[p];
            let dv = walls.vel[k] - vel[i];
            for a in 0..D {
                for b in 0..D {
                    lw.0[a][b] -= g.0[a] * dr.0[b];
                    sv.0[a][b] += dv.0[a] * g.0[b];
                }
            }
        }
        if any {
            lv_inv = lw.inverse().unwrap_or_else(Matrix::identity);
        }
    }
    let mut gv = Matrix::<D>::ZERO;
    for a in 0..D {
        gv.0[a] = lv_inv.mul_vec(&Vector(sv.0[a])).0;
    }
    (gr, gv, linv)
}
