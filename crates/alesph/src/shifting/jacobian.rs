//! The shifting system of paper Eq. (10)–(15), `A δr = ∇C`, over the flagged particles.
//!
//! With `J = ∂(∇C)/∂r` — `J_ij = −ω_j H_ij` (j ≠ i), `J_ii = Σ_{k≠i} ω_k H_ik`, `H` the kernel
//! Hessian — the paper's matrix (Box I, Eq. 14) is `A = −J + diag(H(0) ω_i)`: its diagonal blocks
//! carry the extra self term `∂²W(0) ω_i`, which METHOD.md §3 found to act as a damping that
//! makes the iteration robust. `Matrix::Newton` drops it (the exact Newton matrix `−J`).
//! Non-flagged neighbours enter only the diagonal sums (the φ terms of Eq. 15).
//!
//! Scaling (so that BiCGSTAB's relative tolerance means the same at every resolution):
//! unknowns `x = δr/Δ`, right-hand side `b = h ∇C`, hence the assembled matrix is `hΔ A`.

use super::localisation::NOT_FLAGGED;
use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::NeighborList;
use rayon::prelude::*;

/// Which matrix the Newton–Raphson iteration uses (case key `shifting.matrix`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum MatrixChoice {
    /// Eq. (14) as printed, with the self term on the diagonal (default).
    Paper,
    /// The exact Newton matrix `−J`.
    Newton,
}

/// Block rows of the scaled system: row starts, block columns and blocks (block-CSR parts),
/// for the flagged particles `flagged` whose unknown indices are `index`.
pub fn assemble<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    kernel: &K,
    vol: &[f64],
    index: &[u32],
    flagged: &[u32],
    choice: MatrixChoice,
    dx: f64,
) -> (Vec<usize>, Vec<u32>, Vec<Matrix<D>>) {
    let h = kernel.h();
    let scale = h * dx;
    let h0 = kernel.d2w(0.0);
    let rows: Vec<(Vec<u32>, Vec<Matrix<D>>)> = flagged
        .par_iter()
        .map(|&i| {
            let i = i as usize;
            let mut cols = Vec::with_capacity(nl.range(i).len() + 1);
            let mut blocks = Vec::with_capacity(nl.range(i).len() + 1);
            let mut diag = match choice {
                MatrixChoice::Paper => Matrix::identity() * (h0 * vol[i]),
                MatrixChoice::Newton => Matrix::ZERO,
            };
            cols.push(index[i]);
            blocks.push(Matrix::ZERO);
            for p in nl.range(i) {
                let j = nl.j[p] as usize;
                let hij = kernel.hessian(nl.dr[p]);
                diag -= hij * vol[j];
                if index[j] != NOT_FLAGGED {
                    cols.push(index[j]);
                    blocks.push(hij * (vol[j] * scale));
                }
            }
            blocks[0] = diag * scale;
            (cols, blocks)
        })
        .collect();
    let mut start = Vec::with_capacity(flagged.len() + 1);
    start.push(0);
    let total: usize = rows.iter().map(|r| r.0.len()).sum();
    let mut cols = Vec::with_capacity(total);
    let mut blocks = Vec::with_capacity(total);
    for (c, b) in rows {
        cols.extend_from_slice(&c);
        blocks.extend_from_slice(&b);
        start.push(cols.len());
    }
    (start, cols, blocks)
}

/// The scaled right-hand side `b = h ∇C_i` of the flagged particles, flattened.
pub fn right_hand_side<const D: usize>(h: f64, grad_c: &[Vector<D>], flagged: &[u32]) -> Vec<f64> {
    flagged
        .iter()
        .flat_map(|&i| (grad_c[i as usize] * h).0)
        .collect()
}
