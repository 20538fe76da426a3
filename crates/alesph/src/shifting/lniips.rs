//! The L-NIIPS Newton–Raphson loop (paper §3; Ghazi et al. 2025) with the stopping rules of
//! METHOD.md §3: each iteration computes `∇C`; stops when `L∞(∇C) ≤ threshold`; flags the
//! particles above the threshold and their neighbours (minus those clamped at the shifting
//! limit); assembles Eq. (14) for them; solves it with BiCGSTAB; and moves them. The shift of a
//! particle accumulated within the call may not exceed `max_shift·Δ`: a particle reaching it is
//! put on the limit and leaves the unknowns. It also stops when nothing is left to move or
//! after `max_newton` iterations.
//!
//! With [`Params::free_surface`] set, the free surface is detected on the first neighbour
//! lists of the call and the shifting is constrained there (`surface.rs`): surface particles
//! are held, the others near the surface lose the normal part of their steps, and `L∞`, the
//! flagging and the right-hand side use the projected residual `P∇C`. Without it nothing of
//! this runs and the iteration is unchanged bit for bit.

use super::concentration::{concentration_gradient, linf};
use super::jacobian::{assemble_with_ghosts, right_hand_side, MatrixChoice};
use super::localisation::{flag, NOT_FLAGGED};
use super::surface::Surface;
use crate::domain::Domain;
use crate::free_surface;
use crate::kernel::Kernel;
use crate::linalg::{self, bicgstab, BlockCsr};
use crate::math::Vector;
use crate::neighbors::{self, NeighborList, WallList};
use crate::parallel::Communicator;
use crate::symmetry::Symmetry;
use crate::walls::Walls;
use rayon::prelude::*;
use std::time::Instant;

/// Fills its second argument with the fluid pairs and its third with the fluid–wall pairs
/// within the kernel support at the positions given.
pub type NeighborFn<'a, const D: usize> = dyn FnMut(&[Vector<D>], &mut NeighborList<D>, &mut WallList<D>) -> Result<(), neighbors::Error>
    + 'a;

/// Neighbour lists of one arrangement: fluid pairs and fluid–wall pairs.
#[derive(Clone, Debug, Default)]
pub struct Pairs<const D: usize> {
    /// Fluid–fluid pairs.
    pub fluid: NeighborList<D>,
    /// Fluid–wall pairs.
    pub wall: WallList<D>,
    /// The free-surface constraint of this arrangement, when [`Params::free_surface`] is set
    /// (filled by [`lniips`] on its `before` lists, for the ACS).
    pub surface: Option<Surface<D>>,
}

/// Parameters of L-NIIPS; `Default` is the paper's calibrated pair (Table 1, Case 1).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Threshold on `h|∇C|` (paper: 0.004).
    pub threshold: f64,
    /// Limit of the shift accumulated in one call, as a fraction of Δ (paper: 0.02); `None`:
    /// no limit.
    pub max_shift: Option<f64>,
    /// Largest number of Newton–Raphson iterations per call.
    pub max_newton: usize,
    /// Stop when an iteration lowered `L∞(∇C)` by less than this fraction (stagnation: the
    /// worst particle is held by the limit or its neighbourhood); 0 disables the rule.
    pub min_decrease: f64,
    /// End the call as soon as a particle reaches the shift limit (the paper's wording: "the
    /// process continues until this condition is no longer met or the prescribed maximum
    /// shifting magnitude is reached"); otherwise clamped particles leave the unknowns and
    /// the others go on.
    pub stop_at_limit: bool,
    /// Matrix of the Newton step.
    pub matrix: MatrixChoice,
    /// Volume flux of the ACS.
    pub acs_volume: super::AcsVolume,
    /// BiCGSTAB parameters (paper: tol 0.01, 100 iterations; relative tolerance here).
    pub solver: linalg::Params,
    /// Free-surface treatment (`surface.rs`): detection with these parameters at the start of
    /// every call, then no shift of surface particles and no normal shift near them. `None`
    /// (default): no detection, for domains that are periodic or closed by walls, which then
    /// pay nothing for it (case key `shifting.free_surface`).
    pub free_surface: Option<free_surface::Params>,
}

impl Default for Params {
    fn default() -> Self {
        Self {
            threshold: 0.004,
            max_shift: Some(0.02),
            max_newton: 10,
            min_decrease: 0.01,
            stop_at_limit: false,
            matrix: MatrixChoice::Paper,
            acs_volume: super::AcsVolume::Paper,
            solver: linalg::Params::default(),
            free_surface: None,
        }
    }
}

/// What one call did.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Info {
    /// `L∞(∇C)` before shifting.
    pub linf_before: f64,
    /// `L∞(∇C)` after shifting.
    pub linf_after: f64,
    /// `L∞(∇C)` at the start of every iteration, then the final value.
    pub history: Vec<f64>,
    /// Newton–Raphson iterations (linear solves).
    pub newton_iterations: usize,
    /// BiCGSTAB iterations summed over the solves.
    pub bicgstab_iterations: usize,
    /// Relative residual of the last solve.
    pub last_residual: f64,
    /// Largest number of flagged particles in one iteration.
    pub flagged: usize,
    /// Particles clamped at the shifting limit.
    pub clamped: usize,
    /// Solves that did not reach the tolerance (their iterate was still used).
    pub unconverged_solves: usize,
    /// Solves that broke down (the iteration stopped there).
    pub failed_solves: usize,
    /// Matrix–vector products over the solves.
    pub matvecs: usize,
    /// Largest assembled matrix, bytes.
    pub matrix_bytes: usize,
    /// Block non-zeros of the largest assembled matrix.
    pub matrix_blocks: usize,
    /// The last breakdown, if any.
    pub last_failure: Option<String>,
    /// Wall seconds in ∇C (with the free-surface detection), assembly and BiCGSTAB.
    pub seconds: [f64; 3],
    /// Counts of the free-surface detection, when it ran.
    pub free_surface: Option<free_surface::Info>,
}

/// Why shifting failed.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The neighbour search failed (a non-finite position).
    #[error(transparent)]
    Neighbors(#[from] neighbors::Error),
    /// The assembled matrix was inconsistent (a bug, reported rather than hidden).
    #[error("shifting system: {0}")]
    Matrix(String),
    /// The free-surface detection refused its parameters or inputs.
    #[error(transparent)]
    FreeSurface(#[from] free_surface::Error),
}

/// Runs L-NIIPS on `pos` (moved in place) and returns the total shift of every particle;
/// `before` receives the neighbour list of the arrangement before the shift (for the ACS) and
/// `scratch` serves the later iterations (both are reused buffers).
///
/// `neighbors(pos, fluid, wall)` must fill the pairs within the kernel support at `pos`; the
/// wall elements `walls` (possibly none) never move during the shifting.
#[allow(clippy::too_many_arguments)]
pub fn lniips<const D: usize, K: Kernel<D>>(
    kernel: &K,
    domain: &Domain<D>,
    dx: f64,
    pos: &mut [Vector<D>],
    vol: &[f64],
    walls: &Walls<D>,
    neighbors: &mut NeighborFn<D>,
    params: &Params,
    comm: &dyn Communicator,
    before: &mut Pairs<D>,
    scratch: &mut Pairs<D>,
) -> Result<(Info, Vec<Vector<D>>), Error> {
    lniips_with_ghosts(
        kernel, domain, dx, pos, vol, walls, neighbors, params, comm, before, scratch, None,
    )
}

/// [`lniips`] over `pos = [owned | ghost]` with the mirror ghosts of symmetry planes
/// (`crate::symmetry`; `vol` likewise extended, `walls` with their mirror images). Ghosts are
/// never unknowns: their rows of ∇C and of the free-surface detection are their sources'
/// reflected, their coupling in the Newton matrix is folded onto their sources
/// ([`super::assemble_with_ghosts`]), they are re-placed after every move, and `L∞` is over
/// the owned particles. The returned shift holds every row, the ghosts' reflected (for the
/// ACS). `None` is [`lniips`] bit for bit.
#[allow(clippy::too_many_arguments)]
pub fn lniips_with_ghosts<const D: usize, K: Kernel<D>>(
    kernel: &K,
    domain: &Domain<D>,
    dx: f64,
    pos: &mut [Vector<D>],
    vol: &[f64],
    walls: &Walls<D>,
    neighbors: &mut NeighborFn<D>,
    params: &Params,
    comm: &dyn Communicator,
    before: &mut Pairs<D>,
    scratch: &mut Pairs<D>,
    ghosts: Option<&Symmetry<D>>,
) -> Result<(Info, Vec<Vector<D>>), Error> {
    let n = pos.len();
    let owned = n - ghosts.map_or(0, |g| g.ghosts());
    let h = kernel.h();
    let limit = params.max_shift.map(|f| f * dx);
    let mut info = Info::default();
    let mut total = vec![Vector::<D>::ZERO; n];
    let mut frozen = vec![false; n];
    let mut grad_c = vec![Vector::<D>::ZERO; n];
    let mut surface: Option<Surface<D>> = None;
    let mut it = 0;
    loop {
        let t0 = Instant::now();
        let first = info.history.is_empty();
        let pairs: &mut Pairs<D> = if first { &mut *before } else { &mut *scratch };
        neighbors(pos, &mut pairs.fluid, &mut pairs.wall)?;
        let (nl, wl) = (
            &pairs.fluid,
            (!walls.is_empty()).then_some((&pairs.wall, walls)),
        );
        if first {
            if let Some(fp) = &params.free_surface {
                // On the lists just built: no other neighbour search.
                let s = match ghosts {
                    None => Surface::build(nl, wl, kernel, vol, fp)?,
                    Some(g) => crate::symmetry::surface_with_ghosts(nl, wl, kernel, vol, fp, g)?,
                };
                for (i, f) in frozen.iter_mut().enumerate() {
                    *f = s.is_surface(i);
                }
                info.free_surface = Some(s.info);
                surface = Some(s);
            }
            // Ghosts follow their sources and are never unknowns.
            frozen[owned..].iter_mut().for_each(|f| *f = true);
        }
        concentration_gradient(nl, wl, kernel, vol, &mut grad_c);
        if let Some(s) = &surface {
            // The residual of the constrained problem (zero on surface particles).
            s.project_all(&mut grad_c);
        }
        if let Some(g) = ghosts {
            g.fill_vectors(&mut grad_c);
        }
        let l = comm.all_reduce_max(linf(h, &grad_c[..owned]));
        info.history.push(l);
        if first {
            info.linf_before = l;
        }
        info.linf_after = l;
        info.seconds[0] += t0.elapsed().as_secs_f64();
        let stagnated = params.min_decrease > 0.0
            && it > 0
            && l > (1.0 - params.min_decrease) * info.history[info.history.len() - 2];
        if l <= params.threshold || it >= params.max_newton || stagnated {
            break;
        }
        let t1 = Instant::now();
        let (index, flagged) = flag(nl, h, params.threshold, &grad_c, &frozen);
        if comm.sum(flagged.len() as f64) == 0.0 {
            break;
        }
        info.flagged = info.flagged.max(flagged.len());
        let (start, cols, blocks) = assemble_with_ghosts(
            nl,
            wl,
            kernel,
            vol,
            &index,
            &flagged,
            params.matrix,
            dx,
            ghosts,
        );
        let a = BlockCsr::from_parts(start, cols, blocks, flagged.len())
            .map_err(|e| Error::Matrix(e.to_string()))?;
        let b = right_hand_side(h, &grad_c, &flagged);
        info.matrix_bytes = info.matrix_bytes.max(a.memory_bytes());
        info.matrix_blocks = info.matrix_blocks.max(a.nnz_blocks());
        info.seconds[1] += t1.elapsed().as_secs_f64();
        let t2 = Instant::now();
        let mut x = vec![0.0; b.len()];
        let solved = bicgstab(&a, &b, &mut x, &params.solver, comm);
        info.seconds[2] += t2.elapsed().as_secs_f64();
        it += 1;
        info.newton_iterations = it;
        match solved {
            Ok(s) => {
                info.bicgstab_iterations += s.iterations;
                info.matvecs += s.matvecs;
                info.last_residual = s.residual;
            }
            Err(linalg::Error::NoConvergence { info: s }) => {
                info.bicgstab_iterations += s.iterations;
                info.matvecs += s.matvecs;
                info.last_residual = s.residual;
                info.unconverged_solves += 1;
            }
            Err(e) => {
                info.failed_solves += 1;
                info.last_failure = Some(e.to_string());
                break;
            }
        }
        // Move the flagged particles: δr = Δ x, clamped onto the limit of the accumulated shift.
        let moved: Vec<(usize, Vector<D>, bool)> = flagged
            .par_iter()
            .enumerate()
            .map(|(k, &i)| {
                let i = i as usize;
                let mut d = Vector::<D>::ZERO;
                d.0.copy_from_slice(&x[k * D..(k + 1) * D]);
                let d = match &surface {
                    Some(sf) => sf.project(i, d * dx),
                    None => d * dx,
                };
                let mut s = total[i] + d;
                let mut clamp = false;
                if let Some(lim) = limit {
                    let m = s.norm();
                    if m > lim {
                        s *= lim / m;
                        clamp = true;
                    }
                }
                (i, s, clamp)
            })
            .collect();
        let mut reached = false;
        for (i, s, clamp) in moved {
            pos[i] = domain.wrap(pos[i] + (s - total[i]));
            total[i] = s;
            if clamp && !frozen[i] {
                frozen[i] = true;
                info.clamped += 1;
                reached = true;
            }
        }
        if let Some(g) = ghosts {
            g.refresh_positions(pos);
        }
        if params.stop_at_limit && comm.sum(reached as u8 as f64) > 0.0 {
            neighbors(pos, &mut scratch.fluid, &mut scratch.wall)?;
            let wl = (!walls.is_empty()).then_some((&scratch.wall, walls));
            concentration_gradient(&scratch.fluid, wl, kernel, vol, &mut grad_c);
            if let Some(s) = &surface {
                s.project_all(&mut grad_c);
            }
            if let Some(g) = ghosts {
                g.fill_vectors(&mut grad_c);
            }
            let l = comm.all_reduce_max(linf(h, &grad_c[..owned]));
            info.history.push(l);
            info.linf_after = l;
            break;
        }
        debug_assert!(
            index.len() == n
                && index.iter().filter(|&&k| k != NOT_FLAGGED).count() == flagged.len()
        );
    }
    before.surface = surface;
    if let Some(g) = ghosts {
        g.fill_vectors(&mut total);
    }
    Ok((info, total))
}
