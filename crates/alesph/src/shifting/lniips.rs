//! The L-NIIPS Newton–Raphson loop (paper §3; Ghazi et al. 2025) with the stopping rules of
//! METHOD.md §3: each iteration computes `∇C`; stops when `L∞(∇C) ≤ threshold`; flags the
//! particles above the threshold and their neighbours (minus those clamped at the shifting
//! limit); assembles Eq. (14) for them (or keeps its diagonal blocks only, for the
//! matrix-free product); solves it with BiCGSTAB; and moves them. The shift of a
//! particle accumulated within the call may not exceed `max_shift·Δ`: a particle reaching it is
//! put on the limit and leaves the unknowns. It also stops when nothing is left to move or
//! after `max_newton` iterations.
//!
//! With [`Params::free_surface`] set, the free surface is detected on the first neighbour
//! lists of the call and the shifting is constrained there (`surface.rs`): surface particles
//! are held, the others near the surface lose the normal part of their steps, and `L∞`, the
//! flagging and the right-hand side use the projected residual `P∇C`. Without it nothing of
//! this runs and the iteration is unchanged bit for bit.

use super::concentration::{concentration_gradient, concentration_gradient_of, linf};
use super::jacobian::{assemble_reusing, right_hand_side, MatrixChoice, MatrixParts};
use super::localisation::{flag, NOT_FLAGGED};
use super::matrix_free::{FreeArrays, MatrixFree, Product};
use super::surface::Surface;
use crate::domain::Domain;
use crate::free_surface;
use crate::kernel::Kernel;
use crate::linalg::{
    self, bicgstab, bicgstab_right, BlockCsr, BlockJacobi, HaloCsr, Preconditioner,
};
use crate::math::Vector;
use crate::neighbors::{self, NeighborList, WallList};
use crate::parallel::{Communicator, Halo};
use crate::symmetry::Symmetry;
use crate::walls::{Motion, Walls};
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
    /// How BiCGSTAB multiplies by it: the stored matrix, or the blocks recomputed in every
    /// product (the same iterates to rounding, a fraction of the memory).
    pub product: Product,
    /// Volume flux of the ACS.
    pub acs_volume: super::AcsVolume,
    /// Keep the neighbour lists of the call's start in `before` (for the ACS, which reads
    /// them after the call) and build the later iterations' in `scratch` (default). Without
    /// (a call whose start lists nobody reads: shifting alone, as in the cube of paper §5)
    /// every iteration refills `before` and `scratch` is left alone: one neighbour list of
    /// memory less, about 9 kB a particle in 3D. The lists of the final positions are then
    /// in `before`, where they are otherwise in `scratch` once anything moved.
    pub keep_start_lists: bool,
    /// BiCGSTAB parameters (paper: tol 0.01, 100 iterations; relative tolerance here).
    pub solver: linalg::Params,
    /// BiCGSTAB's preconditioner (paper: none). Block Jacobi needs the stored product.
    pub preconditioner: Preconditioner,
    /// Free-surface treatment (`surface.rs`): detection with these parameters at the start of
    /// every call, then no shift of surface particles and no normal shift near them. `None`
    /// (default): no detection, for domains that are periodic or closed by walls, which then
    /// pay nothing for it (case key `shifting.free_surface`).
    pub free_surface: Option<free_surface::Params>,
    /// What the step does after the ACS to the density of the particles the detection
    /// flagged (`surface_density.rs`; paper: nothing, [`super::SurfaceDensity::Free`]).
    pub surface_density: super::SurfaceDensity,
    /// How far below `ρ0` the floor of [`super::SurfaceDensity::Floor`] sits, as a fraction of
    /// `ρ0` (default [`super::surface_density::SLACK`]; case key
    /// `shifting.surface_density_slack`).
    pub surface_density_slack: f64,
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
            product: Product::Stored,
            keep_start_lists: true,
            acs_volume: super::AcsVolume::Paper,
            solver: linalg::Params::default(),
            preconditioner: Preconditioner::None,
            free_surface: None,
            surface_density: super::SurfaceDensity::Free,
            surface_density_slack: super::surface_density::SLACK,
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
    /// Steps of the constrained (free-surface) iteration undone because they raised `L∞(∇C)`
    /// (each halving counts one).
    pub rejected_steps: usize,
    /// With a free surface, `θ` (`surface.rs`) of the particle that sets `L∞(∇C)` after the
    /// call: 0 in the bulk, 1 within half a kernel radius of the surface (shifted only
    /// tangentially), between in the ramp. 0 without the free-surface treatment.
    pub linf_theta: f64,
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
    /// On ranks, each rank's load, in rank order.
    pub load: Vec<RankLoad>,
    /// On ranks without a shift limit, the halo rebuilds within the call
    /// ([`lniips_resumable`]).
    pub halo_rebuilds: usize,
}

/// One rank's share of a distributed call ([`lniips_on_ranks`]): what its compute scales with.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct RankLoad {
    /// Particles it owns (its unknowns, at most).
    pub owned: usize,
    /// Other ranks' particles it holds as halo (the last halo of a resumed call).
    pub halo: usize,
    /// Fluid pairs of its owned rows within the support (∇C, the matrix rows' blocks).
    pub pairs: usize,
}

impl Info {
    /// The largest rank's pairs over the mean (1 is a perfect balance; `None` where `load` is
    /// empty: a call that did not run on ranks).
    pub fn pair_imbalance(&self) -> Option<f64> {
        let pairs = self.load.iter().map(|l| l.pairs as f64);
        let mean = pairs.clone().sum::<f64>() / self.load.len().max(1) as f64;
        (!self.load.is_empty() && mean > 0.0).then(|| pairs.fold(0.0, f64::max) / mean)
    }

    /// The halo rows over the owned ones, summed over the ranks (`None` where `load` is empty).
    pub fn halo_over_owned(&self) -> Option<f64> {
        let owned: usize = self.load.iter().map(|l| l.owned).sum();
        (owned > 0).then(|| self.load.iter().map(|l| l.halo).sum::<usize>() as f64 / owned as f64)
    }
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
    /// On ranks: another rank's neighbour search failed (it reports why).
    #[error("the neighbour search of another rank failed")]
    OtherRank,
}

/// Runs L-NIIPS on `pos` (moved in place) and returns the total shift of every particle;
/// `before` receives the neighbour list of the arrangement before the shift (for the ACS) and
/// `scratch` serves the later iterations (both are reused buffers); without
/// [`Params::keep_start_lists`] `before` serves every iteration and ends with the lists of the
/// final positions.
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
    let rows = ghosts.map_or(Rows::Owned, Rows::Mirror);
    let mut progress = Progress::default();
    match lniips_rows(
        kernel,
        domain,
        dx,
        pos,
        vol,
        walls,
        neighbors,
        params,
        comm,
        before,
        scratch,
        rows,
        &mut progress,
        None,
    )? {
        Some(done) => Ok(done),
        None => unreachable!("a call without a reach never pauses"),
    }
}

/// [`lniips`] on one rank of a distributed run: `pos` and `vol` are `[owned | halo]`
/// ([`Halo`]; the halo at least a kernel support plus the shift limit deep, `vol`'s halo
/// rows filled), `walls` every rank's whole set. The halo rows are never unknowns: their `∇C`
/// and unknown indices come from their owners, the system's columns are global unknowns and
/// its product exchanges only the halo ([`HaloCsr`]), and the owners' moves are copied to the
/// halo after every step. `L∞`, the flagging counts and the stops are global, so every rank
/// takes the same branches, and the result is the one-rank result to rounding (the sums over
/// neighbours run in another order). The returned shift holds every row, the halo's from
/// their owners (for the ACS). With [`Params::free_surface`] the detection decides the owned
/// rows and copies the halo's from their owners ([`crate::free_surface::Copies`]), and its
/// counts are over all ranks. With `ghosts` (symmetry planes) the rows are
/// `[owned | halo | ghost]`, the ghosts those of the `[owned | halo]` rows, filled after the
/// halo from their sources. `neighbors` may build rows for the owned particles only (their
/// neighbours among every row): nothing reads a halo or ghost row's own list, since those rows'
/// `∇C`, detection and ACS are their owners'.
#[allow(clippy::too_many_arguments)]
pub fn lniips_on_ranks<const D: usize, K: Kernel<D>>(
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
    halo: &Halo,
    ghosts: Option<&Symmetry<D>>,
) -> Result<(Info, Vec<Vector<D>>), Error> {
    let mut progress = Progress::default();
    let call = Call {
        halo,
        ghosts,
        reach: None,
    };
    match lniips_resumable(
        kernel,
        domain,
        dx,
        pos,
        vol,
        walls,
        neighbors,
        params,
        comm,
        before,
        scratch,
        call,
        &mut progress,
    )? {
        Some(done) => Ok(done),
        None => unreachable!("a call without a reach never pauses"),
    }
}

/// The rows of one [`lniips_resumable`] call on a rank: its halo, its mirror ghosts, and how
/// far a particle may move from where the halo was built before the call pauses.
#[derive(Clone, Copy)]
pub struct Call<'a, const D: usize> {
    /// The other ranks' particles (`[owned | halo]`).
    pub halo: &'a Halo,
    /// The mirror ghosts of `[owned | halo]` (symmetry planes), after the halo.
    pub ghosts: Option<&'a Symmetry<D>>,
    /// The largest distance a particle may move from its position at this call's start
    /// before the call pauses (what the caller's halo and candidates leave for the call);
    /// `None`: never pauses (the halo covers every shift the call can make, as with a shift
    /// limit).
    pub reach: Option<f64>,
}

/// What a paused [`lniips_resumable`] carries over to the call that resumes it: the
/// iteration's state on the owned rows (accumulated shifts, frozen and held particles, the
/// free-surface constraint of the start, the last step for the backtracking, the counts).
/// The halo rows are never part of it, so the resuming call may bring other ones.
#[derive(Default)]
pub struct Progress<const D: usize> {
    info: Info,
    total: Vec<Vector<D>>,
    frozen: Vec<bool>,
    held: Vec<bool>,
    surface: Option<Surface<D>>,
    last: Option<Step<D>>,
    restored: bool,
    it: usize,
    started: bool,
}

/// [`lniips_on_ranks`] that may pause: where a particle has moved from its position at the
/// call's start by more than `call.reach` (checked before each iteration's neighbour search,
/// over all ranks), it returns `None` with the state in `progress`, the positions as they are.
/// The caller then builds a halo around the owned rows' new positions and calls again with
/// the same `progress` (and the same `before`, whose lists stay those of the first call's
/// start, for the ACS, with that call's rows; `params.keep_start_lists` must be set). Without a shift limit a call can move a
/// particle by several spacings; a halo deep enough for that from the start would hold most
/// of the other ranks' particles. `Some` is the finished call: the shift of every row of the
/// last call's layout and the counts of the whole iteration.
#[allow(clippy::too_many_arguments)]
pub fn lniips_resumable<const D: usize, K: Kernel<D>>(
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
    call: Call<D>,
    progress: &mut Progress<D>,
) -> Result<Option<(Info, Vec<Vector<D>>)>, Error> {
    let (halo, ghosts) = (call.halo, call.ghosts);
    let rows = match ghosts {
        None => Rows::Halo(halo),
        Some(g) => Rows::Both(g, halo),
    };
    let reach = call.reach;
    let Some((mut info, total)) = lniips_rows(
        kernel, domain, dx, pos, vol, walls, neighbors, params, comm, before, scratch, rows,
        progress, reach,
    )?
    else {
        return Ok(None);
    };
    // The matrix and the clamped particles over all ranks (the other counts are global).
    let mut m = [
        info.matrix_bytes as f64,
        info.matrix_blocks as f64,
        info.clamped as f64,
    ];
    comm.all_reduce_sum(&mut m);
    info.matrix_bytes = m[0] as usize;
    info.matrix_blocks = m[1] as usize;
    info.clamped = m[2] as usize;
    // The detection counted the owned rows.
    info.free_surface = info.free_surface.map(|fs| fs.summed(comm));
    let owned = pos.len() - halo.len() - ghosts.map_or(0, |g| g.ghosts());
    // `before` holds the lists of the call's start (`keep_start_lists`, which the ranks'
    // caller sets), rows for the owned particles.
    let mine = [owned, halo.len(), before.fluid.pairs()].map(|c| c as f64);
    let mut all = Vec::new();
    comm.all_gather(&mine, &mut all);
    info.load = all
        .chunks_exact(3)
        .map(|c| RankLoad {
            owned: c[0] as usize,
            halo: c[1] as usize,
            pairs: c[2] as usize,
        })
        .collect();
    Ok(Some((info, total)))
}

/// The rows after the owned ones in the arrays of a call.
#[derive(Clone, Copy)]
enum Rows<'a, const D: usize> {
    /// Every row is owned.
    Owned,
    /// Mirror ghosts of symmetry planes.
    Mirror(&'a Symmetry<D>),
    /// Copies of other ranks' particles.
    Halo(&'a Halo),
    /// Copies of other ranks' particles, then the mirror ghosts of `[owned | halo]`.
    Both(&'a Symmetry<D>, &'a Halo),
}

#[allow(clippy::too_many_arguments)]
fn lniips_rows<const D: usize, K: Kernel<D>>(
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
    rows: Rows<D>,
    progress: &mut Progress<D>,
    reach: Option<f64>,
) -> Result<Option<(Info, Vec<Vector<D>>)>, Error> {
    let (ghosts, halo) = match rows {
        Rows::Owned => (None, None),
        Rows::Mirror(g) => (Some(g), None),
        Rows::Halo(hl) => (None, Some(hl)),
        Rows::Both(g, hl) => (Some(g), Some(hl)),
    };
    let n = pos.len();
    let owned = n - ghosts.map_or(0, |g| g.ghosts()) - halo.map_or(0, |hl| hl.len());
    let h = kernel.h();
    if params.preconditioner == Preconditioner::BlockJacobi && params.product != Product::Stored {
        return Err(Error::Matrix(
            "the block-Jacobi preconditioner needs the stored product".into(),
        ));
    }
    let limit = params.max_shift.map(|f| f * dx);
    // `held`: for the whole call (inlet band), unlike particles frozen on reaching the limit.
    // `surface`: the constraint of the call's start. `last`: the last iteration's step, kept
    // for the backtracking of the constrained iteration. `restored`: set once a rejected step
    // was undone for good (evaluate the restored arrangement, stop). A resumed call brings
    // them for its owned rows; its new halo rows are frozen and never held.
    let Progress {
        mut info,
        mut total,
        mut frozen,
        mut held,
        mut surface,
        mut last,
        mut restored,
        mut it,
        started,
    } = std::mem::take(progress);
    if started {
        total.truncate(owned);
        total.resize(n, Vector::ZERO);
        frozen.truncate(owned);
        frozen.resize(n, true);
        held.truncate(owned);
        held.resize(n, false);
    } else {
        total = vec![Vector::<D>::ZERO; n];
        frozen = vec![false; n];
        held = vec![false; n];
    }
    let mut grad_c = vec![Vector::<D>::ZERO; n];
    // Where this call's halo was built around the owned rows.
    let anchor = reach.map(|_| pos[..owned].to_vec());
    // The last iteration's matrix arrays, assembled into again.
    let mut matrix_arrays: Option<MatrixParts<D>> = None;
    let mut free_arrays: Option<FreeArrays<D>> = None;
    // The particles the last Newton step moved and the rows whose ∇C that can change: theirs
    // and their neighbours' before the step (marked at the step) and after it (marked at the
    // next evaluation), the lists being symmetric. The other rows keep their ∇C, bit for bit
    // what evaluating them again would give. One rank without ghosts and without a free
    // surface (whose projection rewrites ∇C in place) only; `None`: every row.
    let reuse_rows = ghosts.is_none() && halo.is_none() && params.free_surface.is_none();
    let mut moved: Vec<u32> = Vec::new();
    let mut touched: Option<Vec<bool>> = None;
    // The binning of the last evaluation's list: rows are kept only between lists refined
    // from the same candidates, whose rows keep their order (`NeighborList::binning`).
    let mut binning = 0;
    loop {
        if let (Some(reach), Some(anchor)) = (reach, &anchor) {
            let moved = pos[..owned]
                .par_iter()
                .zip(anchor)
                .map(|(p, a)| domain.min_image(*p - *a).norm())
                .reduce(|| 0.0, f64::max);
            if comm.all_reduce_max(moved) > reach {
                info.halo_rebuilds += 1;
                *progress = Progress {
                    info,
                    total,
                    frozen,
                    held,
                    surface,
                    last,
                    restored,
                    it,
                    started: true,
                };
                return Ok(None);
            }
        }
        let t0 = Instant::now();
        let first = info.history.is_empty();
        let pairs: &mut Pairs<D> = if first || !params.keep_start_lists {
            &mut *before
        } else {
            &mut *scratch
        };
        searched(
            comm,
            halo,
            neighbors(pos, &mut pairs.fluid, &mut pairs.wall),
        )?;
        let (nl, wl) = (
            &pairs.fluid,
            (!walls.is_empty()).then_some((&pairs.wall, walls)),
        );
        if first {
            // Particles whose support reaches an inlet face are held (`inlet_band`).
            if let Some((wl, walls)) = wl {
                let listed = wl.start.len() - 1;
                for (i, f) in held.iter_mut().enumerate().take(listed) {
                    *f = inlet_band(wl, walls, i);
                }
                frozen.clone_from(&held);
            }
            if let Some(fp) = &params.free_surface {
                // On the lists just built: no other neighbour search.
                let s = match (ghosts, halo) {
                    (None, None) => Surface::build(nl, wl, kernel, vol, fp)?,
                    (Some(g), None) => {
                        crate::symmetry::surface_with_ghosts(nl, wl, kernel, vol, fp, g)?
                    }
                    (g, Some(hl)) => {
                        let copies = hl.copies(comm).with_ghosts(g);
                        Surface::build_with_copies(nl, wl, kernel, vol, fp, Some(&copies))?
                    }
                };
                for (i, f) in frozen.iter_mut().enumerate() {
                    *f = *f || s.is_surface(i);
                }
                info.free_surface = Some(s.info);
                surface = Some(s);
            }
            // Ghosts and halo rows follow their sources or owners and are never unknowns.
            frozen[owned..].iter_mut().for_each(|f| *f = true);
        }
        if nl.binning() == 0 || nl.binning() != binning {
            touched = None;
        }
        binning = nl.binning();
        if let Some(t) = touched.as_mut() {
            for &i in &moved {
                for p in nl.range(i as usize) {
                    t[nl.j[p] as usize] = true;
                }
            }
        }
        concentration_gradient_of(nl, wl, kernel, vol, &mut grad_c, touched.as_deref());
        if let Some(s) = &surface {
            // The residual of the constrained problem (zero on surface particles); the halo
            // and ghost rows take their owners' after.
            s.project_all(&mut grad_c[..owned]);
        }
        release_held(&held, &mut grad_c);
        if let Some(hl) = halo {
            // The flagging reads the neighbours' ∇C.
            hl.fill_vectors(comm, &mut grad_c);
        }
        if let Some(g) = ghosts {
            g.fill_vectors(&mut grad_c);
        }
        let l = comm.all_reduce_max(linf(h, &grad_c[..owned]));
        if let (Some(sf), Some(step)) = (&surface, last.as_mut()) {
            if !restored && l > step.linf {
                // The projected step raised L∞ (see `Step`): undo it, retry at half length
                // (twice at most), else keep the arrangement before it and stop.
                step.undo(pos, &mut total, &mut frozen, &mut info.clamped);
                if step.halvings < MAX_HALVINGS {
                    step.halvings += 1;
                    let scale = 0.5f64.powi(step.halvings as i32);
                    step.apply(scale, sf, limit, dx, domain, pos, &mut total, &mut frozen);
                    info.clamped += step.clamped.len();
                } else {
                    restored = true;
                    last = None;
                }
                if let Some(hl) = halo {
                    hl.fill_vectors(comm, pos);
                }
                if let Some(g) = ghosts {
                    g.refresh_positions(pos);
                }
                info.rejected_steps += 1;
                continue;
            }
        }
        info.history.push(l);
        if first {
            info.linf_before = l;
        }
        info.linf_after = l;
        info.seconds[0] += t0.elapsed().as_secs_f64();
        let stagnated = params.min_decrease > 0.0
            && it > 0
            && l > (1.0 - params.min_decrease) * info.history[info.history.len() - 2];
        if restored || l <= params.threshold || it >= params.max_newton || stagnated {
            break;
        }
        let t1 = Instant::now();
        let (mut index, flagged) = flag(nl, h, params.threshold, &grad_c, &frozen);
        debug_assert!(
            index[..owned].iter().filter(|&&k| k != NOT_FLAGGED).count() == flagged.len()
        );
        // Unknowns are numbered over the ranks in rank order; the halo rows learn theirs.
        // `unknowns` counts them over all ranks, `columns` is the system's column count.
        let (unknowns, columns) = match halo {
            None => (comm.sum(flagged.len() as f64) as usize, flagged.len()),
            Some(hl) => {
                let counts = comm.all_gather_count(flagged.len());
                let offset = counts[..comm.rank()].iter().sum::<usize>() as u32;
                for k in index[..owned].iter_mut().filter(|k| **k != NOT_FLAGGED) {
                    *k += offset;
                }
                hl.fill_indices(comm, &mut index);
                let total = counts.iter().sum();
                (total, total)
            }
        };
        if unknowns == 0 {
            break;
        }
        info.flagged = info.flagged.max(columns);
        let b = right_hand_side(h, &grad_c, &flagged);
        let mut x = vec![0.0; b.len()];
        let solved = match params.product {
            Product::Stored => {
                let (start, cols, blocks) = assemble_reusing(
                    nl,
                    wl,
                    kernel,
                    vol,
                    &index,
                    &flagged,
                    params.matrix,
                    dx,
                    ghosts,
                    matrix_arrays.take().unwrap_or_default(),
                );
                let a = BlockCsr::from_parts(start, cols, blocks, columns)
                    .map_err(|e| Error::Matrix(e.to_string()))?;
                info.matrix_bytes = info.matrix_bytes.max(a.memory_bytes());
                info.matrix_blocks = info.matrix_blocks.max(a.nnz_blocks());
                // Row r's own column is its unknown's (global) index.
                let m = (params.preconditioner == Preconditioner::BlockJacobi)
                    .then(|| BlockJacobi::from_rows(&a, |r| index[flagged[r] as usize]));
                let solve = |op: &dyn linalg::LinOp, x: &mut [f64]| match &m {
                    None => bicgstab(op, &b, x, &params.solver, comm),
                    Some(m) => bicgstab_right(op, m, &b, x, &params.solver, comm),
                };
                let (solved, a) = match halo {
                    None => {
                        info.seconds[1] += t1.elapsed().as_secs_f64();
                        let t2 = Instant::now();
                        let solved = solve(&a, &mut x);
                        info.seconds[2] += t2.elapsed().as_secs_f64();
                        (solved, a)
                    }
                    Some(_) => {
                        let op = HaloCsr::new(a, comm).map_err(|e| Error::Matrix(e.to_string()))?;
                        info.seconds[1] += t1.elapsed().as_secs_f64();
                        let t2 = Instant::now();
                        let solved = solve(&op, &mut x);
                        info.seconds[2] += t2.elapsed().as_secs_f64();
                        (solved, op.into_local())
                    }
                };
                // The next iteration assembles into these arrays (`assemble_reusing`).
                let (start, cols, blocks, _) = a.into_parts();
                matrix_arrays = Some((start, cols, blocks));
                solved
            }
            Product::MatrixFree => {
                let arrays = free_arrays.take().unwrap_or_default();
                let (choice, ghosts) = (params.matrix, ghosts);
                let op = match halo {
                    None => MatrixFree::new(
                        nl, wl, kernel, vol, &index, &flagged, choice, dx, ghosts, arrays,
                    ),
                    Some(_) => MatrixFree::on_ranks(
                        nl, wl, kernel, vol, &index, &flagged, choice, dx, ghosts, columns, comm,
                        arrays,
                    )
                    .map_err(|e| Error::Matrix(e.to_string()))?,
                };
                info.matrix_bytes = info.matrix_bytes.max(op.memory_bytes());
                info.matrix_blocks = info.matrix_blocks.max(op.nnz_blocks());
                info.seconds[1] += t1.elapsed().as_secs_f64();
                let t2 = Instant::now();
                let solved = bicgstab(&op, &b, &mut x, &params.solver, comm);
                info.seconds[2] += t2.elapsed().as_secs_f64();
                free_arrays = Some(op.into_arrays());
                solved
            }
        };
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
        let reached = if let Some(sf) = &surface {
            let mut step = Step::new(flagged, x, l);
            step.apply(1.0, sf, limit, dx, domain, pos, &mut total, &mut frozen);
            info.clamped += step.clamped.len();
            let reached = !step.clamped.is_empty();
            last = Some(step);
            reached
        } else {
            let step: Vec<(usize, Vector<D>, bool)> = flagged
                .par_iter()
                .enumerate()
                .map(|(k, &i)| {
                    let i = i as usize;
                    let mut d = Vector::<D>::ZERO;
                    d.0.copy_from_slice(&x[k * D..(k + 1) * D]);
                    let (s, clamp) = clamp_total(total[i] + d * dx, limit);
                    (i, s, clamp)
                })
                .collect();
            let mut reached = false;
            if reuse_rows {
                // Rows of the moved particles and of their neighbours at the step's start.
                moved.clear();
                moved.extend(
                    step.iter()
                        .filter(|&&(i, s, _)| s != total[i])
                        .map(|&(i, _, _)| i as u32),
                );
                let mut t = vec![false; n];
                for &i in &moved {
                    t[i as usize] = true;
                    for p in nl.range(i as usize) {
                        t[nl.j[p] as usize] = true;
                    }
                }
                touched = Some(t);
            }
            for (i, s, clamp) in step {
                pos[i] = domain.wrap(pos[i] + (s - total[i]));
                total[i] = s;
                if clamp && !frozen[i] {
                    frozen[i] = true;
                    info.clamped += 1;
                    reached = true;
                }
            }
            reached
        };
        if let Some(hl) = halo {
            hl.fill_vectors(comm, pos);
        }
        if let Some(g) = ghosts {
            g.refresh_positions(pos);
        }
        if params.stop_at_limit && comm.sum(reached as u8 as f64) > 0.0 {
            let last = if params.keep_start_lists {
                &mut *scratch
            } else {
                &mut *before
            };
            searched(comm, halo, neighbors(pos, &mut last.fluid, &mut last.wall))?;
            let wl = (!walls.is_empty()).then_some((&last.wall, walls));
            concentration_gradient(&last.fluid, wl, kernel, vol, &mut grad_c);
            if let Some(s) = &surface {
                s.project_all(&mut grad_c[..owned]);
            }
            release_held(&held, &mut grad_c);
            if let Some(g) = ghosts {
                g.fill_vectors(&mut grad_c);
            }
            let l = comm.all_reduce_max(linf(h, &grad_c[..owned]));
            info.history.push(l);
            info.linf_after = l;
            break;
        }
        debug_assert!(index.len() == n);
    }
    if let Some(sf) = &surface {
        info.linf_theta = linf_theta(comm, h, sf, &grad_c[..owned], info.linf_after);
    }
    before.surface = surface;
    if let Some(hl) = halo {
        hl.fill_vectors(comm, &mut total);
    }
    if let Some(g) = ghosts {
        g.fill_vectors(&mut total);
    }
    Ok(Some((info, total)))
}

/// The result of a neighbour search, which on ranks (`halo`) every rank learns of before the
/// next collective (one reduction): a rank whose search failed returns its error, the others
/// [`Error::OtherRank`], so that none is left waiting.
fn searched(
    comm: &dyn Communicator,
    halo: Option<&Halo>,
    r: Result<(), neighbors::Error>,
) -> Result<(), Error> {
    if halo.is_none() {
        return Ok(r?);
    }
    let failed = comm.all_reduce_max(f64::from(u8::from(r.is_err()))) > 0.0;
    match r {
        Err(e) => Err(e.into()),
        Ok(()) if failed => Err(Error::OtherRank),
        Ok(()) => Ok(()),
    }
}

/// True when particle `i`'s kernel support reaches an element of an inlet face
/// ([`Motion::Inflow`]). The emitter turns the fluid behind the face into a particle each
/// time it fills a slab, so next to the face the rows are a sawtooth in time (with a face
/// that stayed where it was, a gap under the rows that grew from 0.5Δ to 1.5Δ between
/// emissions, which the face's boundary integral closed as if fluid filled it; the face is a
/// piston now, but a new row still appears at once): `∇C` there measures the emission, not a
/// disorder of the flow. Shifting those
/// particles into the gap, step after step, squeezed them against the face — the coarse jet's
/// top row lost 1.6 % of its volume per step to the ACS and the run failed at tU/H ≈ 3.5
/// (docs/validation.md). So they are held like free-surface particles: no shift, and their
/// `∇C` left out of `L∞` and of the flagging. The band moves with the flow; particles leave
/// it a kernel radius below the face and are shifted from there on (DualSPHysics and
/// SPHinXsys likewise do not shift in their inlet buffers).
pub fn inlet_band<const D: usize>(wl: &WallList<D>, walls: &Walls<D>, i: usize) -> bool {
    wl.range(i).any(|p| {
        let g = walls.group[wl.k[p] as usize] as usize;
        matches!(walls.groups[g].motion, Motion::Inflow { .. })
    })
}

/// Zeroes the residual of held particles: they are not unknowns and must not stall the
/// stopping test nor flag their neighbours.
fn release_held<const D: usize>(held: &[bool], grad_c: &mut [Vector<D>]) {
    for (g, &h) in grad_c.iter_mut().zip(held) {
        if h {
            *g = Vector::ZERO;
        }
    }
}

/// `θ` of the particle that sets `l = L∞(P∇C)` over all ranks (the largest where several
/// do): where the residual that the call leaves sits relative to a free surface.
fn linf_theta<const D: usize>(
    comm: &dyn Communicator,
    h: f64,
    sf: &Surface<D>,
    grad_c: &[Vector<D>],
    l: f64,
) -> f64 {
    let local = grad_c
        .iter()
        .zip(&sf.theta)
        .filter(|(g, _)| h * g.norm() == l)
        .map(|(_, &t)| t)
        .fold(-1.0, f64::max);
    comm.all_reduce_max(local).max(0.0)
}

/// Halvings of a rejected step before the iteration stops (a step of a quarter length).
const MAX_HALVINGS: usize = 2;

/// `s` clamped onto the limit of the accumulated shift; `true` when it was clamped.
fn clamp_total<const D: usize>(s: Vector<D>, limit: Option<f64>) -> (Vector<D>, bool) {
    match limit {
        Some(lim) if s.norm() > lim => (s * (lim / s.norm()), true),
        _ => (s, false),
    }
}

/// One step of the constrained iteration, undoable. With a free surface the step is the
/// projection `P x` of the Newton step `x` of the unconstrained system (`surface.rs`): not a
/// Newton step of the constrained residual `P∇C`, so it can raise `L∞` where the projection
/// removes most of it — on the coarse 2D jet at H/Δ = 20 one iteration took `L∞` from 0.087
/// to 0.12 step after step, every particle moved to the limit each time, and the volumes the
/// ACS booked for those moves drifted until the run failed at the impact. A step that raises
/// `L∞` is therefore undone and retried at half its length, and the call ends on the
/// arrangement before it when halving does not help (a backtracking line search on `L∞`).
/// Without a free surface the paper's iteration is unchanged.
struct Step<const D: usize> {
    flagged: Vec<u32>,
    x: Vec<f64>,
    /// `L∞` before the step.
    linf: f64,
    halvings: usize,
    /// Position and accumulated shift of each moved particle before the step.
    saved: Vec<(usize, Vector<D>, Vector<D>)>,
    /// Particles the step put on the limit.
    clamped: Vec<usize>,
}

impl<const D: usize> Step<D> {
    fn new(flagged: Vec<u32>, x: Vec<f64>, linf: f64) -> Self {
        Self {
            flagged,
            x,
            linf,
            halvings: 0,
            saved: Vec::new(),
            clamped: Vec::new(),
        }
    }

    /// Moves the flagged particles by `scale · Δ P_i x_i`, clamped onto the limit.
    #[allow(clippy::too_many_arguments)]
    fn apply(
        &mut self,
        scale: f64,
        surface: &Surface<D>,
        limit: Option<f64>,
        dx: f64,
        domain: &Domain<D>,
        pos: &mut [Vector<D>],
        total: &mut [Vector<D>],
        frozen: &mut [bool],
    ) {
        let x = &self.x;
        let moved: Vec<(usize, Vector<D>, bool)> = self
            .flagged
            .par_iter()
            .enumerate()
            .map(|(k, &i)| {
                let i = i as usize;
                let mut d = Vector::<D>::ZERO;
                d.0.copy_from_slice(&x[k * D..(k + 1) * D]);
                let (s, clamp) =
                    clamp_total(total[i] + surface.project(i, d * (dx * scale)), limit);
                (i, s, clamp)
            })
            .collect();
        self.saved.clear();
        self.clamped.clear();
        for (i, s, clamp) in moved {
            self.saved.push((i, pos[i], total[i]));
            pos[i] = domain.wrap(pos[i] + (s - total[i]));
            total[i] = s;
            if clamp && !frozen[i] {
                frozen[i] = true;
                self.clamped.push(i);
            }
        }
    }

    /// Restores the arrangement before the step.
    fn undo(
        &mut self,
        pos: &mut [Vector<D>],
        total: &mut [Vector<D>],
        frozen: &mut [bool],
        clamped: &mut usize,
    ) {
        for &(i, p, t) in &self.saved {
            pos[i] = p;
            total[i] = t;
        }
        for &i in &self.clamped {
            frozen[i] = false;
        }
        *clamped -= self.clamped.len();
        self.saved.clear();
        self.clamped.clear();
    }
}
