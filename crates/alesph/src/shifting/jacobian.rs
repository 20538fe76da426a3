//! The shifting system of paper Eq. (10)–(15), `A δr = ∇C`, over the flagged particles.
//!
//! With `J = ∂(∇C)/∂r` — `J_ij = −ω_j H_ij` (j ≠ i), `J_ii = Σ_{k≠i} ω_k H_ik`, `H` the kernel
//! Hessian — the paper's matrix (Box I, Eq. 14) is `A = −J + diag(H(0) ω_i)`: its diagonal blocks
//! carry the extra self term `∂²W(0) ω_i`, which METHOD.md §3 found to act as a damping that
//! makes the iteration robust. `Matrix::Newton` drops it (the exact Newton matrix `−J`).
//! Non-flagged neighbours enter only the diagonal sums (the φ terms of Eq. 15), and so do wall
//! elements, which never move: `J_ii` gains `Σ_k s_k n_k ⊗ ∇W_ik` (METHOD.md §3).
//!
//! Scaling (so that BiCGSTAB's relative tolerance means the same at every resolution):
//! unknowns `x = δr/Δ`, right-hand side `b = h ∇C`, hence the assembled matrix is `hΔ A`.

use super::localisation::NOT_FLAGGED;
use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::{NeighborList, WallList};
use crate::symmetry::Symmetry;
use crate::walls::Walls;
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
#[allow(clippy::too_many_arguments)]
pub fn assemble<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    index: &[u32],
    flagged: &[u32],
    choice: MatrixChoice,
    dx: f64,
) -> MatrixParts<D> {
    assemble_with_ghosts(nl, walls, kernel, vol, index, flagged, choice, dx, None)
}

/// [`assemble`] over `[owned | ghost]` rows with the mirror ghosts of `ghosts` (`crate::symmetry`):
/// a ghost `g` of particle `s` moves with it, `δr_g = R_g δr_s`, so its coupling block
/// `B_ig` is folded onto `s`'s column as `B_ig R_g` (a row may then hold a column twice; the
/// product sums them). The folded system is the full domain's restricted to mirror-symmetric
/// shifts, so the plane's particles get no normal shift from the missing half of their
/// support. Ghosts are never unknowns; `None` is [`assemble`] bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn assemble_with_ghosts<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    index: &[u32],
    flagged: &[u32],
    choice: MatrixChoice,
    dx: f64,
    ghosts: Option<&Symmetry<D>>,
) -> MatrixParts<D> {
    assemble_reusing(
        nl,
        walls,
        kernel,
        vol,
        index,
        flagged,
        choice,
        dx,
        ghosts,
        Default::default(),
    )
}

/// The block-CSR arrays of a matrix: row starts, block columns, blocks.
pub type MatrixParts<const D: usize> = (Vec<usize>, Vec<u32>, Vec<Matrix<D>>);

/// [`assemble_with_ghosts`] into the arrays of an earlier matrix (`reuse`, whose contents are
/// overwritten): the Newton iterations of one call assemble matrices of about the same size,
/// and fresh arrays of that size cost the kernel's page clearing on first touch, about a third
/// of an iteration at 10⁶ particles (docs/validation.md, "Cost against size").
#[allow(clippy::too_many_arguments)]
pub fn assemble_reusing<const D: usize, K: Kernel<D>>(
    nl: &NeighborList<D>,
    walls: Option<(&WallList<D>, &Walls<D>)>,
    kernel: &K,
    vol: &[f64],
    index: &[u32],
    flagged: &[u32],
    choice: MatrixChoice,
    dx: f64,
    ghosts: Option<&Symmetry<D>>,
    reuse: MatrixParts<D>,
) -> MatrixParts<D> {
    let (mut start, mut cols, mut blocks) = reuse;
    let rows = RowTerms::new(walls, kernel, vol, index, choice, dx, ghosts);
    // Two passes: count each row's blocks, then fill the rows in parallel in place.
    start.clear();
    start.reserve(flagged.len() + 1);
    start.push(0usize);
    let counts: Vec<usize> = flagged
        .par_iter()
        .map(|&i| {
            1 + nl
                .range(i as usize)
                .filter(|&p| rows.column(nl.j[p] as usize).0 != NOT_FLAGGED)
                .count()
        })
        .collect();
    for c in counts {
        start.push(start.last().unwrap() + c);
    }
    let total = *start.last().unwrap();
    cols.clear();
    cols.resize(total, 0);
    blocks.clear();
    blocks.resize(total, Matrix::ZERO);
    let mut split: Vec<(&mut [u32], &mut [Matrix<D>])> = Vec::with_capacity(flagged.len());
    let (mut rc, mut rb) = (&mut cols[..], &mut blocks[..]);
    for k in 0..flagged.len() {
        let m = start[k + 1] - start[k];
        let (c, c_rest) = std::mem::take(&mut rc).split_at_mut(m);
        let (b, b_rest) = std::mem::take(&mut rb).split_at_mut(m);
        split.push((c, b));
        rc = c_rest;
        rb = b_rest;
    }
    split
        .into_par_iter()
        .zip(flagged.par_iter())
        .for_each(|((c, b), &i)| {
            let i = i as usize;
            c[0] = index[i];
            let mut w = 1;
            b[0] = rows.row(nl, i, |col, hij, reflection, vol_j| {
                c[w] = col;
                b[w] = rows.coupling(hij, reflection, vol_j);
                w += 1;
            });
        });
    (start, cols, blocks)
}

/// The arithmetic of one block row of the scaled matrix, shared by the assembly and the
/// matrix-free product (`matrix_free.rs`): the same diagonal blocks bit for bit, the same
/// columns and order (the matrix-free couplings are applied from the kernel's coefficients,
/// equal to rounding).
pub(super) struct RowTerms<'a, const D: usize, K> {
    walls: Option<(&'a WallList<D>, &'a Walls<D>)>,
    kernel: &'a K,
    vol: &'a [f64],
    index: &'a [u32],
    ghosts: Option<&'a Symmetry<D>>,
    owned: usize,
    choice: MatrixChoice,
    scale: f64,
    h0: f64,
}

impl<'a, const D: usize, K: Kernel<D>> RowTerms<'a, D, K> {
    pub(super) fn new(
        walls: Option<(&'a WallList<D>, &'a Walls<D>)>,
        kernel: &'a K,
        vol: &'a [f64],
        index: &'a [u32],
        choice: MatrixChoice,
        dx: f64,
        ghosts: Option<&'a Symmetry<D>>,
    ) -> Self {
        Self {
            walls,
            kernel,
            vol,
            index,
            ghosts,
            owned: index.len() - ghosts.map_or(0, |g| g.ghosts()),
            choice,
            scale: kernel.h() * dx,
            h0: kernel.d2w(0.0),
        }
    }

    /// The kernel.
    pub(super) fn kernel(&self) -> &'a K {
        self.kernel
    }

    /// The scale `hΔ` of the blocks.
    pub(super) fn scale(&self) -> f64 {
        self.scale
    }

    /// The particle volumes.
    pub(super) fn vol(&self) -> &'a [f64] {
        self.vol
    }

    /// The unknown of neighbour row `j` and, for a ghost, its reflection.
    #[inline(always)]
    pub(super) fn column(&self, j: usize) -> (u32, Option<&'a Matrix<D>>) {
        match self.ghosts {
            Some(g) if j >= self.owned => (
                self.index[g.source(j - self.owned)],
                Some(g.reflection(j - self.owned)),
            ),
            _ => (self.index[j], None),
        }
    }

    /// The Hessian `H_ij` of pair `p` of `nl`.
    #[inline(always)]
    pub(super) fn hessian(&self, nl: &NeighborList<D>, i: usize, p: usize) -> Matrix<D> {
        let (dr, r) = nl.geometry(i, p);
        self.kernel.hessian_r(dr, r)
    }

    /// The scaled coupling block `hΔ ω_j H_ij` of a flagged neighbour, folded by a ghost's
    /// reflection.
    #[inline(always)]
    pub(super) fn coupling(
        &self,
        hij: &Matrix<D>,
        reflection: Option<&Matrix<D>>,
        vol_j: f64,
    ) -> Matrix<D> {
        match reflection {
            None => *hij * (vol_j * self.scale),
            Some(r) => mat_mul(hij, r) * (vol_j * self.scale),
        }
    }

    /// The scaled diagonal block of row `i`; `coupled(column, H_ij, reflection, ω_j)` is
    /// called for each flagged neighbour in list order.
    #[inline(always)]
    pub(super) fn row(
        &self,
        nl: &NeighborList<D>,
        i: usize,
        mut coupled: impl FnMut(u32, &Matrix<D>, Option<&Matrix<D>>, f64),
    ) -> Matrix<D> {
        let vol = self.vol;
        let mut diag = match self.choice {
            MatrixChoice::Paper => Matrix::identity() * (self.h0 * vol[i]),
            MatrixChoice::Newton => Matrix::ZERO,
        };
        for p in nl.range(i) {
            let j = nl.j[p] as usize;
            let hij = self.hessian(nl, i, p);
            diag -= hij * vol[j];
            let (col, reflection) = self.column(j);
            if col != NOT_FLAGGED {
                coupled(col, &hij, reflection, vol[j]);
            }
        }
        if let Some((wl, w)) = self.walls {
            for p in wl.range(i) {
                let k = wl.k[p] as usize;
                let grad = wl.dr[p] * self.kernel.dw_over_r(wl.r[p]);
                diag -= (w.normal[k] * w.area[k]).outer(&grad);
            }
        }
        diag * self.scale
    }
}

fn mat_mul<const D: usize>(a: &Matrix<D>, b: &Matrix<D>) -> Matrix<D> {
    let mut m = Matrix::ZERO;
    for i in 0..D {
        for j in 0..D {
            for k in 0..D {
                m.0[i][j] += a.0[i][k] * b.0[k][j];
            }
        }
    }
    m
}

/// The scaled right-hand side `b = h ∇C_i` of the flagged particles, flattened.
pub fn right_hand_side<const D: usize>(h: f64, grad_c: &[Vector<D>], flagged: &[u32]) -> Vec<f64> {
    flagged
        .iter()
        .flat_map(|&i| (grad_c[i as usize] * h).0)
        .collect()
}
