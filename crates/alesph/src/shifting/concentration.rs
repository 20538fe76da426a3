//! Particle concentration gradient, paper Eq. (9) and METHOD.md §3:
//! `∇C_i = Σ_j ω_j ∇W_ij + Σ_k s_k W_ik n_k` (fluid neighbours and wall elements, `n_k` out of
//! the fluid), and the regularity indicator `L∞(∇C) = max_i h |∇C_i|`.

use crate::kernel::Kernel;
use crate::math::Vector;
use crate::neighbors::{NeighborList, WallList};
use crate::walls::Walls;
use rayon::prelude::*;

/// `∇C_i` of every particle of `nl` into `out`; `walls` adds the wall elements near each
/// particle. Rows of `out` past the list's (a rank's halo and ghosts, filled from their owners)
/// are left as they are.
pub fn concentration_gradient<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    out: &mut [Vector<D>],
) {
    concentration_gradient_of(nl, walls, kernel, vol, out, None)
}

/// [`concentration_gradient`] of the rows with `rows[i]` only (all where `None`); the others
/// keep what `out` holds. L-NIIPS evaluates again after each Newton step only the rows whose
/// particle or a neighbour moved: the others have the same pairs at the same positions.
pub fn concentration_gradient_of<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    out: &mut [Vector<D>],
    rows: Option<&[bool]>,
) {
    out[..nl.len()]
        .par_iter_mut()
        .enumerate()
        .for_each(|(i, g)| {
            if rows.is_some_and(|r| !r[i]) {
                return;
            }
            let mut s = Vector::ZERO;
            for p in nl.range(i) {
                let (dr, r) = nl.geometry(i, p);
                s += dr * (vol[nl.j[p] as usize] * kernel.dw_over_r(r));
            }
            if let Some((wl, w)) = walls {
                for p in wl.range(i) {
                    let k = wl.k[p] as usize;
                    s += w.normal[k] * (w.area[k] * kernel.w(wl.r[p]));
                }
            }
            *g = s;
        });
}

/// `L∞(∇C) = max_i h|∇C_i|` over this rank's particles (reduce over ranks separately).
pub fn linf<const D: usize>(h: f64, grad_c: &[Vector<D>]) -> f64 {
    h * grad_c.par_iter().map(|g| g.norm()).reduce(|| 0.0, f64::max)
}
