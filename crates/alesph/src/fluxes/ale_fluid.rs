//! Fluid–fluid ALE-SPH fluxes, paper Eq. (1) with the misprints of METHOD.md §2 corrected:
//!
//! - `dω_i/dt = ω_i Σ_j 2 (v0(r_ij) − v0_i)·∇W_ij ω_j = ω_i Σ_j (v0_j − v0_i)·∇W_ij ω_j`
//! - `d(ω_i ρ_i)/dt = −ω_i Σ_j 2 ρ^E (v^E − v0(r_ij))·∇W_ij ω_j`
//! - `d(ω_i ρ_i v_i)/dt = −ω_i Σ_j [2 ρ^E v^E ⊗ (v^E − v0(r_ij)) + 2 p^E I]·∇W_ij ω_j + m_i g`
//!
//! with Lagrangian transport `v0 = v`, `v0(r_ij) = (v0_i + v0_j)/2`, and the interface state
//! `(ρ^E, p^E, v^E)` of the Riemann problem between the MUSCL-reconstructed states of `i`
//! (left) and `j` (right). Each pair's interface state is the same seen from either particle,
//! so the fluxes are antisymmetric and mass and momentum are conserved to rounding.
//!
//! The volume equation is the paper's by default. Its discrete divergence is not
//! renormalised, so on an anisotropically deformed lattice it has an error that does not
//! fall with resolution at fixed `h/Δ`; without shifting the total volume then drifts and,
//! through the stiff equation of state, the mean pressure with it (docs/validation.md).
//! The option `scheme.volume = "renormalised"` uses `ω_i tr(∇v_i)` instead.
//!
//! Kernel-gradient correction (`scheme.correction = "symmetric"`, off by default): the
//! volume rate and the pressure flux use `∇̃W_ij = ½(L_i⁻¹ + L_j⁻¹)∇W_ij` with the
//! renormalisation matrices of the MUSCL gradients. The pair
//! `dω_i/dt = ω_i Σ_j (v_j − v_i)·∇̃W_ij ω_j`, `−ω_i Σ_j 2p^E ∇̃W_ij ω_j` keeps the three
//! properties of the plain pair: `∇̃W_ij = −∇̃W_ji` (momentum conserved pair by pair), the
//! divergence and the pressure gradient are minus each other's adjoint (the pressure work
//! `Σ p_i dω_i` balances the kinetic energy exchange, so the correction does not feed
//! acoustic energy, which the one-sided `ω_i tr(∇v_i)` does), and, in addition, the
//! divergence of a linear velocity field is exact up to `O(h ∇L)` on a stretched lattice
//! (the `L_i⁻¹` half is exact, the `L_j⁻¹` half differs by the variation of `L` across the
//! support). The mass flux and the convective momentum flux, which in the Lagrangian frame
//! are the Riemann solver's dissipation along `e`, use the normal part `e·∇̃W_ij`.
//!
//! Viscosity (finite Re): the paper does not name its operator; we use the Morris, Fox & Zhu
//! (1997, J. Comput. Phys. 136) Laplacian in conservative pairwise form,
//! `d(m_i v_i)/dt += 2μ ω_i Σ_j ω_j (v_i − v_j) (r_ij·∇W_ij)/(r_ij² + 0.01h²)`,
//! which is exact for quadratic fields on a regular lattice in 2D and 3D.
//!
//! Gravity, well-balanced form (`scheme.gravity = "well_balanced"`, the default; see
//! [`crate::hydrostatic`]): the pressure flux carries `p^E − p_h(r_ij)` and the solver adds
//! `(m_i − ω_i ρ_h,i) g`, an exact rewriting of `−∇p + ρg` whose discrete pressure gradient
//! sees only the departure from hydrostatic equilibrium.

use crate::eos::Tait;
use crate::kernel::Kernel;
use crate::math::{Matrix, Vector};
use crate::neighbors::NeighborList;
use crate::reconstruct::Limiter;
use crate::riemann::{RiemannSolver, Side};
use rayon::prelude::*;

/// Particle fields the fluxes read.
pub struct FluxFields<'a, const D: usize> {
    /// Volumes `ω`.
    pub vol: &'a [f64],
    /// Densities `ρ`.
    pub rho: &'a [f64],
    /// Velocities `v`.
    pub vel: &'a [Vector<D>],
    /// Density gradients (MUSCL slopes).
    pub grad_rho: &'a [Vector<D>],
    /// Velocity gradients (row `a` is `∇v_a`).
    pub grad_vel: &'a [Matrix<D>],
    /// Inverse renormalisation matrices `L_i⁻¹` when the symmetric kernel-gradient correction
    /// is on (`Scheme::correction`), `None` for the paper's plain `∇W_ij`.
    pub l_inv: Option<&'a [Matrix<D>]>,
    /// The hydrostatic reference of the well-balanced gravity form (`None`: plain gravity).
    pub hydrostatic: Option<HydrostaticFields<'a, D>>,
}

/// The hydrostatic reference state at the particles (see [`crate::hydrostatic`]). With it the
/// MUSCL states are the reference at the interface plus the reconstructed departure
/// `ρ − ρ_h` (whose gradient is then `grad_rho`), and the pressure fluxes carry `p^E − p_h` at
/// the interface, so that the hydrostatic state is an exact discrete equilibrium.
#[derive(Clone, Copy)]
pub struct HydrostaticFields<'a, const D: usize> {
    /// The reference.
    pub state: &'a crate::hydrostatic::Hydrostatic<D>,
    /// Its potential at the particles ([`crate::hydrostatic::Hydrostatic::potential`]).
    pub potential: &'a [f64],
    /// `ρ_h(r_i)`.
    pub density: &'a [f64],
}

/// Rates of change the fluxes write, one entry per particle.
pub struct FluxOutput<'a, const D: usize> {
    /// `dω_i/dt`.
    pub dvol: &'a mut [f64],
    /// `d(ω_i ρ_i)/dt`.
    pub dmass: &'a mut [f64],
    /// `d(ω_i ρ_i v_i)/dt` without gravity.
    pub dmom: &'a mut [Vector<D>],
}

/// Constants of the flux computation.
#[derive(Clone, Copy, Debug)]
pub struct FluxParams {
    /// Equation of state.
    pub eos: Tait,
    /// Dynamic viscosity `μ = ρ0 ν` (0: inviscid).
    pub mu: f64,
    /// Smoothing length (for the Morris regularisation `0.01h²`).
    pub h: f64,
    /// Volume equation: `false` the paper's `ω_i Σ_j (v_j − v_i)·∇W_ij ω_j`; `true`
    /// `ω_i tr(∇v_i)` with the renormalised gradient, exact for linear velocity fields on any
    /// particle arrangement (see `VolumeRate`).
    pub renormalised_divergence: bool,
}

/// Rows per block of the pair loop. Fixed (not derived from the thread count) so that the
/// summation order, and hence every bit of the result, is the same on any number of threads.
const BLOCK: usize = 2048;

/// Per-block accumulators over the index range `lo..lo + len` that the block touches.
struct Acc<const D: usize> {
    lo: usize,
    vol: Vec<f64>,
    mass: Vec<f64>,
    mom: Vec<Vector<D>>,
}

/// Evaluates the fluid–fluid fluxes of Eq. (1) for every row of `nl`.
///
/// Each unordered pair is solved once (from its lower index `i < j`) and its flux added to
/// `i` and, with the opposite sign (the volume term with the same sign), to `j`: half the
/// Riemann problems of a gather loop, and mass and momentum conserved pair by pair. Rows are
/// split into fixed blocks, each scattering into its own buffer over the index range it
/// touches (compact, since particles are stored in cell order); buffers are summed in block
/// order, so the result does not depend on the number of threads. Neighbours past the rows
/// (a rank's halo, whose own fluxes its owner computes) give to the rows and get nothing:
/// their entries of `out` stay zero, and a block's buffer stays compact though the halo's
/// indices lie after every row.
pub fn ale_fluid_fluxes<const D: usize, K: Kernel<D>, R: RiemannSolver, L: Limiter>(
    nl: &NeighborList<D>,
    kernel: &K,
    riemann: &R,
    limiter: &L,
    params: &FluxParams,
    f: &FluxFields<D>,
    out: FluxOutput<D>,
) {
    let n = nl.len();
    let eos = params.eos;
    let two_mu = 2.0 * params.mu;
    let eta2 = 0.01 * params.h * params.h;
    let blocks: Vec<Acc<D>> = (0..n.div_ceil(BLOCK))
        .into_par_iter()
        .map(|b| {
            let rows = b * BLOCK..((b + 1) * BLOCK).min(n);
            let mut hi = rows.end;
            for i in rows.clone() {
                for p in nl.range(i) {
                    let j = nl.j[p] as usize;
                    if j < n {
                        hi = hi.max(j + 1);
                    }
                }
            }
            let lo = rows.start;
            let len = hi - lo;
            let mut acc = Acc {
                lo,
                vol: vec![0.0; len],
                mass: vec![0.0; len],
                mom: vec![Vector::ZERO; len],
            };
            for i in rows {
                let (rho_i, v_i, gr_i, gv_i) = (f.rho[i], f.vel[i], f.grad_rho[i], &f.grad_vel[i]);
                let w_i = f.vol[i];
                let mut sv = 0.0;
                let mut sm = 0.0;
                let mut sq = Vector::<D>::ZERO;
                for p in nl.range(i) {
                    let j = nl.j[p] as usize;
                    if j < i {
                        continue;
                    }
                    let r = nl.r[p];
                    let dr = nl.dr[p];
                    let fw = kernel.dw_over_r(r);
                    // e points from i to j; ∇W_ij = g e with g = −W'(r) ≥ 0; a = ω_i ω_j g.
                    let inv_r = 1.0 / r;
                    let e = dr * (-inv_r);
                    let w_j = f.vol[j];
                    let a = -fw * r * w_i * w_j;
                    // Corrected direction ẽ = ½(L_i⁻¹ + L_j⁻¹) e (e itself without correction).
                    let e_c = match f.l_inv {
                        Some(li) => (li[i].mul_vec(&e) + li[j].mul_vec(&e)) * 0.5,
                        None => e,
                    };
                    let a_n = a * e_c.dot(&e);
                    let (rho_j, v_j) = (f.rho[j], f.vel[j]);
                    // MUSCL along r_ji = r e.
                    // With the hydrostatic reference: the reference at the midpoint (exact, from
                    // the mean potential) plus the reconstructed departures.
                    let (rho_l, rho_r, p_ref) = match &f.hydrostatic {
                        None => {
                            let d_rho = rho_j - rho_i;
                            (
                                rho_i + 0.5 * limiter.limit(gr_i.dot(&e) * r, d_rho),
                                rho_j - 0.5 * limiter.limit(f.grad_rho[j].dot(&e) * r, d_rho),
                                0.0,
                            )
                        }
                        Some(hs) => {
                            let (di, dj) = (rho_i - hs.density[i], rho_j - hs.density[j]);
                            let d_rho = dj - di;
                            let mid = hs
                                .state
                                .density_at(0.5 * (hs.potential[i] + hs.potential[j]));
                            (
                                mid + di + 0.5 * limiter.limit(gr_i.dot(&e) * r, d_rho),
                                mid + dj - 0.5 * limiter.limit(f.grad_rho[j].dot(&e) * r, d_rho),
                                eos.pressure(mid),
                            )
                        }
                    };
                    let gv_j = &f.grad_vel[j];
                    let mut v_l = v_i;
                    let mut v_r = v_j;
                    for c in 0..D {
                        let dv = v_j.0[c] - v_i.0[c];
                        v_l.0[c] += 0.5 * limiter.limit(Vector(gv_i.0[c]).dot(&e) * r, dv);
                        v_r.0[c] -= 0.5 * limiter.limit(Vector(gv_j.0[c]).dot(&e) * r, dv);
                    }
                    let v0 = (v_i + v_j) * 0.5;
                    let v0n = v0.dot(&e);
                    let left = Side {
                        rho: rho_l,
                        p: eos.pressure(rho_l),
                        u: v_l.dot(&e) - v0n,
                        c: eos.sound_speed(rho_l),
                    };
                    let right = Side {
                        rho: rho_r,
                        p: eos.pressure(rho_r),
                        u: v_r.dot(&e) - v0n,
                        c: eos.sound_speed(rho_r),
                    };
                    let star = riemann.solve(&left, &right);
                    // Contact upwinding: density and tangential velocity from the side the
                    // interface flow comes from (the average when it is exactly still).
                    let wl =
                        0.5 + 0.5 * ((star.u > 0.0) as u8 as f64 - (star.u < 0.0) as u8 as f64);
                    let wr = 1.0 - wl;
                    let rho_e = wl * star.rho_l + wr * star.rho_r;
                    let v_side = v_l * wl + v_r * wr;
                    let v_e = v_side + e * (v0n + star.u - v_side.dot(&e));
                    // 2 ρ^E (v^E − v0)·∇W_ij ω_i ω_j = 2 ρ^E u* a (a_n = a uncorrected)
                    let mflux = 2.0 * rho_e * star.u * a_n;
                    // Well-balanced gravity: the interface pressure less the hydrostatic one at
                    // the pair's midpoint (the same seen from either side: antisymmetric).
                    let p_e = star.p - p_ref;
                    let mut q = v_e * mflux + e_c * (2.0 * p_e * a);
                    if two_mu != 0.0 {
                        // (r_ij·∇W_ij) = W'(r) r = fw r²
                        let visc = two_mu * w_i * w_j * fw * r * r / (r * r + eta2);
                        q -= (v_i - v_j) * visc;
                    }
                    let dv = (v_j - v_i).dot(&e_c) * a;
                    sm -= mflux;
                    sq -= q;
                    sv += dv;
                    if j < n {
                        let k = j - lo;
                        acc.mass[k] += mflux;
                        acc.mom[k] += q;
                        acc.vol[k] += dv;
                    }
                }
                let k = i - lo;
                acc.mass[k] += sm;
                acc.mom[k] += sq;
                acc.vol[k] += sv;
            }
            acc
        })
        .collect();
    out.dvol
        .par_iter_mut()
        .zip(out.dmass.par_iter_mut())
        .zip(out.dmom.par_iter_mut())
        .enumerate()
        .for_each(|(i, ((dvol, dmass), dmom))| {
            let (mut sv, mut sm, mut sq) = (0.0, 0.0, Vector::<D>::ZERO);
            for b in &blocks {
                if i >= b.lo && i < b.lo + b.vol.len() {
                    let k = i - b.lo;
                    sv += b.vol[k];
                    sm += b.mass[k];
                    sq += b.mom[k];
                }
            }
            *dvol = if params.renormalised_divergence {
                f.vol[i] * f.grad_vel[i].trace()
            } else {
                sv
            };
            *dmass = sm;
            *dmom = sq;
        });
}
